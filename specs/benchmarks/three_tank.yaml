# Three-tank system DTS200 (AMIRA): Ding (2008), Sec. 3.7.3, eqs. (3.66)-(3.68), Table 3.3;
# Examples 4.1-4.3, 10.1 and 11.1.
# Tags: "printed" = printed in the book, "# derived" = computed by us from printed data,
# "# corrected" = book typo fixed (the evidence is given), "# assumed" = our choice (the book is silent).
# The linear model is in deviation coordinates about the printed operating point h = (45, 15, 30) cm.
# (Note: that point is not an exact equilibrium of the nonlinear model: dh3/dt = +0.0056 cm/s there.
# See operating_point below; it does not matter for the linear model.)
fdi: 1
name: three_tank
description: >
  Laboratory three-tank system DTS200. Pumps feed tanks 1 and 2 (Q1, Q2 in cm^3/s). Tank 1 drains
  into tank 3, tank 3 into tank 2, and tank 2 into the reservoir. All three levels (cm) are measured.
  Linearised Torricelli model at h = (45, 15, 30) cm, open loop.
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.3 (pp. 38-41), eqs. (3.66)-(3.68); Examples 4.1, 10.1, 11.1"

plant:
  domain: continuous
  ts: 0.2                  # assumed: the book gives no sampling time (see the noise note below)
  states: [h1, h2, h3]     # deviations of the levels [cm]
  inputs: [Q1, Q2]         # deviations of the pump flows [cm^3/s]
  outputs: [h1_meas, h2_meas, h3_meas]
  A: [[-0.0085,  0.0,     0.0085],     # (3.66)
      [ 0.0,    -0.0195,  0.0084],     # corrected: printed -0.00195. Torricelli gives -0.019495; Example 4.1's denominator s^3+0.0449s^2+0.0005s needs trace -0.0449
      [ 0.0085,  0.0084, -0.0169]]
  B: [[0.0065, 0.0],                   # (3.66): 1/A_t = 1/154 rounded
      [0.0,    0.0065],
      [0.0,    0.0]]                   # corrected: the third row is garbled in the source ("0 0 0"); tank 3 has no pump
  C: [[1.0, 0.0, 0.0],
      [0.0, 1.0, 0.0],
      [0.0, 0.0, 1.0]]
  D: [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
  # Nonlinear 'true' plant for simulation: Torricelli model of Ding (2008), Sec. 3.7.3, Table 3.3,
  # with the corrections tagged below (s13 for the printed s12).
  # Coordinates: in these expressions h1..h3 are the ABSOLUTE levels [cm] and Q1, Q2 the absolute pump flows
  # [cm^3/s]. The linear model above is in deviations from operating_point (identity map: dh = h - h_op,
  # dQ = Q - Q_op; y_op = h_op). Every fault (f1..f5, theta_A1..A6) appears in the expressions, so none is
  # injected generically; the 3-channel sensor_offsets disturbance and the noise enter through their linear
  # columns (rule in fdi_cli/model/linearise.py).
  nonlinear:
    parameters:
      A_t: 154.0                       # tank cross-section [cm^2] (symbol "A" in the book)
      s13: 0.5                         # corrected: Table 3.3 lists "s12"; the model uses s13 (pipe 1->3) [cm^2]
      s23: 0.5                         # pipe 3->2 [cm^2]
      s0: 0.5                          # outlet of tank 2 [cm^2]
      a1: 0.46                         # outflow coefficients (Table 3.3)
      a2: 0.60
      a3: 0.45
      g: 981.0                         # assumed [cm/s^2]: not in Table 3.3; reproduces (3.66)
      Q1_max: 100.0                    # [cm^3/s]
      Q2_max: 100.0
    definitions:
      Q13: "(1 + theta_A4)*a1*s13*sign(h1 - h3)*sqrt(2*g*abs(h1 - h3))"   # theta_A4: plugging of pipe 1->3
      Q32: "(1 + theta_A6)*a3*s23*sign(h3 - h2)*sqrt(2*g*abs(h3 - h2))"   # theta_A6: plugging of pipe 3->2
      Q20: "(1 + theta_A5)*a2*s0*sqrt(2*g*maximum(h2, 0.0))"              # theta_A5: plugging of the outlet
      leak1: "theta_A1*sqrt(2*g*maximum(h1, 0.0))"     # theta_A1..A3: effective leak areas [cm^2]
      leak2: "theta_A2*sqrt(2*g*maximum(h2, 0.0))"
      leak3: "theta_A3*sqrt(2*g*maximum(h3, 0.0))"
      Q1_eff: "minimum(maximum(Q1 + f4, 0.0), Q1_max)"  # assumed: pump saturation 0..Q_max; f4, f5 pump faults
      Q2_eff: "minimum(maximum(Q2 + f5, 0.0), Q2_max)"
    dynamics:                          # dh/dt [cm/s]
      h1: "(Q1_eff - Q13 - leak1)/A_t"
      h2: "(Q2_eff + Q32 - Q20 - leak2)/A_t"
      h3: "(Q13 - Q32 - leak3)/A_t"
    outputs:                           # measured levels with additive sensor faults f1..f3 [cm]
      h1_meas: "h1 + f1"
      h2_meas: "h2 + f2"
      h3_meas: "h3 + f3"
    operating_point:
      # derived: the exact equilibrium with h1 = 45, h2 = 15 cm: h3 = (a1^2 h1 + a3^2 h2)/(a1^2 + a3^2),
      # Q1 = Q13, Q2 = Q20 - Q32. The printed point h3 = 30 is not an equilibrium (dh3/dt = +0.0056 cm/s for
      # any pump flows), so simulation starts here instead. Linearised here the model differs from (3.66)
      # by 1.0 % in A (Frobenius; max entry 1.4e-4: e.g. A11 = -0.008636 vs -0.0085) and 0.1 % in B (1/154
      # rounded); linearised at the printed point it reproduces (3.66) to its 4 printed decimals.
      x: [45.0, 15.0, 30.329630524]
      u: [39.020952242, 12.444570198]
    state_limits: {min: [0.0, 0.0, 0.0], max: [62.0, 62.0, 62.0]}   # assumed: empty tank / overflow at H_max = 62 cm

disturbances:
  # Chapter 3 gives no deterministic disturbance for DTS200. Example 11.1
  # treats sensor offsets as a bounded unknown input with F_d = I3 and |d| <= 0.05.
  - name: sensor_offsets
    description: "level-sensor offsets as unknown input (Example 11.1)"
    B: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    D: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    bound: {peak: 0.05}                # Example 11.1: delta_d = 0.05 cm
    signal: constant                   # assumed: an offset is constant during a run

noise:
  # Example 10.1 uses a DISCRETE-time model with E_eta = I3,
  # Sigma_eta = 0.1 I3 and Sigma_nu = 0.1 I3. Our noise is sampled at ts and held over each sample,
  # and B is discretised like u. B = I3/ts = 5 I3 then gives E_eta,d = int_0^ts e^{A tau} d tau * 5 I3
  # = I3 to within 2e-3 (derived). So the per-sample noise model is Example 10.1's. Change B if ts changes.
  process:
    B: [[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]]     # derived: = I3/ts (see above)
    covariance: [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]   # Example 10.1: Sigma_eta = 0.1 I3
  measurement:
    covariance: [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]   # Example 10.1: Sigma_nu = 0.1 I3

faults:
  # Additive faults, eq. (3.68): E_f = [0 B], F_f = [I3 0], f = [f1 .. f5].
  - {name: f1, kind: sensor, output: h1_meas, description: "offset/drift of level sensor 1 [cm]"}
  - {name: f2, kind: sensor, output: h2_meas, description: "level sensor 2 [cm]"}
  - {name: f3, kind: sensor, output: h3_meas, description: "level sensor 3 [cm]"}
  - {name: f4, kind: actuator, input: Q1, description: "pump 1 flow fault [cm^3/s]"}
  - {name: f5, kind: actuator, input: Q2, description: "pump 2 flow fault [cm^3/s]"}
  # Multiplicative (component) faults, eq. (3.68): Delta A_F = sum_i A_i theta_Ai.
  # Derived magnitude check: d sqrt(2 g h)/dh / A_t at h0 = 0.02144, 0.03713, 0.02626 (g = 981 cm/s^2), and
  # dQ20/dh2 / A_t = 0.01114. theta_A1..A3 are effective leak areas [cm^2] (extra outflow theta sqrt(2 g h)).
  # The linear term A_i theta only captures how the leak flow depends on the level. The constant part
  # theta sqrt(2 g h0) is not in (3.68), so in this deviation model a leak has a small effect.
  - name: theta_A1
    kind: multiplicative
    description: "leak in tank 1"
    A: [[-0.0214, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    range: [0.0, 0.5]                  # assumed: the book gives theta >= 0 only; 0.5 cm^2 = pipe cross-section s13
  - name: theta_A2
    kind: multiplicative
    description: "leak in tank 2"
    A: [[0.0, 0.0, 0.0], [0.0, -0.0371, 0.0], [0.0, 0.0, 0.0]]   # corrected: printed +0.0371; an extra outflow lowers A22, like A1 and A3
    range: [0.0, 0.5]                  # assumed (as theta_A1)
  - name: theta_A3
    kind: multiplicative
    description: "leak in tank 3"
    A: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -0.0262]]
    range: [0.0, 0.5]                  # assumed (as theta_A1)
  - name: theta_A4
    kind: multiplicative
    description: "plugging of pipe 1->3: Q13 -> (1 + theta) Q13"
    A: [[-0.0085, 0.0, 0.0085], [0.0, 0.0, 0.0], [0.0085, 0.0, -0.0085]]
    range: [-1.0, 0.0]                 # printed: theta_A4..A6 in [-1, 0]
  - name: theta_A5
    kind: multiplicative
    description: "plugging of the outlet of tank 2: Q20 -> (1 + theta) Q20"
    A: [[0.0, 0.0, 0.0], [0.0, -0.0111, 0.0], [0.0, 0.0, 0.0]]   # corrected: printed +0.0111; the Q20 part of A22 is -0.0111 (same convention as A4, A6)
    range: [-1.0, 0.0]
  - name: theta_A6
    kind: multiplicative
    description: "plugging of pipe 3->2: Q32 -> (1 + theta) Q32"
    A: [[0.0, 0.0, 0.0], [0.0, -0.0084, 0.0084], [0.0, 0.0084, -0.0084]]
    range: [-1.0, 0.0]

uncertainty:
  # (3.67) as printed: Delta A = Delta(t) H, Delta = diag(D1, D2, D3), sigma(Delta) <= 1.3620, H = A. Read as a
  # norm bound it admits D_i < -1: a row of A with its sign flipped, i.e. negative flow coefficients, and 29 % of
  # the plants sampled from it have a rising level mode (derived). No tank rig does that. Declared here instead
  # (derived) is the uncertainty of the same linearisation in the physical parameters: each linearised flow
  # coefficient k = d Q / d(dh) / A_t = a s sqrt(2g) / (2 A_t sqrt(dh)) of the three flows Q13, Q32, Q20
  # (k13 = 0.0085, k32 = 0.0084, k20 = 0.0111, the nominal level differences dh = 45-30, 30-15, 15-0 = 15 cm)
  # varies with the level differences the rig passes through, as (1 + theta) k with
  #   upper: theta = 1.362, the book's bound: k up to 2.362 k, i.e. dh down to 15/2.362^2 = 2.69 cm;
  #   lower: theta = sqrt(15/62) - 1 = -0.508: k at the largest difference, the tank height H_max = 62 cm.
  # A(theta) = A + sum theta_j M_j with M_j the k_j part of A (M13 = A_4, M32 = A_6, M20 = A_5 of the faults).
  # Every plant in this box is compartmental, A = -sum k_j e_j e_j^T with k_j > 0: symmetric negative definite,
  # so stable (derived), and the box's 8 corners are its extreme plants.
  parametric:
    parameters:
      - {name: k13, lower: -0.508, upper: 1.362, A: [[-0.0085, 0.0, 0.0085], [0.0, 0.0, 0.0], [0.0085, 0.0, -0.0085]]}
      - {name: k32, lower: -0.508, upper: 1.362, A: [[0.0, 0.0, 0.0], [0.0, -0.0084, 0.0084], [0.0, 0.0084, -0.0084]]}
      - {name: k20, lower: -0.508, upper: 1.362, A: [[0.0, 0.0, 0.0], [0.0, -0.0111, 0.0], [0.0, 0.0, 0.0]]}

# No controller. The book's decoupling controller (3.69)-(3.72) is nonlinear and has no printed gains,
# so the benchmark is used open loop (as in Examples 4.1-4.3, 10.1, 11.1).

design:
  # No gain given, so fdf uses its default: the steady-state Kalman/Riccati gain for the declared noise, and as
  # post-filter the whitening (C P C^T + R)^(-1/2) of its residual. This follows Example 10.1, which uses a
  # Kalman-filter residual generator. assumed: placed poles (e.g. -0.1 .. -0.14)
  # make a slow observer. It lets the process noise dominate the residual and detects the 5 cm offset in only a
  # few runs (our trial).
  method: fdf

evaluation:
  function: rms
  window: 3.2                          # Example 10.1: s + 1 = 16 samples (s = 15), i.e. 3.2 s at our ts
  threshold: {method: simulation, far: 0.01}   # assumed: the noise is Gaussian, so the threshold is set from fault-free runs

simulation:
  duration: 600.0                      # assumed; 3000 samples. Plant time constants are 35 s .. 520 s
  input: {kind: step, value: [5.0, 5.0], start: 0.0}   # assumed: moves the levels off the linearisation point so that the multiplicative faults act
  runs: 200
  seed: 1
  scenarios:
    - {name: sensor1_offset_5cm, fault: f1, shape: step, start: 12.0, magnitude: 5.0}   # Examples 10.1 / 11.1: 5 cm offset at t = 12 s
    - {name: sensor2_offset_10cm, fault: f2, shape: step, start: 100.0, magnitude: 10.0}  # assumed: a displaced level sensor, above the smallest detectable step (8.3 cm)
    - {name: pump1_failure, fault: f4, shape: step, start: 100.0, magnitude: -39.0}     # assumed: pump 1 stops (Q1 = 39.0 cm^3/s at the operating point)
    - {name: leak_tank1, fault: theta_A1, shape: step, start: 100.0, magnitude: 0.02}   # assumed; small effect in the linear model, see faults
    - {name: plug_13_half, fault: theta_A4, shape: step, start: 100.0, magnitude: -0.5} # assumed

# Requirements from the user's side (Examples 10.1 / 11.1): the 5 cm offset of level sensor 1 detected at once,
# with about one false alarm per hundred runs (threshold for FAR 0.01; with 200 assessment runs the 99 % binomial
# upper limit around 0.01 is about 0.035, hence 0.04), on the nominal plant and on the plants sampled from the
# uncertainty above (far_on: both; measured, seed 1: FAR 0.01 nominal, 0.02 on 50 sampled plants, none unstable;
# under the printed (3.67) read as a norm bound it was 0.12, with 14 of 50 sampled plants unstable).
# The book's only fault scenario is that offset (Examples 10.1, 11.1: 5 cm at t = 12 s); the other scenarios are
# ours. The noise is Example 10.1's per sample (Sigma_eta = Sigma_nu = 0.1 I3). The book gives no sampling time,
# but with ts = 0.2 s this noise model reproduces Example 10.1's Kalman gains (L = Y C^T (C Y C^T + R)^-1,
# Y = P(k|k)) to 1.5e-3 (derived: one-sensor gain 0.3818, 0.0460, 0.1113 vs printed 0.3816, 0.0452, 0.1107; with
# the printed A22 = -0.00195 it would be 0.3819, 0.5695, 0.3146). Per second this noise is strong: 0.1 cm^2 per
# 0.2 s sample is a random inflow of ~240 cm^3/s rms (derived).
# Smallest detectable sizes with this design (report table): a sensor step of 8.3 cm at its best instant (the
# 5 cm offset is detected in every run although below that guarantee), hence the 10 cm sensor-2 offset, required
# too. Not detectable here, so not required: a slow sensor drift (the Kalman filter takes a constant sensor fault
# into its state estimate; smallest detectable constant 530-930 cm), the pump failure (smallest detectable step
# ~1.7e3 cm^3/s, 17 times the pump's range, against that random inflow; even an integrating test would need
# ~70 s to see the pump stop, derived as an order of magnitude), and the leak and the plugging (multiplicative,
# small in the linear model). The report shows their verdicts: not detected.
requirements:
  far: 0.04
  far_on: both
  fdr: {sensor1_offset_5cm: 0.95, sensor2_offset_10cm: 0.95}
  max_delay: {sensor1_offset_5cm: 1.0, sensor2_offset_10cm: 1.0}

report: {formats: [html, md, json]}
