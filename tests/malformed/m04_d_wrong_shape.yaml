# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: D is 2x1 but the plant has m = 1 output and 1 input
# path: plant.D
# line: any
fdi: 1
name: m04_d_wrong_shape
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
  D: [[0.0], [0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
