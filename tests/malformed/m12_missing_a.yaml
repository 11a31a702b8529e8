# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: plant.A is missing (and no tf is given)
# path: plant.A
# line: any
fdi: 1
name: m12_missing_a
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
