# Vehicle lateral dynamics, linear one-track (bicycle) model, IFATIS benchmark: Ding (2008), Sec. 3.7.4,
# eqs. (3.74)-(3.81), Tables 3.4-3.6; Examples 7.1 and 11.2.
# Tags: printed / "# derived" / "# corrected" / "# assumed" (see three_tank.yaml).
# Numbers are for v_ref = 50 m/s. The parametric matrices (3.74)-(3.75), with two typos corrected
# (A12 = (l_H C_aH - l_V C'_aV)/(m v^2) - 1, printed /(m v); A22 = -(l_V^2 C'_aV + l_H^2 C_aH)/(I_z v), printed
# C_aV^2), reproduce (3.76) from Table 3.4 to 4 decimals: m = 1850 kg, l_V = 1.52931 m, l_H = 1.53069 m,
# I_z = 3870 kg m^2, C'_aV = 103600 N/rad, C_aH = 179000 N/rad, v_ref = 50 m/s (Table 3.4 prints the unit km/h;
# corrected: the model uses m/s).
fdi: 1
name: vehicle_lateral
description: >
  Linear one-track model. States: side-slip angle beta [rad] and yaw rate r [rad/s]. Input: wheel steering
  angle delta_L [rad]. Outputs: lateral acceleration a_y [m/s^2] and yaw rate r [rad/s] (ESP sensors).
  Valid below 0.4 g lateral acceleration on dry asphalt. v_ref = 50 m/s, open loop.
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.4 (pp. 42-46), eqs. (3.76)-(3.81), Tables 3.4-3.6; Examples 7.1, 11.2"

plant:
  domain: continuous
  ts: 0.1                  # printed: sampling time of the discrete model (3.77) and of Example 7.1
  states: [beta, r]
  inputs: [delta_L]
  outputs: [a_y, r_meas]
  A: [[-3.0551, -0.9750],          # (3.76)
      [29.8597, -3.4196]]
  B: [1.12, 40.9397]               # (3.76), one column
  C: [[-152.7568, 1.2493],         # (3.76)
      [0.0, 1.0]]
  D: [56.0, 0.0]                   # (3.76), one column

disturbances:
  # (3.78): road bank angle, roll angle and roll rate effects, d = [d1; d2; d3], E_d = [I2 0], F_d = [0 0 e1].
  # Y_phi, N_phi, h and I_xz are not given in the book, so d is only known by its bound.
  - name: d_roll_bank
    description: "road bank angle / body roll effects (3.78)"
    B: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]      # E_d (3.78)
    D: [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]      # F_d (3.78)
    bound: {l2: 0.046}                         # Example 11.2: delta_d,2 = 0.046 (delta_d,inf = 0.085 there)

noise:
  # (3.78): nu ~ N(0, diag(sigma_ay, sigma_r)). Table 3.5 gives standard deviations; "nominal" row:
  # a_y 0.05 m/s^2, yaw rate 0.2 deg/s = 3.4907e-03 rad/s. As VARIANCES (derived): 0.0025 and 1.2185e-05.
  # Example 7.1 prints Sigma_nu = diag(0.0025, 1.2172e-05) (rounded differently).
  # Process noise, Example 7.1: Sigma_eta = 0.0012 on the steering channel with E_eta = B_d of (3.77). Our noise
  # is held over each sample and B is discretised like u, so B = B of (3.76) gives E_eta,d = B_d exactly (derived).
  process:
    B: [1.12, 40.9397]                         # = plant B (3.76); ZOH at ts = 0.1 gives B_d = [-0.0653; 3.4462] (3.77)
    covariance: [[0.0012]]                     # Example 7.1: Sigma_eta = 0.0012
  measurement:
    covariance: [[0.0025, 0.0], [0.0, 1.2185e-05]]   # derived from Table 3.5 (std^2, r converted to rad/s)

faults:
  # (3.81): E_f = [0 0 B], F_f = [I2 D], f = [f1, f2, f3]
  - {name: f1, kind: sensor, output: a_y,    description: "lateral acceleration sensor (offset or ramp)"}
  - {name: f2, kind: sensor, output: r_meas, description: "yaw rate sensor (offset or ramp)"}
  - {name: f3, kind: actuator, input: delta_L,
     description: "steering angle measurement fault (constant). It enters like an input fault: E_f = B, F_f = D (3.81)"}

uncertainty:
  # (3.79)-(3.80): C'_aV = 103600 + dC, dC in [-10000, 0], C_aH = k C'_aV, k = 1.7278. The model is affine in
  # the one scalar dC: [dA dB; dC_mat dD] = dC * P. So the plant set is exactly the segment between the
  # plants at dC = -10000 and dC = 0, i.e. a 2-vertex polytope.
  # Per-unit matrices at v = 50 (derived from (3.80)):
  #   dA = [[-2.94897e-05, 2.41171e-07], [2.88221e-04, -3.30080e-05]],  dB = [1.08108e-05; 3.95171e-04],
  #   dC = [[-1.47449e-03, 1.20586e-05], [0, 0]],  dD = [5.40541e-04; 0].
  # Vertex 1 = nominal + (-10000) * per-unit (derived). Vertex 2 = nominal (dC = 0). E_d, F_d are not uncertain.
  polytopic:
    vertices:
      - A: [[-2.760203, -0.97741171], [26.97749, -3.08952]]   # derived: dC = -10000
        B: [1.011892, 36.98799]
        C: [[-138.0119, 1.128714], [0.0, 1.0]]
        D: [50.59459, 0.0]
      - A: [[-3.0551, -0.9750], [29.8597, -3.4196]]           # dC = 0: the nominal (3.76)
        B: [1.12, 40.9397]
        C: [[-152.7568, 1.2493], [0.0, 1.0]]
        D: [56.0, 0.0]

# No controller: the benchmark is open loop; the steering angle is the (measured) driver input.

design:
  method: fdf
  options:
    poles: [-6.0, -8.0]            # assumed: a little faster than the plant (eig A = -3.237 +/- 5.393j, derived)

evaluation:
  function: rms
  window: 2.0                      # assumed (20 samples)
  # assumed: the sensor noise is Gaussian, so the threshold is set from fault-free runs; they run on plants sampled from
  # the tyre-stiffness polytope (3.79)-(3.80), so the FAR target holds over the uncertainty too (Sec. 11.3).
  threshold: {method: simulation, far: 0.01, options: {plants: sampled}}

simulation:
  duration: 20.0                   # assumed; 200 samples
  # assumed: the book uses CARSIM double-lane-change data (not available). A 0.5 Hz sine steering of 0.01 rad
  # gives |a_y| = 2.1 m/s^2 < 0.4 g (derived from the frequency response at 0.5 Hz).
  input: {kind: sine, amplitude: [0.01], frequency: 0.5}
  runs: 200
  seed: 1
  scenarios:
    # Magnitudes from Table 3.6, converted to model units; the onset at 8 s is assumed.
    - {name: yaw_rate_offset_5deg, fault: f2, shape: step, start: 8.0, magnitude: 0.08727}   # 5 deg/s
    - {name: yaw_rate_ramp, fault: f2, shape: ramp, start: 8.0, slope: 0.0029089}            # 10 deg/s per min
    - {name: lat_acc_offset_2, fault: f1, shape: step, start: 8.0, magnitude: 2.0}           # 2 m/s^2
    - {name: lat_acc_ramp_4, fault: f1, shape: ramp, start: 8.0, slope: 4.0}                 # 4 m/s^2 per s
    - {name: steering_offset_15deg_wheel, fault: f3, shape: step, start: 8.0, magnitude: 0.014544}   # 15 deg read as steering-WHEEL degrees / i_L = 18, in rad (assumed reading)

# Requirements from the user's side: an ESP needs the yaw-rate and lateral-acceleration sensor faults of Table 3.6
# flagged within about a second, with at most a few false alarms per hundred manoeuvres on any tyre stiffness of
# (3.79)-(3.80). FAR: the threshold is set for 0.01; 0.04 allows for 200 runs (99 % binomial upper limit, see
# three_tank). Checked on the nominal plant and on the plants sampled from the polytope.
# Not required, because the noise makes them undetectable at the stated size within the run (the report gives the
# smallest detectable sizes): the yaw-rate ramp of 10 deg/s per min reaches the smallest detectable step
# (about 0.077 rad/s = 4.4 deg/s) only ~26 s after its onset, 12 s are simulated; the 15 deg steering-wheel offset
# (0.0145 rad at the wheel) is below the smallest detectable steering step (about 0.07 rad).
requirements:
  far: 0.04
  fdr: {yaw_rate_offset_5deg: 0.99, lat_acc_offset_2: 0.99, lat_acc_ramp_4: 0.99}
  max_delay: {yaw_rate_offset_5deg: 1.0, lat_acc_offset_2: 1.0, lat_acc_ramp_4: 1.0}

report: {formats: [html, md, json]}
