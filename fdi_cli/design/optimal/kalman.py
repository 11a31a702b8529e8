"""Kalman-filter residual generator (Ding 2008, Sec. 7.2, Alg. 7.1 and eqs. 7.70–7.75, with the
roles of X and Y corrected: (7.70) uses Y, not X).

Discrete model x(k+1) = A x + B u + E_η η,  y = C x + D u + ν,  E[ηηᵀ] = Σ_η, E[ννᵀ] = Σ_ν > 0
(continuous plants are sampled with ``plant.ts``; the plant's process noise (B_w, Q_w) is held over
each sample as in the simulator, so E_η = B_w,d and Σ_η = Q_w; Σ_ν = R_v).

Steady state:  X = lim P(k|k−1) solves X = A X Aᵀ − A X Cᵀ (C X Cᵀ + Σ_ν)⁻¹ C X Aᵀ + E_η Σ_η E_ηᵀ,
filter gain L = X Cᵀ Σ_r⁻¹, Σ_r = C X Cᵀ + Σ_ν (innovation covariance), Y = (I − LC) X,
predictor (FDF) gain L_p = A L. The residual is the innovation r(k) = y(k) − C x̂(k|k−1) − D u(k),
zero-mean white with covariance Σ_r in the fault-free case.

Realisations from [u; y]: ``form: predictor`` — x̂(k+1|k) = (A − L_p C) x̂ + (B − L_p D) u + L_p y,
r = y − C x̂ − D u (order n); ``form: filter`` — state [x̂(k−1|k−1); u(k−1)] (order n + k_u), the
recursion of Alg. 7.1 itself. Both give the same innovation sequence.

The time-varying filter of Alg. 7.1 (``steady_state: false``) is not an LTI system: the gain
sequence L(k) from P(0|0) = P_o is computed and reported (with its convergence to the steady state),
:func:`kalman_filter_run` runs it on data, and the exported generator is the steady-state one.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.spec.schema import Bool, F, Map, Matrix, Num, Str

OPTIONS = Map({
    "Q": F(Matrix("process-noise covariance Sigma_eta (q x q); default: plant noise Q_w", square=True)),
    "R": F(Matrix("measurement-noise covariance Sigma_nu (m x m, > 0); default: plant noise R_v", square=True)),
    "E_eta": F(Matrix("process-noise input E_eta (n x q, discrete); default: the sampled plant B_w")),
    "steady_state": F(Bool("steady-state filter (default); false also computes the time-varying gains of Alg. 7.1"),
                      default=True),
    "form": F(Str(enum=["predictor", "filter"], doc="realisation: predictor x(k+1|k) (order n, FDF gain A L) or "
                                                   "filter x(k|k) (Alg. 7.1, order n + k_u)"), default="predictor"),
    "P0": F(Matrix("initial covariance P(0|0) for the time-varying gains (default: identity)", square=True)),
    "horizon": F(Num(integer=True, minimum=1, maximum=100000,
                     doc="number of steps of the time-varying recursion (default: until converged, <= 10000)")),
})


def steady_state_kalman(A, C, Q, R) -> dict:
    """Solve the filter DARE (7.73) and return X, Y, the filter gain L, the predictor gain A L and Σ_r.

    ``Q`` = E_η Σ_η E_ηᵀ (n × n), ``R`` = Σ_ν. Verified by the Riccati solver (residual, X ⪰ 0, A − A L C
    stable); the residual and the estimator eigenvalues are returned in ``checks``."""
    from fdi_cli.numerics.factorization import solve_filter_riccati

    n = A.shape[0]
    try:
        ric = solve_filter_riccati(A, C, Q, R, None, True, "the filter Riccati equation (7.73)")
    except NumericsError as exc:
        raise MethodNotApplicable("kalman", f"{exc}; needs (C, A) detectable and (A, E_η Σ_η^½) without uncontrollable "
                                  "modes on the unit circle", ["fdf"]) from None
    X, Sr = ric.P, ric.H
    L = np.linalg.solve(Sr, C @ X).T  # X Cᵀ Σ_r⁻¹
    Y = (np.eye(n) - L @ C) @ X
    Lp = ric.L  # the predictor gain A X Cᵀ Σ_r⁻¹ = A L
    scale = max(np.linalg.norm(A @ X @ A.T), np.linalg.norm(X), np.linalg.norm(Q), 1e-300)
    ev = ric.closed_loop
    checks = {"dare_relative_residual": ric.residual,
              "Y_relation_relative": float(np.linalg.norm(A @ Y @ A.T + Q - X) / scale),
              "estimator_eigenvalues": [[float(z.real), float(z.imag)] for z in ev],
              "spectral_radius": float(np.max(np.abs(ev))) if n else 0.0}
    return {"X": X, "Y": Y, "L": L, "Lp": Lp, "Sigma_r": Sr, "checks": checks}


def time_varying_gains(A, C, Q, R, P0, horizon: int | None = None, tol: float = 1e-12) -> dict:
    """Alg. 7.1 covariance recursion from P(0|0) = P_o: P(k|k−1), L(k), Σ_r(k) (Joseph-form update). Stops after ``horizon`` steps or when P(k|k−1) settles."""
    n = A.shape[0]
    P = np.asarray(P0, float)
    Ls, Srs, Ps = [], [], []
    kmax = horizon or 10000
    prev = None
    converged = None
    for k in range(1, kmax + 1):
        Pp = A @ P @ A.T + Q
        Sr = C @ Pp @ C.T + R
        L = np.linalg.solve(Sr, C @ Pp).T
        IK = np.eye(n) - L @ C
        P = IK @ Pp @ IK.T + L @ R @ L.T
        P = (P + P.T) / 2
        Ls.append(L)
        Srs.append(Sr)
        Ps.append(Pp)
        if prev is not None and np.linalg.norm(Pp - prev) <= tol * max(np.linalg.norm(Pp), 1e-300):
            converged = k
            if horizon is None:
                break
        prev = Pp
    return {"L": np.array(Ls), "Sigma_r": np.array(Srs), "P_pred": np.array(Ps), "converged_at": converged}


def kalman_filter_run(A, B, C, D, Q, R, u, y, x0=None, P0=None) -> dict:
    """Run the time-varying Kalman filter of Ding 2008, Alg. 7.1 on data (u: N × k_u, y: N × m).

    Returns the innovations r(k) = y(k) − C x̂(k|k−1) − D u(k), their covariances Σ_r(k), the gains L(k)
    and the filtered states x̂(k|k). ``Q`` = E_η Σ_η E_ηᵀ; x̂(0|−1) = x0 (default 0), P(0|−1) = P0."""
    n = A.shape[0]
    u = np.asarray(u, float).reshape(len(y), -1)
    y = np.asarray(y, float)
    x = np.zeros(n) if x0 is None else np.asarray(x0, float)
    P = np.eye(n) if P0 is None else np.asarray(P0, float)
    N = y.shape[0]
    r = np.zeros_like(y)
    Srs = np.zeros((N, y.shape[1], y.shape[1]))
    xf = np.zeros((N, n))
    Ls = np.zeros((N, n, y.shape[1]))
    for k in range(N):
        Sr = C @ P @ C.T + R
        L = np.linalg.solve(Sr, C @ P).T
        r[k] = y[k] - C @ x - D @ u[k]
        xk = x + L @ r[k]
        IK = np.eye(n) - L @ C
        Pf = IK @ P @ IK.T + L @ R @ L.T
        xf[k], Srs[k], Ls[k] = xk, Sr, L
        x = A @ xk + B @ u[k]
        P = A @ Pf @ A.T + Q
    return {"innovation": r, "Sigma_r": Srs, "L": Ls, "x_filtered": xf}


def design_kalman(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 7.1 / (7.70)–(7.75): steady-state Kalman residual generator (innovation)."""
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.statespace import SS

    p = plant.sampled("kalman", "to be sampled (Alg. 7.1 is discrete)")
    A, B, C, D = p.A, p.B, p.C, p.D
    n, m, ku = p.n, p.m, p.ku
    E = opts.get("E_eta") if opts.get("E_eta") is not None else p.Bw
    Qs = opts.get("Q") if opts.get("Q") is not None else p.Qw
    R = opts.get("R") if opts.get("R") is not None else p.Rv
    if R is None:
        raise MethodNotApplicable("kalman", "no measurement-noise covariance: declare plant noise (R_v) or give option R",
                                  ["fdf"])
    if R.shape != (m, m):
        raise MethodNotApplicable("kalman", f"Sigma_nu must be {m}x{m}, got {R.shape[0]}x{R.shape[1]}")
    R = (R + R.T) / 2
    if np.min(np.linalg.eigvalsh(R)) <= 0:
        raise MethodNotApplicable("kalman", "Sigma_nu must be positive definite (Ding 2008, eq. 7.60)")
    if E is None or Qs is None:
        if E is None and Qs is None:
            Q = np.zeros((n, n))
            q = 0
        else:
            raise MethodNotApplicable("kalman", "give both the process-noise input (plant B_w or option E_eta) and its "
                                      "covariance (plant Q_w or option Q)")
    else:
        if E.shape[0] != n or Qs.shape != (E.shape[1], E.shape[1]):
            raise MethodNotApplicable("kalman", f"E_eta must be {n} x q and Sigma_eta q x q (got {E.shape}, {Qs.shape})")
        if np.min(np.linalg.eigvalsh((Qs + Qs.T) / 2)) < -1e-12 * max(np.abs(Qs).max(), 1e-300):
            raise MethodNotApplicable("kalman", "Sigma_eta must be positive semidefinite")
        Q = E @ ((Qs + Qs.T) / 2) @ E.T
        q = E.shape[1]
    ss = steady_state_kalman(A, C, Q, R)
    L, Lp, Sr = ss["L"], ss["Lp"], ss["Sigma_r"]
    form = opts.get("form", "predictor")
    if form == "predictor":
        gen = SS(A - Lp @ C, np.hstack([B - Lp @ D, Lp]), -C, np.hstack([-D, np.eye(m)]), p.ts)
    else:
        # state ξ = [x̂(k−1|k−1); u(k−1)]: x̂(k|k−1) = A ξ1 + B ξ2, r = y − C x̂(k|k−1) − D u
        IK = np.eye(n) - L @ C
        Ag = np.block([[IK @ A, IK @ B], [np.zeros((ku, n)), np.zeros((ku, ku))]])
        Bg = np.block([[-L @ D, L], [np.eye(ku), np.zeros((ku, m))]])
        Cg = np.hstack([-C @ A, -C @ B])
        gen = SS(Ag, Bg, Cg, np.hstack([-D, np.eye(m)]), p.ts)
    checks = dict(ss["checks"])
    checks.update({"form": form, "gain_reported_as_L": "filter gain L = X Cᵀ Σ_r⁻¹ (Ding 2008, eq. 7.66)",
                   "innovation_covariance": Sr.tolist(), "noise_inputs": q,
                   "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
                   "known_input_decoupling": relative_transfer(plant, gen, "u")})
    mats = {"L": L, "L_predictor": Lp, "X": ss["X"], "Y": ss["Y"], "Sigma_r": Sr}
    notes = []
    if not opts.get("steady_state", True):
        P0 = opts.get("P0") if opts.get("P0") is not None else np.eye(n)
        if P0.shape != (n, n):
            raise MethodNotApplicable("kalman", f"P0 must be {n}x{n}")
        tv = time_varying_gains(A, C, Q, R, P0, opts.get("horizon"))
        mats["L_sequence"] = tv["L"]
        mats["Sigma_r_sequence"] = tv["Sigma_r"]
        checks["time_varying_converged_at"] = tv["converged_at"]
        checks["time_varying_final_gain_error"] = float(np.linalg.norm(tv["L"][-1] - L) / max(np.linalg.norm(L), 1e-300))
        notes.append("time-varying gains L(k) of Alg. 7.1 reported in matrices (L_sequence); the exported generator is "
                     "the steady-state filter they converge to (use kalman_filter_run for the on-line recursion)")
    names = tuple(f"r{i + 1}" for i in range(m))
    return DesignResult(ResidualGenerator(gen, "kalman", opts, names, mats), checks=checks, notes=notes)


def _applies(plant):
    if plant.m == 0:
        return "the plant has no outputs"
    if not plant.can_be_sampled:
        return "a continuous plant needs plant.ts (Alg. 7.1 is a discrete-time filter)"
    return None


def _needs(plant, opts: dict) -> str | None:
    """The condition of Alg. 7.1 that an option can meet: Σ_ν from the plant's R_v or option R."""
    if plant.Rv is None and opts.get("R") is None:
        return "no measurement-noise covariance: declare plant noise (R_v) or give option R"
    return None


METHODS = [Method(
    name="kalman",
    invariance=("per output the same residual in any writing, but the residual is the innovation y − ŷ in the units of "
                "the outputs (Ding 2008, Sec. 7.2): its norm weighs the outputs by their units (evaluation chi2 "
                "normalises it by its covariance)"),
    section="Ding 2008, Sec. 7.2, Alg. 7.1 and eqs. (7.70)-(7.75)",
    summary="Kalman-filter residual generator: the innovation y - C x(k|k-1) - D u, white with covariance Sigma_r",
    options=OPTIONS,
    conditions="discrete (or sampled with plant.ts); Sigma_nu > 0 (plant R_v or option R); (C, A) detectable, "
               "no uncontrollable unit-circle modes of (A, E_eta)",
    applies=_applies,
    design=design_kalman,
    needs=_needs,
    priority=1,
)]
