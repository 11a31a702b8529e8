# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: unknown key step_size inside simulation
# path: simulation.step_size
# line: any
fdi: 1
name: m16_unknown_key_in_simulation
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
  - {name: f_act, kind: actuator, input: u}
simulation:
  duration: 10.0
  step_size: 0.01
