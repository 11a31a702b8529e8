# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: the process-noise covariance is symmetric but indefinite (eigenvalues 3, -1)
# path: noise.process.covariance
# line: any
fdi: 1
name: m22_covariance_indefinite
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
noise:
  process:
    B: [[1.0, 0.0], [0.0, 1.0]]
    covariance: [[1.0, 2.0], [2.0, 1.0]]
