# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: an actuator fault does not name its input
# path: faults[0].input
# line: any
fdi: 1
name: m25_actuator_without_input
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
  - {name: f_act, kind: actuator}
