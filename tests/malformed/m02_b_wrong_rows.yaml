# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: B has 3 rows but n = 2
# path: plant.B
# line: any
fdi: 1
name: m02_b_wrong_rows
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0, 0.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
