# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the rows of A have different lengths
# path: plant.A
# line: any
fdi: 1
name: m32_ragged_rows
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
