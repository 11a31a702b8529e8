# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: a multiplicative fault's A change is 3x3 but n = 2
# path: faults[0].A
# line: any
fdi: 1
name: m45_multiplicative_wrong_shape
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
  - name: theta
    kind: multiplicative
    A: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    range: [-1.0, 0.0]
