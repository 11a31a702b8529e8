# Inverted pendulum LIP100 (AMIRA): Ding (2008), Sec. 3.7.2, eqs. (3.57)-(3.65), Table 3.2;
# Examples 5.4 and 9.3.
# Tags: printed / "# derived" / "# corrected" / "# assumed" (see three_tank.yaml).
# Linear model in NORMALISED coordinates x = [n11 r, n22 Phi, n33 r_dot, n44 Phi_dot] (all in volts),
# linearised at the upright position. The open loop is UNSTABLE (eig A = 0, 4.4926, -4.7901, -1.7535, derived),
# so the spec includes the book's observer-based controller (3.62)-(3.63) and runs closed loop.
fdi: 1
name: inverted_pendulum
description: >
  A cart driven by a current-controlled DC motor through a belt carries a pendulum rod. Input: control
  voltage u [V] (force F = K_r u, K_r = 2.6 N/V). Measured: cart position r, pendulum angle Phi and cart
  velocity r_dot, all normalised to volts. The loop is closed by an observer-based state feedback with
  disturbance compensation (eqs. 3.62-3.63). The reference w is for x1 (normalised cart position).
source: "S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008, Sec. 3.7.2 (pp. 34-38), eqs. (3.57)-(3.65); Examples 5.4, 9.3"

plant:
  domain: continuous
  ts: 0.03                 # printed: sampling time of the discrete model (3.58)
  states: [x1_r, x2_phi, x3_rdot, x4_phidot]
  inputs: [u]
  outputs: [y_r, y_phi, y_rdot]
  A: [[0.0,  0.0,      -1.95,    0.0],        # (3.57)
      [0.0,  0.0,       0.0,     1.0],
      [0.0, -0.12864,  -1.9148, -0.0082],     # A[3][4] kept as printed. Table 3.2 physics gives +8.16e-04, but (3.58) was computed from -0.0082 (its A_d[3][4] = -2.962e-04 is reproduced only with -0.0082)
      [0.0, 21.4745,   26.31,   -0.1362]]
  B: [0.0, 0.0, -6.1343, 84.303]               # (3.57), one column
  C: [[1.0, 0.0, 0.0, 0.0],                    # corrected: printed with a missing column; C = [I3 0] (r, Phi, r_dot measured)
      [0.0, 1.0, 0.0, 0.0],
      [0.0, 0.0, 1.0, 0.0]]
  D: [[0.0], [0.0], [0.0]]
  # Nonlinear 'true' plant for simulation: eqs. (3.55)-(3.56) of Ding (2008), Sec. 3.7.2, reconstructed from
  # the Lagrange equations (Phi from the upright;
  # corrected: beta uses sin^2 Phi, a35 = Theta N/N01^2, a45 = -N^2/N01^2, the dots lost in the print restored).
  # Coordinates: the expressions are written in the spec's NORMALISED states x = T [r, Phi, r_dot, Phi_dot],
  # T = diag(n11, n22, n33, n44) (volts); the definitions r = x1_r/n11, ... recover the physical variables
  # [m, rad, m/s, rad/s], and dx/dt = T d[r, Phi, r_dot, Phi_dot]/dt. The operating point is the upright rest
  # position (all zero, u = 0), so deviation and absolute coordinates coincide. The friction d_friction and
  # the actuator fault f_A are in volts like u (E_d = E_fA = B): F_sum = K_r (u + f_A + d_friction).
  # Linearised at the origin this reproduces (3.57) entrywise to <= 4e-4 relative, except A[3][4]
  # (1-based): physics gives +8.16e-4, (3.57) prints -0.0082 (kept in A above, see its comment).
  # Validity range (book): |F| <= 20 N, |r| <= 0.5 m, |Phi| <= 10 deg; no state_limits (the track end is
  # not modelled).
  nonlinear:
    parameters:                        # Table 3.2
      K_r: 2.6                         # [N/V]: F = K_r u
      n11: 14.9                        # [V/m]
      n22: -52.27                      # [V/rad]
      n33: -7.64                       # [Vs/m]
      n44: -52.27                      # [Vs/rad]
      M: 3.529                         # [kg] cart + pendulum (M0 + M1 = 3.2 + 0.329)
      Theta: 0.072                     # [kg m^2] pendulum inertia about the pivot
      N: 0.1446                        # [kg m] = M1 l_s
      N01_sq: 0.23315                  # [kg^2 m^2] = M Theta - N^2 (printed; 0.23318 from M, Theta, N)
      F_r: 6.2                         # [kg/s] cart friction
      C: 0.009                         # [kg m^2/s] pendulum friction
      g: 9.81                          # assumed [m/s^2]
    definitions:
      r: "x1_r/n11"
      Phi: "x2_phi/n22"
      r_dot: "x3_rdot/n33"
      Phi_dot: "x4_phidot/n44"
      F_sum: "K_r*(u + f_A + d_friction)"      # force [N]; friction lumped into d (Sec. 3.7.2)
      den: "N01_sq + N**2*sin(Phi)**2"          # = N01^2 / beta(Phi)
      r_ddot: "(-N**2*g*sin(Phi)*cos(Phi) - Theta*F_r*r_dot + N*C*Phi_dot*cos(Phi) + Theta*N*Phi_dot**2*sin(Phi) + Theta*F_sum)/den"
      Phi_ddot: "(M*N*g*sin(Phi) - M*C*Phi_dot + N*F_r*r_dot*cos(Phi) - N**2*Phi_dot**2*sin(Phi)*cos(Phi) - N*F_sum*cos(Phi))/den"
    dynamics:                          # d/dt of the normalised states [V/s]
      x1_r: "n11*r_dot"
      x2_phi: "n22*Phi_dot"
      x3_rdot: "n33*r_ddot"
      x4_phidot: "n44*Phi_ddot"
    outputs:                           # normalised measurements with the additive sensor faults (3.60)
      y_r: "x1_r + f_S1"
      y_phi: "x2_phi + f_S2"
      y_rdot: "x3_rdot + f_S3"
    operating_point:                   # corrected: printed r = 1 m is outside |r| <= 0.5 m; r drops out anyway
      x: [0.0, 0.0, 0.0, 0.0]
      u: [0.0]

disturbances:
  # Friction forces (Coulomb, static) lumped into d with F_sum = F + d, so E_d = B (3.57). The book gives no
  # friction values. Example 9.3 uses delta_d,inf = 0.0096.
  - name: d_friction
    B: [0.0, 0.0, -6.1343, 84.303]             # E_d = B (3.57)
    D: [0.0, 0.0, 0.0]
    bound: {peak: 0.0096}                      # Example 9.3: delta_d,inf = 0.0096

# noise: the book states y = C x + upsilon with upsilon ~ N(0, Sigma), but gives no Sigma, so there is none here.

faults:
  # (3.60): E_f = [B 0 0 0], F_f = [0 I3], f = [f_A, f_S1, f_S2, f_S3]
  - {name: f_A,  kind: actuator, input: u,      description: "actuator (motor voltage) fault"}
  - {name: f_S1, kind: sensor,   output: y_r,    description: "cart position sensor r"}
  - {name: f_S2, kind: sensor,   output: y_phi,  description: "pendulum angle sensor Phi"}
  - {name: f_S3, kind: sensor,   output: y_rdot, description: "cart velocity sensor r_dot"}

uncertainty:
  # (3.59) as printed: [dA dB dE] = E Delta(t) [G H H], sigma_max(Delta) <= 1.7221, Delta 2x3 =
  # [[da32 da33 da34], [da42 da43 da44]] (second row printed "da42 da44 da44", corrected). Read as a norm bound
  # it lets a32 = -0.129 and a34 = -0.0082 move by up to 1.72 and b3, b4 by 5.5: 48 of 50 closed loops sampled
  # from it are unstable (measured), which no pendulum with these masses and frictions does. Declared here instead
  # (derived) is the uncertainty the book names for (3.59), that of the linearisation, over the model's validity
  # range |Phi| <= 10 deg (Sec. 3.7.2): the Jacobian of the nonlinear model (3.55)-(3.56) with Table 3.2's
  # parameters at Phi = +-10 deg (both the same: the Jacobian is even in Phi; at rest, u = 0) differs from the one
  # at Phi = 0 by dA32 = +0.00875, dA33 = +0.00516, dA42 = -0.497, dA43 = -0.470, dA44 = +0.0004 and
  # db3 = +0.0165, db4 = -1.504 (about 2 %). The polytope's vertices are (3.57) and (3.57) plus these deltas;
  # E_d = B moves with B. No sampled closed loop grows (measured).
  polytopic:
    vertices:
      - {A: [[0.0, 0.0, -1.95, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, -0.12864, -1.9148, -0.0082], [0.0, 21.4745, 26.31, -0.1362]]}   # (3.57)
      - A: [[0, 0, -1.95, 0], [0, 0, 0, 1], [0, -0.11989, -1.9096, -0.00821], [0, 20.978, 25.84, -0.13583]]
        B: [[0], [0], [-6.11776], [82.7986]]
        Ed: [[0], [0], [-6.11776], [82.7986]]

controller:
  # (3.62)-(3.63): an observer for [x; d] (d modelled constant) and u = -K x_hat - d_hat + V w, with
  #   L = [L1; L2] = [[6.9983, -0.0025, -1.9544], [-0.2552, 13.7523, -13.2474], [-0.4027, 0.0192, 11.9981],
  #                   [3.5602, 64.3490, -158.1113], [0.4596, -0.2586, -7.7164]],
  #   K = [-2.1000, 2.2151, 3.8604, 0.4819],  V = -2.1  (printed).
  # Written as positive feedback from y (derived): controller state x_c = [x_hat; d_hat],
  #   A_c = [[A - B K - L1 C, E_d - B], [-L2 C, 0]]  (E_d = B, so the last column is 0),
  #   B_c = [L1; L2],  C_c = [-K, -1],  D_c = 0,  Bw = [B V; 0],  Dw = V.
  # Closed-loop eigenvalues (derived; separation principle, eq. 3.64): eig(A - B K) = -5.412 +/- 0.484j,
  # -4.086 +/- 0.270j, and the augmented-observer eigenvalues -6.0, -6.5, -7.0, -7.5, -7.8. All stable.
  # The DC gain from w to y_r is 1.
  feedback: positive
  A: [[ -6.9983,     0.0025,       0.0044,       0.0,         0.0],
      [  0.2552,   -13.7523,      13.2474,       1.0,         0.0],
      [-12.47933,   13.44024793,   9.76795172,   2.94791917,  0.0],
      [173.4761,  -229.6140753,  -141.0220012,  -40.7618157,  0.0],
      [ -0.4596,     0.2586,       7.7164,       0.0,         0.0]]
  B: [[ 6.9983,  -0.0025,   -1.9544],
      [-0.2552,  13.7523,  -13.2474],
      [-0.4027,   0.0192,   11.9981],
      [ 3.5602,  64.3490, -158.1113],
      [ 0.4596,  -0.2586,   -7.7164]]
  C: [[2.1, -2.2151, -3.8604, -0.4819, -1.0]]
  D: [[0.0, 0.0, 0.0]]
  Bw: [0.0, 0.0, 12.88203, -177.0363, 0.0]    # derived: [B V; 0] with V = -2.1
  Dw: [[-2.1]]                                 # V (printed)

# Two designs side by side; the first is the one assessed. The friction enters like the actuator (E_d = B), so
# the decoupled observer (Alg. 6.12) cannot see f_A (its R_f is zero, as the report shows); the fdf sees all
# four faults at the price of a friction-driven threshold.
designs:
  - name: fdf_book_L
    method: fdf
    options:
      # The LCF observer gain printed in Sec. 3.7.2 (the LCF of (3.57)). The text says it places the poles at
      # -6, -6.5, -7, -7.5, but eig(A - L C) = -6.169, -6.999, -7.817, -13.815 (derived, stable). The stated
      # poles are those of the augmented observer in the controller.
      L: [[ 6.9983, -0.0025,   -1.9544],
          [-0.2552, 13.7523,  -13.2474],
          [-0.4027,  0.0192,   11.9981],
          [ 3.5602, 64.3490, -158.1113]]
      # The book's residual r = y - C x_hat (Sec. 3.7.2; V = I as in Ex. 9.3), not the default whitening post-filter.
      V: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
  - name: uido
    method: uido

evaluation:
  function: peak
  window: 10.0                                 # Example 9.3: evaluation window 10 s (J_th,peak,peak)
  threshold: {method: norm}

simulation:
  duration: 30.0                               # assumed; 1000 samples
  # Reference w for x1 (normalised cart position, V). assumed: a smooth stand-in for a square
  # wave of period 20 s. The controller then needs |u| <= 0.06 V, within Example 9.3's delta_u,inf = 0.1 (derived).
  input: {kind: sine, amplitude: [1.0], frequency: 0.05}
  runs: 200
  seed: 1
  scenarios:
    - {name: angle_sensor_unit_step, fault: f_S2, shape: step, start: 20.0, magnitude: 1.0}   # Example 5.4, Fig. 5.2: unit step fault in the angle sensor at 20 s
    - {name: cart_velocity_sensor, fault: f_S3, shape: step, start: 6.0, magnitude: 0.5}      # Examples 9.3/9.4: fault at 6 s; magnitude 0.5 assumed (not printed)
    - {name: actuator_offset, fault: f_A, shape: step, start: 10.0, magnitude: 0.2}           # Example 6.4: "faults after the 10th second"; magnitude assumed
    - {name: position_sensor_drift, fault: f_S1, shape: ramp, start: 15.0, slope: 0.05}       # assumed

# Requirements from the user's side (Examples 5.4, 9.3): every sensor and actuator fault of the scenarios detected in
# every run within half a second (the pendulum falls within about a second of a wrong feedback), and no false alarm
# for any friction within Example 9.3's bound (J_th,peak,peak: FAR 0 by construction on the nominal plant).
# far_on: both: the FAR is checked on the nominal loop and on 50 loops sampled from the linearisation polytope
# above (measured, seed 1: FAR 0 on both with the norm threshold; the uncertainty as printed, read as a norm
# bound, made 48 of 50 sampled closed loops unstable).
requirements:
  far: 0.0
  far_on: both
  fdr: 0.99
  max_delay: 0.5

report: {formats: [html, md, json]}
