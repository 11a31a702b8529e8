# Electrohydraulic servo-actuator (EHSA) for aileron control: Ding (2008), Sec. 3.7.5, eqs. (3.82)-(3.84),
# Tables 3.7-3.8; Examples 5.2 and 9.2.
# Tags: printed / "# derived" / "# corrected" / "# assumed" (see three_tank.yaml).
# NUMERICS: the entries span 1e-7 .. 5e12, so rank, Riccati and LMI computations need balancing or scaling.
# eig(A) = -35101, -1143.1, -442.3 +/- 331.7j, 0.0 (printed). There is a pure integrator (x_p), so the open loop
# runs only for the short simulation below. Exact ZOH makes the stiff fast modes harmless.
fdi: 1
name: ehsa
description: >
  Linear 5th-order EHSA model: 2nd-order servovalve (spool position y_sv), piston mass-damper (x_p) and the
  chamber pressure difference Delta p. Input: servovalve current i_sv [A]. Outputs: Delta p [Pa] and piston
  position x_p [m]. Disturbance: the external air load F_L [N]. Open loop.
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.5 (pp. 46-49), eqs. (3.82)-(3.84); Examples 5.2, 9.2"

plant:
  domain: continuous
  ts: 2.0e-04              # assumed: fastest pole -3.5e4 rad/s (A) and -3.9e4 (A - LC); exact ZOH
  states: [y_sv_dot, x_p_dot, y_sv, delta_p, x_p]
  inputs: [i_sv]
  outputs: [delta_p_meas, x_p_meas]
  # (3.82), numeric form printed after Table 3.7. The symbolic form needs d_lin, c_a, C_H and C_y, which are
  # missing from Table 3.7. Back-computed from the numeric form (derived): omega_sv = 2 pi 88 rad/s, d_sv = 0.8,
  # d_lin = 241997 N s/m, c_a = -183.96 N/m, C_H = 5.188e-13, C_y = 1.302.
  A: [[-884.67,      0.0,        -3.06e+05,  0.0,        0.0],
      [   0.0,      -3.6244e+04,  0.0,       1.219e-03, -26.28],
      [   1.0,       0.0,         0.0,       0.0,        0.0],
      [   0.0,      -3.29e+10,    5.02e+12,  0.0,        0.0],
      [   0.0,       1.0,         0.0,       0.0,        0.0]]
  B: [3.3973e+04, 0.0, 0.0, 0.0, 0.0]            # (3.82): k_sv omega_sv^2
  C: [[0.0, 0.0, 0.0, 1.0, 0.0],
      [0.0, 0.0, 0.0, 0.0, 1.0]]                 # corrected: the second row is printed with 4 entries; y = [Delta p; x_p]
  D: [[0.0], [0.0]]

disturbances:
  - name: F_L
    description: "external air load on the piston [N]"
    B: [0.0, -0.1429, 0.0, 0.0, 0.0]             # (3.83): E_d = [0 -1/m_p 0 0 0]^T; corrected: printed with 4 entries (5 states)
    D: [0.0, 0.0]
    bound: {l2: 2.0}                             # Example 9.2: ||d||_2 <= 2 (Example 9.5 uses ||d||_inf <= 1)

# No noise: the book declares none for the EHSA.

faults:
  # (3.84): E_f = [B 0 0], F_f = [0 I2], f = [f1, f2, f3]
  - {name: f1, kind: actuator, input: i_sv,
     description: "undesired control-surface movement (e.g. piston runaway), additive on i_sv"}
  - {name: f2, kind: sensor, output: delta_p_meas, description: "Delta p sensor"}
  - {name: f3, kind: sensor, output: x_p_meas, description: "piston position sensor"}
  # assumed: the book says that multiplicative faults "degrade the dynamics and affect A and B", but the equation
  # that represents them is lost in the source. It prints "f1 in [-1, 0]" after (3.84), which only makes sense
  # for a loss-of-effectiveness factor. This reading is ours: B -> (1 + theta) B.
  - name: theta_B
    kind: multiplicative
    description: "loss of servovalve effectiveness (assumed reading of 'f1 in [-1, 0]')"
    B: [3.3973e+04, 0.0, 0.0, 0.0, 0.0]          # assumed: dB = B
    range: [-1.0, 0.0]                           # printed range; the reading is assumed

# uncertainty: omitted on purpose. The book says Delta A = Co{A_1, ..., A_9} over 9 operating points and prints
# the parameters Delta_1, Delta_2 of each vertex (Table 3.8: Delta_1 = 493.25, 7580.3, 10097, 6419.2, 0, -6419.2,
# -10097, -7580.3, -493.25; Delta_2 = 1.144e-3, 0.858e-3, 0.572e-3, 0.286e-3, 0, ...). But the equation that
# places Delta_1 and Delta_2 inside Delta A is not printed (Sec. 3.7.5). Any vertex matrices would be
# invented data (placing Delta_1 on A[2][2] and Delta_2 on A[2][4] would be a guess), so none are given.

# No controller: Table 3.7 lists a position-controller gain k_p = 2.88 A/m, but the text does not describe the
# loop. The open loop is used as in Examples 5.2, 6.2, 9.2.

# Two designs side by side; the first is the one assessed. The load F_L can be decoupled exactly
# (Example 6.2: PUIDP solvable), so the numerical unknown-input decoupled observer (Alg. 6.12) leaves the
# residual at numerical zero until a fault occurs; the book's LCF filter is shown for comparison.
designs:
  - name: uido
    method: uido
  - name: fdf_book_L
    method: fdf
    options:
      # The LCF observer gain printed in Sec. 3.7.5 (also Example 5.2). eig(A - L C) printed: -38611, -1257.4,
      # -486.5 +/- 364.9j, -30000. Derived: -38611.6, -1257.8, -486.5 +/- 365.3j, -29999.1.
      L: [[-9.2418e-05,  3.0326e+03],
          [ 1.6676e-03,  7.1992e+04],
          [ 5.6e-07,    -19.116],
          [ 3.2451e+04, -1.02e+12],
          [-1.8795e-07,  1.262e+03]]

evaluation:
  function: rms
  window: 0.5                                   # assumed. Example 9.2 uses 5 s, which does not fit the short run
  threshold: {method: norm}

simulation:
  duration: 2.0                                 # assumed; 10000 samples at ts = 2e-4 (the book's figures run about 6 s)
  # assumed: a 1 Hz sine of 1 mA on i_sv (i_max = 8 mA). It gives |x_p| <= 5.4 mm (|x_p| <= 38 mm allowed) and
  # |Delta p| <= 5e5 Pa (derived).
  input: {kind: sine, amplitude: [1.0e-03], frequency: 1.0}
  runs: 200
  seed: 1
  scenarios:
    - {name: piston_runaway, fault: f1, shape: step, start: 1.0, magnitude: 2.0e-03}      # Example 8.2, Fig. 8.3: runaway (at 3 s in the book); magnitude and time assumed
    - {name: dp_sensor_fault, fault: f2, shape: step, start: 1.0, magnitude: 1.0e+05}     # Examples 9.2/9.5: Delta p sensor fault (at 3 s in the book); magnitude and time assumed
    - {name: xp_sensor_offset, fault: f3, shape: step, start: 1.0, magnitude: 1.0e-03}    # assumed
    - {name: valve_gain_loss, fault: theta_B, shape: step, start: 1.0, magnitude: -0.5}   # assumed

# Regression gate for `fdi batch` (CI). Measured with seeds 1 and 2: FAR 0 (norm threshold), every scenario
# detected in every run, mean delays <= 0.007 s.
requirements:
  far: 0.0
  fdr: 0.99
  max_delay: 0.05

report: {formats: [html, md, json]}
