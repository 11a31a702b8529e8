# Malformed spec for tests/test_malformed_specs.py: exactly one defect.
# defect: threshold far = 0 is outside (0, 0.5]
# path: evaluation.threshold.far
# line: any
fdi: 1
name: m41_far_zero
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
evaluation:
  function: rms
  window: 1.0
  threshold: {method: simulation, far: 0.0}
