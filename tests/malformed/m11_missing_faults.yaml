# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the faults list is missing
# path: faults
# line: any
fdi: 1
name: m11_missing_faults
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
