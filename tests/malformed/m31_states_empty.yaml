# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the states list is empty
# path: plant.states
# line: any
fdi: 1
name: m31_states_empty
plant:
  domain: continuous
  ts: 0.1
  states: []
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
