"""Fault detection filter (Ding 2008, Sec. 5.4, eqs. 5.26–5.28).

    x̂' = A x̂ + B u + L (y − C x̂ − D u),      r = V (y − C x̂ − D u)

Implementation form from [u; y]: (A − LC, [B − LD, L], −VC, [−VD, V]). The observer gain L is
given, placed at given poles, or (default) the steady-state Kalman/Riccati gain for the declared
noise (identity weights when none is declared), which exists whenever (C, A) is detectable.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS
from fdi_cli.spec.schema import F, Map, Matrix, Poles

OPTIONS = Map({
    "poles": F(Poles("observer poles (eigenvalues of A − LC); n values")),
    "L": F(Matrix("observer gain L (n x m), used as given")),
    "V": F(Matrix("constant post-filter V (q x m); identity if omitted")),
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


def riccati_gain(A, C, Q, R, discrete: bool) -> np.ndarray:
    """Steady-state Kalman (predictor) gain of the filter Riccati equation with weights Q, R, verified
    (:func:`fdi_cli.numerics.factorization.solve_filter_riccati`)."""
    from fdi_cli.numerics.factorization import solve_filter_riccati

    return solve_filter_riccati(A, C, Q, R, None, discrete, "filter Riccati equation (give poles or L instead)").L


def placed_or_riccati_gain(A, C, poles, discrete: bool, method: str, why: str = "") -> tuple[np.ndarray, str]:
    """Observer gain L for (C, A): pole placement at ``poles`` (n values), or — without poles — the
    identity-weight filter Riccati gain, which exists when (C, A) is detectable. Failures exit 3 naming
    the method and ``why`` (the condition the caller's construction rests on)."""
    n, m = A.shape[0], C.shape[0]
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
    return riccati_gain(A, C, np.eye(n), np.eye(m), discrete), "riccati"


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
    if plant.Bw is not None and plant.Qw is not None:
        Q = plant.Bw @ plant.Qw @ plant.Bw.T
        Q = Q + 1e-9 * max(np.trace(Q), 1e-300) / n * np.eye(n)
    else:
        Q = np.eye(n)
    R = plant.Rv if plant.Rv is not None and np.linalg.matrix_rank(plant.Rv) == m else np.eye(m)
    return riccati_gain(A, C, Q, R, plant.discrete), "riccati"


def design_fdf(plant, opts: dict) -> DesignResult:
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    L, how = observer_gain(plant, opts)
    V = opts.get("V") if opts.get("V") is not None else np.eye(plant.m)
    if V.shape[1] != plant.m:
        raise option_error(opts, "V", f"expected m = {plant.m} columns, got {V.shape[1]}")
    Ao = A - L @ C
    ts = plant.time_domain.ts
    gen = SS(Ao, np.hstack([B - L @ D, L]), -V @ C, np.hstack([-V @ D, V]), ts)
    poles = gen.poles()
    if not gen.is_stable():
        raise NumericsError(f"fdf: A − LC is not stable (poles {np.round(poles, 6).tolist()}); "
                            "choose stable poles or another L")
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
    section="Ding 2008, Sec. 5.4",
    summary="fault detection filter: full-order observer, output estimation error with post-filter V",
    options=OPTIONS,
    conditions="(C, A) detectable (observable for arbitrary pole placement)",
    applies=_applies,
    design=design_fdf,
    priority=10,
)]
