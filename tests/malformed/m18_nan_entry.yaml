# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: a matrix entry is .nan
# path: plant.A[1][0]
# line: any
fdi: 1
name: m18_nan_entry
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [.nan, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
