# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: a discrete plant without ts
# path: plant.ts
# line: any
fdi: 1
name: m29_discrete_without_ts
plant:
  domain: discrete
  states: [x1, x2]
  inputs: [u]
  outputs: [y]
  A: [[0.5, 0.1], [0.0, 0.8]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
