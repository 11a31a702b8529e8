# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: a simulation scenario names a fault that does not exist
# path: simulation.scenarios[0].fault
# line: any
fdi: 1
name: m35_scenario_unknown_fault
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
  scenarios:
    - {name: s1, fault: f_nope, shape: step, start: 1.0, magnitude: 1.0}
