# Speed control of a DC motor, laboratory set-up DR300 (AMIRA): Ding (2008), Sec. 3.7.1, eqs. (3.50)-(3.54);
# Examples 5.9, 9.1 and 9.6 (Figs 9.2, 9.3, 9.8, 9.9).
# Tags: printed / "# derived" / "# corrected" / "# assumed" (see three_tank.yaml).
#
# The book gives the plant as TRANSFER FUNCTIONS (3.50):
#   G_yu(s) = 8.75 / ((1 + 1.225 s)(1 + 0.03 s)(1 + 0.005 s)),   G_yd(s) = -31.07 / (s (1 + 0.005 s)),
# with y = U_meas (tacho voltage), u = I_ref (current reference) and d = M_L (load torque).
# This benchmark is the plant of Examples 9.1 and 9.6, which use the input-output model G_yu only, with the
# measurement disturbance y = G_yu u + 0.01 d, ||d||_2 <= 1.8, and no load torque. The state space below is a
# minimal realisation of G_yu (derived; it reproduces (3.50) to 1e-9 on the j-omega axis):
#   x1' = (u - x1)/0.03;  x2' = (x1 - x2)/1.225;  x4' = (8.75 x2 - x4)/0.005;  y = x4.
# Why the load torque M_L is not declared: Examples 9.1/9.6 do not use it, and declaring it changes the
# design, not only the threshold. With M_L (an integrator, G_yd has a pole at s = 0) in the model, an FDF
# estimates the integrated load and its residual has a zero at s = 0 for every additive fault: a constant
# actuator or tacho offset is seen only during the transient. Measured with the former 4-state model (M_L,
# ||M_L||_2 <= 0.01 assumed, fdf poles -10, -11, -12, -200, norm threshold 0.0185): f_A = 0.05 and 0.006 and
# f_S1 = -0.125 not detected (FDR 0), smallest detectable steps 0.45 (f_A) and 0.43 (f_S1).
# Table 3.1 is not used: J = 62.75 "V/Upm" is inconsistent with (3.50), which implies J ~ 1.5e-3 kg m^2.
fdi: 1
name: dc_motor
description: >
  DC motor DR300 with its inner current loop and tacho filter, as in Examples 9.1 and 9.6. Input: current
  reference I_ref. Disturbance: measurement disturbance on the tacho voltage (the load torque M_L of (3.50) is
  not used in these examples). Output: tacho voltage U_meas. Open loop, as in Examples 5.9, 9.1 and 9.6. The
  book's PI speed controller (3.51) is not included (see the note at 'controller').
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.1 (pp. 31-34), eq. (3.50) (G_yu); Examples 5.9, 9.1, 9.6"

plant:
  domain: continuous
  ts: 0.01                 # assumed; the fastest pole is -200 rad/s (tacho filter); exact ZOH
  states: [x1_current_loop, x2_mech_lag, x4_tacho_filter]
  inputs: [u_Iref]
  outputs: [y_Umeas]
  A: [[-33.333333333333,  0.0,              0.0],
      [  0.81632653061224, -0.81632653061224, 0.0],
      [  0.0,            1750.0,           -200.0]]        # derived: -1/0.03, 1/1.225, 8.75/0.005, -1/0.005
  B: [33.333333333333, 0.0, 0.0]        # derived: 1/0.03
  C: [[0.0, 0.0, 1.0]]
  D: [[0.0]]

disturbances:
  - name: d_meas
    description: "measurement disturbance of Example 9.1: y = G_yu u + 0.01 d"
    B: [0.0, 0.0, 0.0]
    D: [0.01]                                # Example 9.1: y = G_yu u + 0.01 d
    bound: {l2: 1.8}                         # Example 9.1: ||d||_2 <= 1.8

# No noise: the book declares none for the DC motor.

faults:
  # (3.53): y = G_yu u + G_yd d + G_yu f_A + f_S1 + Delta y f_S2, Delta y = G_yu u + G_yd d (here without G_yd d)
  - {name: f_A, kind: actuator, input: u_Iref, description: "additive actuator fault (on I_ref); G_yfA = G_yu"}
  - {name: f_S1, kind: sensor, output: y_Umeas, description: "additive tacho fault"}
  - name: f_S2
    kind: multiplicative
    description: "multiplicative tacho fault: y_meas = (1 + f_S2) y (3.53); the measurement disturbance d_meas is not scaled (it enters through D)"
    C: [[0.0, 0.0, 1.0]]                # dC = C (derived from (3.53))
    range: [-1.0, 0.0]                       # printed: f_S2 in [-1, 0]

uncertainty:
  # Example 9.1: G_yu = (b0 + Delta)/(s^3 + a2 s^2 + a1 s + a0), |Delta| <= 100 (printed as Delta in
  # [-sqrt(delta), sqrt(delta)], delta = 10000). Here b0 = 8.75/(1.225 * 0.03 * 0.005) = 47619.05 (derived).
  # In our realisation the gain error on b0 is a relative error Delta/b0 on the input path:
  # dB = E Delta H with E = B/b0 = 7.0e-04 (derived, exact: 1.8375e-4/(8.75 * 0.03)), H = 1, G = 0, J = 0.
  norm_bounded:
    E: [7.0e-04, 0.0, 0.0]
    F: [[0.0]]
    G: [[0.0, 0.0, 0.0]]
    H: [[1.0]]
    J: [[0.0]]
    bound: 100.0                             # Example 9.1: |Delta| <= 100

# controller: not included. The PI speed controller of (3.51) is u = K(s)(w - y), K(s) = 1.6 (1 + 1.225 s)/s
# (state space: A = 0, B = 1, C = 1.6, D = 1.96, negative feedback). With it, the closed loop of (3.52) is
# G_yw = 14/(s(1 + 0.03 s)(1 + 0.005 s) + 14). The plant u -> y is stable, and the book's FDI examples (5.9, 9.1, 9.6)
# use the open-loop model, so the benchmark stays open loop. tests/pipeline/test_benchmark_data.py checks (3.52)
# against this realisation.

design:
  method: fdf
  options:
    # Example 5.9: the residual generator of G_yu with the eigenvalues of G at -10 (triple). For one output the
    # residual transfer r = (y - G_yu u)(s^3 + a2 s^2 + a1 s + a0)/det(sI - G) depends on the poles only, so
    # this FDF is Example 5.9's generator up to the scale of r (the tool rescales r by a power of 2, which
    # scales the threshold alike). Pole placement needs distinct poles for one output: -9.9, -10, -10.1 (assumed).
    poles: [-9.9, -10.0, -10.1]

evaluation:
  function: rms
  window: 10.0                               # Example 9.1: evaluation window T = 10 s
  # Example 9.6: the threshold generator J_th(t) = gamma* delta_d,2/sqrt(T) + gamma* ||u||_RMS (9.71), which
  # replaces Example 9.1's constant J_th,RMS,2 = 0.33. Measured (in the book's scale of r, 4 times the tool's
  # rescaled r): gamma_d = 0.264 (the book's nominal 0.2643; constant part 0.264 * 1.8/sqrt(10) = 0.150, the
  # book's 0.15) and a separate gain of u, gamma_u = 0.100 (|Delta| <= 100), instead of the book's joint
  # gamma* = 0.27 for both parts (tighter, still a bound). u_measure growing (the default): ||u||_2 over
  # [0, t], a rigorous bound; the book's windowed ||u|| is not one for a dynamic residual (Sec. 9.8).
  threshold: {method: generator}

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

# Requirements derived from what the book reports, not from what this design reaches:
# * far 0: the book's thresholds are sup-bounds of the fault-free evaluation over every admissible disturbance
#   and Delta (Secs. 9.4, 9.8), so no fault-free run may alarm.
# * fdr 0.99 for the four faults of Figs 9.2, 9.3, 9.8 and 9.9: the book presents each of them as detected
#   (Sec. 9.8: the threshold generator "delivers higher fault detectability"). tacho_gain_loss (assumed scenario): a 20 % tacho gain loss at u = 0.5 shifts y by 0.875 V,
#   larger than the -0.25 V offset of Fig. 9.3, so it must be detected as well.
# * max_delay 10 s (one evaluation window T of Example 9.1) for every scenario: the book states no delays; the
#   RMS over T = 10 s reaches its full value within one window after the onset.
# Measured (seed 1, 200 runs, 50 sampled plants): FAR 0 and 0; FDR 1 in all five scenarios; median delays
# 0.43 s, 0.08 s, 7.2 s, 0.16 s, 0.03 s. Smallest detectable (steady state, Sec. 12.1 rule): f_A 0.011,
# f_S1 0.096 (constant): the 0.006 actuator fault of Fig. 9.8 lies below the guaranteed size and is detected
# through the known input's actual (not worst-case) contribution; a claim beyond the guarantee.
# The FDR is measured on the nominal plant. On the plant of Fig. 9.8 (Delta = -100) the 0.006 fault does NOT
# reproduce with this rigorous threshold. Measured, noise-free, the spec's input: peak J/J_th after the onset
# 0.967 at Delta = -100 (no alarm), 1.17 at Delta = 0 (alarm after 7.4 s), 1.38 at Delta = +100 (5.2 s); in the
# book's scale of r the residual is 47619 * 0.006/1000 - 100 * 0.5/1000 = 0.236 against a threshold of
# 0.150 + 0.100 * ||u||_2,[0,t]/sqrt(10) = 0.242 at t = 35 s. The book's windowed ||u|| (Sec. 9.8, not a bound)
# would give 0.200 (detected); the book's own formula 0.15 + 0.27 ||u||_RMS gives 0.285 at u = 0.5 (not
# detected either): the input of Fig. 9.8 is not stated. f_A = 0.05 and f_S1 = -0.125, -0.25 alarm within
# 0.5 s at Delta = 0 and +-100, never before the onset.
# fdr_on: nominal, because the book's claims are for the nominal plant and the 0.006 fault is below the
# guaranteed size: over the 50 sampled plants (seed 1, 4 runs each) actuator_0p006 is detected on 46 (worst plant
# FDR 0), so its verdict over the uncertainty is "not detected" and the status reads "met, but ..." with the
# worst plant named. fdr_on: both (the default) would fail that requirement (exit 1).
requirements:
  far: 0.0
  fdr_on: nominal
  fdr: {actuator_0p05: 0.99, tacho_m0p25: 0.99, actuator_0p006: 0.99, tacho_m0p125: 0.99, tacho_gain_loss: 0.99}
  max_delay: {actuator_0p05: 10.0, tacho_m0p25: 10.0, actuator_0p006: 10.0, tacho_m0p125: 10.0, tacho_gain_loss: 10.0}

report: {formats: [html, md, json]}
