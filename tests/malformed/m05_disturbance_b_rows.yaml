# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: disturbance B has 3 rows but n = 2
# path: disturbances[0].B
# line: any
fdi: 1
name: m05_disturbance_b_rows
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
disturbances:
  - {name: d1, B: [1.0, 0.0, 0.0], D: [0.0], bound: {l2: 1.0}}
