# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: disturbance D has 2 rows but m = 1
# path: disturbances[0].D
# line: any
fdi: 1
name: m06_disturbance_d_rows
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
  - {name: d1, B: [1.0, 0.0], D: [0.0, 0.0], bound: {l2: 1.0}}
