# Speed control of a DC motor, laboratory set-up DR300 (AMIRA): Ding (2008), Sec. 3.7.1, eqs. (3.50)-(3.54),
# Table 3.1; Examples 5.9, 9.1 and 9.6.
# Tags: printed / "# derived" / "# corrected" / "# assumed" (see three_tank.yaml).
#
# The book gives the plant (the motor with its inner current loop and the tacho filter) as TRANSFER FUNCTIONS (3.50):
#   G_yu(s) = 8.75 / ((1 + 1.225 s)(1 + 0.03 s)(1 + 0.005 s)),   G_yd(s) = -31.07 / (s (1 + 0.005 s)),
# with y = U_meas (tacho voltage), u = I_ref (current reference) and d = M_L (load torque).
# The state space below is a minimal realisation of [G_yu G_yd] (derived; it reproduces (3.50) to 1e-13
# on the j-omega axis):
#   x1' = (u - x1)/0.03;  x2' = (x1 - x2)/1.225;  x3' = d;  x4' = (8.75 x2 - 31.07 x3 - x4)/0.005;  y = x4.
# Table 3.1 is not used: J = 62.75 "V/Upm" is inconsistent with (3.50), which implies J ~ 1.5e-3 kg m^2.
fdi: 1
name: dc_motor
description: >
  DC motor DR300 with its inner current loop and tacho filter. Input: current reference I_ref. Disturbance:
  load torque M_L. Output: tacho voltage U_meas. Open loop, as in Examples 5.9, 9.1 and 9.6. The book's PI speed
  controller (3.51) is not included (see the note at 'controller').
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.1 (pp. 31-34), eq. (3.50); Examples 5.9, 9.1, 9.6"

plant:
  domain: continuous
  ts: 0.01                 # assumed; the fastest pole is -200 rad/s (tacho filter); exact ZOH
  states: [x1_current_loop, x2_mech_lag, x3_load_integral, x4_tacho_filter]
  inputs: [u_Iref]
  outputs: [y_Umeas]
  A: [[-33.333333333333,  0.0,              0.0,     0.0],      # derived: -1/0.03
      [  0.81632653061224, -0.81632653061224, 0.0,     0.0],    # derived: 1/1.225
      [  0.0,               0.0,              0.0,     0.0],    # derived: integrator of the load torque
      [  0.0,            1750.0,          -6214.0,  -200.0]]    # derived: 8.75/0.005, -31.07/0.005, -1/0.005
  B: [33.333333333333, 0.0, 0.0, 0.0]        # derived: 1/0.03
  C: [[0.0, 0.0, 0.0, 1.0]]
  D: [[0.0]]

disturbances:
  - name: M_L
    description: "load torque [N m], G_yd = -31.07/(s(1 + 0.005 s)) (3.50)"
    B: [0.0, 0.0, 1.0, 0.0]                  # derived (realisation of G_yd)
    D: [0.0]
    bound: {l2: 0.01}                        # assumed: the book gives no bound for M_L
  - name: d_meas
    description: "measurement disturbance of Example 9.1: y = G_yu u + 0.01 d"
    B: [0.0, 0.0, 0.0, 0.0]
    D: [0.01]                                # Example 9.1: y = G_yu u + 0.01 d
    bound: {l2: 1.8}                         # Example 9.1: ||d||_2 <= 1.8

# No noise: the book declares none for the DC motor.

faults:
  # (3.53): y = G_yu u + G_yd d + G_yu f_A + f_S1 + Delta y f_S2, Delta y = G_yu u + G_yd d
  - {name: f_A, kind: actuator, input: u_Iref, description: "additive actuator fault (on I_ref); G_yfA = G_yu"}
  - {name: f_S1, kind: sensor, output: y_Umeas, description: "additive tacho fault"}
  - name: f_S2
    kind: multiplicative
    description: "multiplicative tacho fault: y_meas = (1 + f_S2) y (3.53); the d-channel is scaled too, because y = x4 and D = 0"
    C: [[0.0, 0.0, 0.0, 1.0]]                # dC = C (derived from (3.53))
    range: [-1.0, 0.0]                       # printed: f_S2 in [-1, 0]

uncertainty:
  # Example 9.1: G_yu = (b0 + Delta)/(s^3 + a2 s^2 + a1 s + a0), |Delta| <= 100 (printed as Delta in
  # [-sqrt(delta), sqrt(delta)], delta = 10000). Here b0 = 8.75/(1.225 * 0.03 * 0.005) = 47619.05 (derived).
  # In our realisation the gain error on b0 is a relative error Delta/b0 on the input path:
  # dB = E Delta H with E = B/b0 = 7.0e-04 (derived, exact: 1.8375e-4/(8.75 * 0.03)), H = 1, G = 0, J = 0.
  norm_bounded:
    E: [7.0e-04, 0.0, 0.0, 0.0]
    F: [[0.0]]
    G: [[0.0, 0.0, 0.0, 0.0]]
    H: [[1.0]]
    J: [[0.0, 0.0]]
    bound: 100.0                             # Example 9.1: |Delta| <= 100

# controller: not included. The PI speed controller of (3.51) is u = K(s)(w - y), K(s) = 1.6 (1 + 1.225 s)/s
# (state space: A = 0, B = 1, C = 1.6, D = 1.96, negative feedback). With it, the closed loop of (3.52) is
# G_yw = 14/(s(1 + 0.03 s)(1 + 0.005 s) + 14). The plant u -> y is stable, and the book's FDI examples (5.9, 9.1, 9.6)
# use the open-loop model, so the benchmark stays open loop. tests/pipeline/test_benchmark_data.py checks (3.52)
# against this realisation.

design:
  method: fdf
  options:
    # assumed: three poles near Example 5.9's residual-generator poles (-10, triple; made distinct for pole
    # placement with one output). The tacho-filter pole -200 is kept.
    poles: [-10.0, -11.0, -12.0, -200.0]

evaluation:
  function: rms
  window: 10.0                               # Example 9.1: evaluation window T = 10 s
  threshold: {method: norm}                  # Example 9.1: J_th,RMS,2 (norm-based threshold)

simulation:
  duration: 50.0                             # Example 9.1 figures: 50 s with the faults at 25 s; 5000 samples
  input: {kind: step, value: [0.5], start: 1.0}   # assumed: ||u||_2 over a 10 s window = 1.58 <= delta_u,2 = 2.1 (Example 9.1)
  runs: 200
  seed: 1
  scenarios:
    - {name: actuator_0p05, fault: f_A, shape: step, start: 25.0, magnitude: 0.05}      # Example 9.1, Fig. 9.2
    - {name: tacho_m0p25, fault: f_S1, shape: step, start: 25.0, magnitude: -0.25}      # Example 9.1, Fig. 9.3
    - {name: actuator_0p006, fault: f_A, shape: step, start: 25.0, magnitude: 0.006}    # Example 9.6, Fig. 9.8
    - {name: tacho_m0p125, fault: f_S1, shape: step, start: 25.0, magnitude: -0.125}    # Example 9.6, Fig. 9.9
    - {name: tacho_gain_loss, fault: f_S2, shape: step, start: 25.0, magnitude: -0.2}   # assumed

# Regression gate for `fdi batch` (CI). Measured with seeds 1 and 2: FAR 0 (the norm threshold bounds every
# run), tacho offset -0.25 and gain loss detected in every run. The actuator faults and the -0.125 tacho offset
# stay below the norm threshold (the load-torque integrator absorbs a constant actuator offset): no FDR claim.
requirements:
  far: 0.0
  fdr: {tacho_m0p25: 0.99, tacho_gain_loss: 0.99}
  max_delay: {tacho_m0p25: 0.5, tacho_gain_loss: 0.5}

report: {formats: [html, md, json]}
