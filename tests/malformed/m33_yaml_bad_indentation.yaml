# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: YAML syntax error: ts is indented deeper than its siblings
# path: <root>
# line: 9
fdi: 1
name: m33_yaml_bad_indentation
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
