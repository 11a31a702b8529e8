"""Fault detection filter (Ding 2008, Sec. 5.4, eqs. 5.26–5.28).

    x̂' = A x̂ + B u + L (y − C x̂ − D u),      r = V (y − C x̂ − D u)

Implementation form from [u; y]: (A − LC, [B − LD, L], −VC, [−VD, V]). The observer gain L is
given, placed at given poles, or (default) the steady-state Kalman/Riccati gain (Ding 2008, Sec. 7.2) with the
weights of :func:`default_filter_weights` — the declared noise, or the plant's own input directions when none
is declared — which exists whenever (C, A) is detectable. The default post-filter is the residual whitening of
the Kalman filter / unified solution (Ding 2008, Sec. 7.10, Thm 7.18): V = (C P Cᵀ + R)^{−1/2}, P the
steady-state estimation error covariance of the gain used for the same weights (:func:`residual_whitening`), so
that the residual does not depend on the units the outputs are written in (y → S y changes V r only by an
orthogonal factor, which leaves ‖r‖ unchanged).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS, eigenvalues
from fdi_cli.spec.schema import F, Map, Matrix, Poles

OPTIONS = Map({
    "poles": F(Poles("observer poles (eigenvalues of A − LC); n values")),
    "L": F(Matrix("observer gain L (n x m), used as given")),
    "V": F(Matrix("constant post-filter V (q x m); default: the residual whitening (C P C^T + R)^(-1/2), P the "
                  "estimation error covariance for the default filter weights")),
}, exclusive=[("poles", "L")])


def detectability_defect(A: np.ndarray, C: np.ndarray, discrete: bool) -> str | None:
    """PBH test on the unstable eigenvalues: None if (C, A) is detectable, else the failed mode."""
    from fdi_cli.numerics.parity import time_scale

    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    unstable = lam[unstable_mask(lam, discrete)]
    if unstable.size == 0:
        return None
    # balanced, time-scaled and row-normalised copy (stiff plants such as EHSA need it)
    alpha, (Ah, Ch), _ = time_scale(A, C=C, output_scaling=True, alpha=None if not discrete else 1.0)
    for z in unstable:
        M = np.vstack([(z / alpha) * np.eye(n) - Ah, Ch])
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-10 * sv[0]:
            return f"(C, A) is not detectable: the mode λ = {z:.4g} is unobservable and not stable"
    return None


def riccati_gain(A, C, Q, R, discrete: bool, decay: float = 0.0) -> np.ndarray:
    """Steady-state Kalman (predictor) gain of the filter Riccati equation with weights Q, R, verified
    (:func:`fdi_cli.numerics.factorization.solve_filter_riccati`). Solved on the normalised outputs W y
    (W R Wᵀ = I, :func:`~fdi_cli.numerics.factorization.inv_sqrt_psd`): the same P, and L = L̂ W, but outputs
    written in very different units do not strain the solver. ``decay`` > 0 prescribes a degree of stability
    (Anderson and Moore's shifted equation): the equation for A + decay·I (continuous; eig(A − LC) then has real
    parts below −decay) or for (1 + decay)·A with L = L̂/(1 + decay) (discrete; |eig(A − LC)| < 1/(1 + decay))."""
    from fdi_cli.numerics.factorization import inv_sqrt_psd, solve_filter_riccati

    W = inv_sqrt_psd((R + R.T) / 2, "the measurement weight R of the filter Riccati equation")
    what = "filter Riccati equation (give poles or L instead)"
    n = A.shape[0]
    As = (1.0 + decay) * A if discrete else A + decay * np.eye(n)
    L = solve_filter_riccati(As, W @ C, Q, np.eye(C.shape[0]), None, discrete, what).L @ W
    return L / (1.0 + decay) if discrete else L


def _slowest_rate(lam: np.ndarray) -> float:
    """The smallest |λ| above 10⁻⁸ ρ (1 if every λ is 0): a rate fixed by the eigenvalues alone."""
    mags = np.abs(lam)
    big = mags > 1e-8 * float(np.max(mags, initial=0.0))
    return float(np.min(mags[big])) if np.any(mags > 0) else 1.0


def default_decay(plant) -> float:
    """The degree of stability of the default observer gain (:func:`riccati_gain` ``decay``): none (0) for the Kalman
    filter of declared process noise (Ding 2008, Sec. 7.2); otherwise 0.01 |λ|_min(A) in continuous time (a hundredth
    of the slowest plant mode, :func:`_slowest_rate`) and 0.01 in discrete time (|eig(A − LC)| < 1/1.01), so that the
    heuristic default weights cannot leave a weakly observable mode nearly unstable (the EHSA's observer on the
    pressure alone: a pole at −7e-5 without it, −11 with it). Coordinate-free (eigenvalues)."""
    if plant.Bw is not None and plant.Qw is not None:
        return 0.0
    return 0.01 if plant.discrete else 0.01 * _slowest_rate(np.linalg.eigvals(plant.A))


def _reachability_gramian(A, E, dom) -> np.ndarray:
    """The reachability Gramian of (A, E) with A shifted to a stability margin fixed by the eigenvalues of A
    (coordinate-free): (A − σI) W + W (A − σI)ᵀ + E Eᵀ = 0 with σ = max(0, max Re λ) + 0.1 |λ|_min (|λ|_min the
    smallest |λ| above 10⁻⁸ ρ(A), 1 if A is nilpotent), or W = Â W Âᵀ + E Eᵀ with Â = A / (1.1 max(ρ(A), 1)) in discrete
    time. Under x = T z it becomes T⁻¹ W T⁻ᵀ; it is positive definite iff (A, E) is controllable."""
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    if dom.discrete:
        As = A / (1.1 * max(float(np.max(np.abs(lam))), 1.0))
    else:
        As = A - (max(0.0, float(np.max(lam.real))) + 0.1 * _slowest_rate(lam)) * np.eye(n)
    W = dom.lyapunov(As, E @ E.T)[0]
    return (W + W.T) / 2


def _weighed_fault_columns(plant) -> list[int]:
    """The fault columns of E_f, F_f that enter the default weights: all but the sensor faults'. A sensor fault is
    written in the units of its output (F_f column e_i), so its unit column would weigh the output by a constant that
    does not follow y → S y; it is left out, and the outputs are weighed by the signals that do."""
    sensor = {f.column for f in plant.additive_faults if f.kind == "sensor"}
    return [j for j in range(plant.Ef.shape[1]) if j not in sensor]


def default_filter_weights(plant) -> tuple[np.ndarray, np.ndarray, float]:
    """The default weights (Q, R) and degree of stability (:func:`default_decay`) of the filter Riccati equation of
    every default observer gain, chosen so that the same plant in other state coordinates (x = T z: Q → T⁻¹ Q T⁻ᵀ, hence L → T⁻¹ L and the same residual
    transfer matrices) or with outputs in other units (y → S y, S diagonal: R → S R S) gets the same residual.

    Q is the declared process noise B_w Q_w B_wᵀ (the Kalman filter of Ding 2008, Sec. 7.2), or without one the
    plant's input directions E Eᵀ, E = [B  E_d  E_f] (the E_d E_dᵀ of the unified solution, Sec. 7.10, extended to
    every input; the sensor faults' columns left out, :func:`_weighed_fault_columns`), regularised by 10⁻⁹ λ_max(W⁻¹Q) W, W the reachability Gramian of all these inputs
    (:func:`_reachability_gramian`, coordinate-free like Q). Only when W is singular to 10⁻¹² (a mode that no input
    reaches) is 10⁻⁹ tr(Q)/n I on the balanced state added instead: the one term that depends on the coordinates
    (it keeps the Riccati equation solvable for the modes no input excites; used in place of the Gramian term on the
    seeded user plants of the invariance tests it changes L by 1e-7 … 6e-6 relative, measured). R is the
    declared measurement noise covariance, or the diagonal of the outputs' response C W Cᵀ + D_* D_*ᵀ to the same
    inputs (D_* = [D  F_d  F_f], the same fault columns, W the reachability Gramian of :func:`_reachability_gramian`), i.e. each sensor
    weighted by its own signal level (an output that no input reaches: by the size of its row of C).

    Parameters
    ----------
    plant : Plant
        The plant (the noise model as declared).

    Returns
    -------
    tuple
        Q (n × n, positive definite), R (m × m, positive definite) and the decay of :func:`default_decay`.
    """
    from fdi_cli.numerics.balancing import psd_factor, system_balance

    n, m = plant.n, plant.m
    keep = _weighed_fault_columns(plant)
    E = np.hstack([plant.B, plant.Ed, plant.Ef[:, keep]])
    noise = plant.Bw is not None and plant.Qw is not None
    Ew = plant.Bw @ psd_factor(plant.Qw) if noise else np.zeros((n, 0))
    # computed on the balanced state x = diag(t) x_b (an exact similarity: the same Q, up to rounding)
    Ab, Eb, Cb, t = system_balance(plant.A, np.hstack([E, Ew]), plant.C)
    Ef = Eb[:, E.shape[1]:] if noise else Eb[:, :E.shape[1]]
    Q = Ef @ Ef.T
    W = _reachability_gramian(Ab, Eb, plant.time_domain)
    w = np.linalg.eigvalsh(W)
    if n and w[0] > 1e-12 * w[-1]:  # coordinate-free regularisation by the Gramian
        from scipy.linalg import eigh

        Q = Q + 1e-9 * float(eigh(Q, W, eigvals_only=True)[-1]) * W
    else:  # a mode no input reaches: the one coordinate-dependent term
        Q = Q + 1e-9 * max(float(np.trace(Q)), 1e-300) / max(n, 1) * np.eye(n)
    Q = t[:, None] * Q * t[None, :]
    if plant.Rv is not None and np.linalg.matrix_rank(plant.Rv) == m:
        return Q, plant.Rv, default_decay(plant)
    Dst = np.hstack([plant.D, plant.Fd, plant.Ff[:, keep]])
    r = np.diag(Cb @ W @ Cb.T + Dst @ Dst.T).copy()
    own = np.sum(Cb**2, axis=1) * np.linalg.norm(W, 2) + np.sum(Dst**2, axis=1)
    dead = r <= 1e-12 * own
    r[dead] = np.where(own[dead] > 0, own[dead], 1.0)
    return Q, np.diag(r), default_decay(plant)


def placed_or_riccati_gain(A, C, poles, discrete: bool, method: str, weights, why: str = "") -> tuple[np.ndarray, str]:
    """Observer gain L for (C, A): pole placement at ``poles`` (n values), or — without poles — the filter
    Riccati gain with ``weights`` (Q, R, decay) (:func:`default_filter_weights` of the plant, its rows of R for an
    observer on some outputs), which exists when (C, A) is detectable. Failures exit 3 naming the method and
    ``why`` (the condition the caller's construction rests on)."""
    n = A.shape[0]
    if poles is not None:
        from fdi_cli.numerics.placement import place_poles

        p = np.asarray(poles, complex)
        if p.size != n:
            raise MethodNotApplicable(method, f"option poles needs n = {n} values, got {p.size}")
        try:
            return place_poles(A.T, C.T, p).T, "placed"
        except ValueError as exc:
            raise MethodNotApplicable(method, f"pole placement failed{why and ' (' + why + ')'}: {exc}") from None
    defect = detectability_defect(A, C, discrete)
    if defect:
        raise MethodNotApplicable(method, f"{defect}{why and ': ' + why}")
    Q, R, decay = weights
    return riccati_gain(A, C, Q, R, discrete, decay), "riccati"


def observer_gain(plant, opts) -> tuple[np.ndarray, str]:
    A, C, n, m = plant.A, plant.C, plant.n, plant.m
    if opts.get("L") is not None:
        L = opts["L"]
        if L.shape != (n, m):
            raise option_error(opts, "L", f"expected a {n}x{m} (n x m) matrix, got {L.shape[0]}x{L.shape[1]}")
        return L, "given"
    if opts.get("poles") is not None:
        from fdi_cli.numerics.placement import place_poles

        poles = opts["poles"]
        if poles.size != n:
            raise option_error(opts, "poles", f"expected n = {n} values, got {poles.size}")
        try:
            K = place_poles(A.T, C.T, poles)
        except ValueError as exc:
            raise MethodNotApplicable("fdf", f"pole placement failed: {exc}") from None
        return K.T, "placed"
    return default_gain(plant), "riccati"


def default_gain(plant) -> np.ndarray:
    """The default observer gain of the plant: the filter Riccati gain (:func:`riccati_gain`) with the weights and
    degree of stability of :func:`default_filter_weights` (Ding 2008, Sec. 7.2), L → T⁻¹ L S⁻¹ when the plant is
    written with x = T z and y → S y.

    Parameters
    ----------
    plant : Plant
        The plant ((C, A) detectable).

    Returns
    -------
    ndarray
        L, n × m.

    Raises
    ------
    NumericsError
        The Riccati solution does not verify.
    """
    Q, R, decay = default_filter_weights(plant)
    return riccati_gain(plant.A, plant.C, Q, R, plant.discrete, decay)


def output_normalisation(plant) -> np.ndarray:
    """N with N R Nᵀ = I for the default measurement weight R of :func:`default_filter_weights`: on the outputs N y a
    construction that uses pseudo-inverses, orthonormal bases or identity weights (and is itself unchanged by
    orthogonal changes of N y) gives the same residual however the outputs are scaled (y → S y: N → U N S⁻¹, U
    orthogonal); e.g. (N F)⁺ N is the left inverse of F weighted by R⁻¹.

    Parameters
    ----------
    plant : Plant
        The plant.

    Returns
    -------
    ndarray
        N (m × m, invertible).

    Raises
    ------
    NumericsError
        R not positive definite.
    """
    from fdi_cli.numerics.factorization import inv_sqrt_psd

    return inv_sqrt_psd(default_filter_weights(plant)[1], "the default measurement weight R")


def residual_whitening(plant, L: np.ndarray) -> np.ndarray:
    """The default post-filter V of the output estimation error r₀ = y − C x̂ − D u of the observer with gain L:
    V = (C P Cᵀ + R)^{−1/2}, the inverse square root of r₀'s covariance for the weights (Q, R) of
    :func:`default_filter_weights` taken as noise covariances per sample (:func:`observer_residual_whitening` with
    e' = (A − LC) e + w − L v, r₀ = C e + v). For the default (Riccati) gain in discrete time this is the V_opt of
    the unified solution (Ding 2008, Sec. 7.10, Thm 7.18, E_d E_dᵀ → Q, F_d F_dᵀ → R); in continuous time
    Thm 7.16's (F_d F_dᵀ)^{−1/2} would whiten the measurement noise alone, which lets the most precise sensor
    dominate the residual even where the process noise dominates its signal.
    Unit-free: y → S y gives V → U V S⁻¹ with U orthogonal, so ‖V r₀‖ does not change.

    Parameters
    ----------
    plant : Plant
        The plant (A − LC stable).
    L : ndarray
        The observer gain, n × m.

    Returns
    -------
    ndarray
        V, m × m.

    Raises
    ------
    NumericsError
        C P Cᵀ + R not positive definite.
    """
    n, m = plant.n, plant.m
    return observer_residual_whitening(plant, plant.A - L @ plant.C, np.eye(n), L, plant.C, np.eye(m))


def observer_residual_whitening(plant, Ao, Bw, Kv, Cr, Dr) -> np.ndarray:
    """The whitening post-filter (Σ_r)^{−1/2} of an observer-form residual r = C_r e + D_r v with error
    e' = A_o e + B_w w − K_v v, the process and measurement noises w, v of covariances (Q, R) of
    :func:`default_filter_weights` per sample: Σ_r = C_r P C_rᵀ + D_r R D_rᵀ with P the steady-state error covariance,
    P = A_o P A_oᵀ + B_w Q B_wᵀ + K_v R K_vᵀ (discrete) or A_o P + P A_oᵀ + (B_w Q B_wᵀ + K_v R K_vᵀ) h = 0
    (continuous, the noise held over each sample h = ts as simulated; 1/ρ(A) without ts). The residual whitening of
    the Kalman filter / unified solution (Ding 2008, Sec. 7.10, Thm 7.18) for any observer-based residual: with
    y → S y the residual becomes S r (or keeps r), and the post-filter changes by U (·) S⁻¹ with U orthogonal.

    Parameters
    ----------
    plant : Plant
        The plant.
    Ao : ndarray
        The error dynamics (stable), k × k.
    Bw : ndarray
        How the process noise enters the error, k × n.
    Kv : ndarray
        How the measurement noise enters the error, k × m.
    Cr : ndarray
        The residual's error output, q × k.
    Dr : ndarray
        The residual's measurement-noise feedthrough, q × m.

    Returns
    -------
    ndarray
        V, q × q, V Σ_r Vᵀ = I.

    Raises
    ------
    NumericsError
        Σ_r not positive definite.
    """
    from fdi_cli.numerics.factorization import inv_sqrt_psd

    Q, R, _ = default_filter_weights(plant)
    M = Bw @ Q @ Bw.T + Kv @ R @ Kv.T
    if not plant.discrete:  # noise held over each sample h (as simulated): intensities Q h, R h
        rho = float(np.max(np.abs(np.linalg.eigvals(plant.A)), initial=0.0))
        M = M * (plant.ts if plant.ts else (1.0 / rho if rho > 0 else 1.0))
    P = plant.time_domain.lyapunov(Ao, M)[0] if Ao.shape[0] else np.zeros((0, 0))
    H = Cr @ P @ Cr.T + Dr @ R @ Dr.T
    return inv_sqrt_psd((H + H.T) / 2, "the residual covariance C P Cᵀ + R of the default post-filter")


def design_fdf(plant, opts: dict) -> DesignResult:
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    L, how = observer_gain(plant, opts)
    V = opts.get("V")
    if V is not None and V.shape[1] != plant.m:
        raise option_error(opts, "V", f"expected m = {plant.m} columns, got {V.shape[1]}")
    Ao = A - L @ C
    dom = plant.time_domain
    poles = eigenvalues(Ao)
    if not dom.is_stable(poles):
        raise NumericsError(f"fdf: A − LC is not stable (poles {np.round(poles, 6).tolist()}); "
                            "choose stable poles or another L")
    V = residual_whitening(plant, L) if V is None else V
    gen = SS(Ao, np.hstack([B - L @ D, L]), -V @ C, np.hstack([-V @ D, V]), dom.ts)
    checks = {"gain": how}
    warnings = []
    if how == "placed":
        want = np.sort_complex(opts["poles"])
        got = np.sort_complex(poles)
        err = float(np.max(np.abs(want - got)) / max(np.max(np.abs(want)), 1e-300))
        checks["pole_placement_relative_error"] = err
        if err > 1e-6:
            warnings.append(f"placed poles deviate from the requested ones by {err:.2e} (relative)")
    names = tuple(f"r{i + 1}" for i in range(V.shape[0]))
    generator = ResidualGenerator(gen, "fdf", opts, names, {"L": L, "V": V})
    return DesignResult(generator, checks=checks, warnings=warnings)


def _applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    return detectability_defect(plant.A, plant.C, plant.discrete)


METHODS = [Method(
    name="fdf",
    invariance=(f"{WRITING_FREE}: the gain is the Riccati gain of the default filter weights (the declared noise, "
                "or the plant's input directions with each output weighed by its own signal level) and V the "
                "residual whitening (C P C^T + R)^(-1/2)"),
    section="Ding 2008, Sec. 5.4",
    summary="fault detection filter: full-order observer, output estimation error with post-filter V",
    options=OPTIONS,
    conditions="(C, A) detectable (observable for arbitrary pole placement)",
    applies=_applies,
    design=design_fdf,
    priority=10,
)]
