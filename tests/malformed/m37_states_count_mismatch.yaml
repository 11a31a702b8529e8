# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: 3 state names but A is 2x2
# path: plant.states
# line: any
fdi: 1
name: m37_states_count_mismatch
plant:
  domain: continuous
  ts: 0.1
  states: [x1, x2, x3]
  inputs: [u]
  outputs: [y]
  A: [[0.0, 1.0], [-2.0, -3.0]]
  B: [0.0, 1.0]
  C: [[1.0, 0.0]]
faults:
  - {name: f_act, kind: actuator, input: u}
