# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: a matrix entry is text ('one')
# path: plant.A[0][1]
# line: any
fdi: 1
name: m17_non_numeric_entry
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, one], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
