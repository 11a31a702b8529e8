# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the plant section is missing
# path: plant
# line: any
fdi: 1
name: m09_missing_plant
faults:
  - {name: f_act, kind: actuator, input: u}
