# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the top level is a plain text, not a mapping
# path: <root>
# line: any
just some text
