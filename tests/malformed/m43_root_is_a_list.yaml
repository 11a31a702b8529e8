# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the top level is a list, not a mapping
# path: <root>
# line: any
- fdi: 1
- name: m43_root_is_a_list
