"""Small LMI layer on cvxpy: solve with Clarabel (SCS fallback) and re-verify every result.

Ding 2008, Sec. 7.1.7 (Lemmas 7.8–7.9, Bounded Real Lemma; Schur complement (7.54)–(7.55)), used by
the H− LMIs (Thm 7.13, Cor. 7.6) and the trade-off designs of Sec. 7.9.

Conventions:

* a strict inequality ``M ≻ 0`` is imposed as ``M ⪰ margin·I``; the margin is *relative* to the
  scale of the data (``margin = rmargin · scale``);
* every symmetric block matrix is symmetrised ``(M + Mᵀ)/2`` before it is constrained;
* after solving, the constraint matrices are re-evaluated **with numpy** at the returned variable
  values and their extreme eigenvalues are checked (``verify_definite``); a failed check or a solver
  status other than optimal raises :class:`~fdi_cli.errors.NumericsError` naming the condition.

cvxpy is imported inside the functions only (``fdi --help`` stays fast).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from fdi_cli.errors import NumericsError, TimeLimitError
from fdi_cli.numerics.defaults import defaults, resolve
from fdi_cli.numerics.timedomain import TimeDomain

#: the Schur-complement interior-point method of :mod:`fdi_cli.numerics.sdp` (not a cvxpy solver)
IPM = "IPM"
#: solver order: Clarabel (interior point, accurate) first, SCS (first order) as fallback
DEFAULT_SOLVERS = ("CLARABEL", "SCS")
#: first-order solvers: slow to reach the accuracy that the re-verification needs
FIRST_ORDER = ("SCS",)


@dataclass
class LMIResult:
    """Outcome of :func:`solve`: status, objective, solver used and the verification record."""

    status: str
    value: float
    solver: str
    attempts: list = field(default_factory=list)  # [(solver, status or error)]
    checks: dict = field(default_factory=dict)  # name -> smallest eigenvalue margin (relative)


def sym(M):
    """(M + Mᵀ)/2 for a cvxpy expression or an array."""
    return (M + M.T) / 2


def interior_point(solvers) -> tuple:
    """``solvers`` without the first-order ones (the first solver when all are): for refinement steps, where a
    failure only ends the refinement and SCS would spend minutes on a point that rarely passes the verification."""
    kept = tuple(s for s in solvers if s not in FIRST_ORDER)
    return kept or tuple(solvers)[:1]


def solve(objective, constraints, solvers=DEFAULT_SOLVERS, what: str = "LMI", verbose: bool = False,
          accept_inaccurate: bool = True, verify=None, deadline=None) -> LMIResult:
    """Solve a cvxpy problem, trying ``solvers`` in order until one reports (near) optimality.

    Parameters
    ----------
    objective : cvxpy objective (Minimize / Maximize)
    constraints : list of cvxpy constraints
    solvers : sequence of solver names (default Clarabel then SCS; ``IPM``: :mod:`fdi_cli.numerics.sdp`)
    what : str
        Name used in error messages ("H− index LMI (Thm 7.13, case I)").
    accept_inaccurate : bool
        Accept ``optimal_inaccurate`` (the result is re-verified anyway).
    verify : callable () -> dict, optional
        Re-verification of the returned variable values (e.g. :func:`verify_definite` on the
        constraint matrices); it raises NumericsError on failure, and then the next solver is
        tried. Its dict is stored in ``LMIResult.checks``.
    deadline : fdi_cli.numerics.deadline.Deadline, optional
        The wall-clock cap of the solve: the interior-point method stops at it (checked per iteration) and is not
        begun when it is predicted to end past it (:meth:`~fdi_cli.numerics.deadline.Deadline.overruns`), Clarabel
        and SCS get the time left as their time limits; no solver is tried once it has passed.

    Raises
    ------
    TimeLimitError
        When the deadline cut a solve or kept it from beginning before a verified solution was found; the message
        names ``what``, the LMI's size and the attempts.
    NumericsError
        If no solver reached an optimal status; the message lists every attempt (infeasible /
        unbounded / solver error), so the user sees which condition failed.
    """
    from fdi_cli.numerics.affine import Maximize, Minimize

    if isinstance(objective, (Minimize, Maximize)):
        return _solve_affine(objective, constraints, solvers, what, accept_inaccurate, verify, deadline)
    import cvxpy as cp

    prob = cp.Problem(objective, constraints)
    attempts = []
    ok = {cp.OPTIMAL} | ({cp.OPTIMAL_INACCURATE} if accept_inaccurate else set())
    size = f"{prob.size_metrics.num_scalar_variables} unknowns, {len(constraints)} constraints"
    for name in solvers:
        if name != IPM and name not in cp.installed_solvers():
            attempts.append((name, "not installed"))
            continue
        _check_deadline(deadline, what, size, attempts)
        try:
            kw = {"max_iters": 20000, "eps": 1e-9} if name == "SCS" else {}
            kw.update(_time_limits(name, deadline))
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": we re-verify
                if name == IPM:
                    from fdi_cli.numerics.sdp import solve_problem

                    solve_problem(prob, deadline)
                else:
                    prob.solve(solver=name, verbose=verbose, **kw)
        except Exception as exc:  # noqa: BLE001 — boundary: a solver may fail with any exception; try the next one
            attempts.append((name, f"error: {type(exc).__name__}: {exc}"[:200]))
            _check_deadline(deadline, what, size, attempts)
            continue
        attempts.append((name, prob.status))
        if prob.status in ok and prob.value is not None and np.isfinite(prob.value):
            if verify is None:
                return LMIResult(prob.status, float(prob.value), name, attempts)
            try:
                checks = verify() or {}
            except NumericsError as exc:
                attempts[-1] = (name, f"{prob.status}, but {exc}")
                _check_deadline(deadline, what, size, attempts)
                continue
            return LMIResult(prob.status, float(prob.value), name, attempts, checks)
        _check_deadline(deadline, what, size, attempts)
    detail = "; ".join(f"{s}: {st}" for s, st in attempts)
    raise NumericsError(f"{what}: no solver returned an optimal, verified solution ({detail})")


#: the statuses of the direct solver calls (fdi_cli.numerics.sdp, Clarabel, SCS) in cvxpy's names
#: (the interior-point method's "Inaccurate" too: every point is re-verified, and the objective of a verified point is
#: a valid, slightly looser bound)
_OPTIMAL = {"Solved": "optimal", "solved": "optimal", "AlmostSolved": "optimal_inaccurate", "Inaccurate": "optimal_inaccurate",
            "solved_inaccurate": "optimal_inaccurate", "solved (inaccurate - reached max_iters)": "optimal_inaccurate"}


def _solve_affine(objective, constraints, solvers, what, accept_inaccurate, verify, deadline=None) -> LMIResult:
    """:func:`solve` for a problem of :mod:`fdi_cli.numerics.affine` expressions: its conic data are assembled
    once and handed to each solver directly (no modelling layer)."""
    from fdi_cli.numerics.affine import conic_blocks

    blocks = conic_blocks(objective, constraints)
    sizes = [Gk.shape[0] for Gk in blocks.G]
    size = lmi_size(blocks.c.size, sizes)
    ok = {"optimal"} | ({"optimal_inaccurate"} if accept_inaccurate else set())
    attempts = []
    for name in solvers:
        _check_deadline(deadline, what, size, attempts, blocks if name == IPM else None)
        try:
            x, raw = _direct_solve(name, blocks, deadline)
        except ImportError:
            attempts.append((name, "not installed"))
            continue
        status = _OPTIMAL.get(raw, raw)
        attempts.append((name, status))
        if status not in ok or x is None or not np.all(np.isfinite(x)):
            _check_deadline(deadline, what, size, attempts, cut=raw in _CUT)
            continue
        blocks.load(x)
        val = objective.expr.value if hasattr(objective.expr, "value") else float(objective.expr)
        if verify is None:
            return LMIResult(status, float(val), name, attempts)
        try:
            checks = verify() or {}
        except NumericsError as exc:
            attempts[-1] = (name, f"{status}, but {exc}")
            _check_deadline(deadline, what, size, attempts)
            continue
        return LMIResult(status, float(val), name, attempts, checks)
    blocks.load(None)
    detail = "; ".join(f"{s}: {st}" for s, st in attempts)
    raise NumericsError(f"{what}: no solver returned an optimal, verified solution ({detail})")


def lmi_size(unknowns: int, sizes) -> str:
    """The size of an LMI in words: its rows, blocks (``sizes``: the rows of each) and unknowns."""
    sizes = [int(n) for n in sizes]
    return f"{sum(sizes)} rows in {len(sizes)} blocks (largest {max(sizes, default=0)}), {unknowns} unknowns"


def _work(blocks) -> float:
    """:func:`fdi_cli.numerics.deadline.ipm_work` of the conic data ``blocks``."""
    from fdi_cli.numerics.deadline import ipm_work

    return ipm_work(blocks.c.size, [(idx.size, Fk.shape[1]) for idx, Fk in blocks.F])


#: the statuses of a solve stopped by its time limit (the interior-point method, Clarabel, SCS)
_CUT = {"TimeLimit", "MaxTime", "solved (inaccurate - reached time_limit_secs)"}


def _check_deadline(deadline, what: str, size: str, attempts, blocks=None, cut: bool = False) -> None:
    """Raise TimeLimitError when ``deadline`` has passed or a solver reported its time limit (``cut``; then no
    further solver is tried), or, with the conic data ``blocks`` of an interior-point solve about to begin, when
    that solve is predicted to end past it."""
    if deadline is None:
        return
    detail = "; ".join(f"{s}: {st}" for s, st in attempts)
    if cut or deadline.passed():
        raise TimeLimitError(f"{what}: the wall-clock safety cap cut the solve of this LMI ({size})"
                             + (f" ({detail})" if detail else ""))
    if blocks is not None and deadline.overruns(_work(blocks)):
        raise TimeLimitError(f"{what}: not begun, the interior-point solve of this LMI ({size}) is predicted to take "
                             f"{deadline.predicted(_work(blocks)):.3g} s (from the solves measured before it), beyond "
                             f"the {max(deadline.left(), 0.0):.3g} s left to the wall-clock safety cap"
                             + (f" ({detail})" if detail else ""))


def _time_limits(name: str, deadline) -> dict:
    """The time-limit option of solver ``name`` (its own name) at the time left to ``deadline``; {} without one."""
    if deadline is None or name not in ("CLARABEL", "SCS"):
        return {}
    left = max(deadline.left(), 1e-3)
    return {"time_limit": left} if name == "CLARABEL" else {"time_limit_secs": left}


def _direct_solve(name: str, blocks, deadline=None) -> tuple:
    """(x or None, the solver's status) of the conic data ``blocks`` (:class:`fdi_cli.numerics.affine.ConicBlocks`)
    with ``name``: IPM (:func:`fdi_cli.numerics.sdp.solve_blocks`), CLARABEL or SCS (their own interfaces, with
    the PSD blocks in their triangle layouts), each stopped at ``deadline`` (its time limit; an interior-point solve
    that ends is recorded in it). Raises ImportError when the solver is not installed."""
    import scipy.sparse as sp

    from fdi_cli.numerics.sdp import size_refusal, solve_blocks, svec_columns

    m = blocks.c.size
    limits = _time_limits(name, deadline)
    if name == IPM:
        t0 = time.monotonic()  # the deadline's clock
        sol = solve_blocks(blocks.c, np.zeros((0, m)), np.zeros(0), blocks.Al, blocks.bl, blocks.F, blocks.G,
                           deadline=deadline)
        if sol.status == "TooLarge":
            return None, size_refusal(m, [Fk.shape[1] for _, Fk in blocks.F], 2 * sum(Fk.size for _, Fk in blocks.F))
        if deadline is not None and sol.status != "TimeLimit":
            deadline.record(_work(blocks), sol.iterations, time.monotonic() - t0)
        return sol.x, sol.status
    if name not in ("CLARABEL", "SCS"):
        return None, "unknown solver"
    order = "upper-columns" if name == "CLARABEL" else "upper-rows"  # Clarabel: triu by columns; SCS: tril by columns
    cols, rhs = [sp.csr_matrix(blocks.Al)], [blocks.bl]
    for (idx, Fk), Gk in zip(blocks.F, blocks.G):
        rows = svec_columns(Fk, order)
        full = np.zeros((rows.shape[0], m))
        full[:, idx] = rows
        cols.append(sp.csr_matrix(full))
        rhs.append(svec_columns(Gk[None], order)[:, 0])
    A, b = sp.vstack(cols).tocsc(), np.concatenate(rhs)
    sizes = [Gk.shape[0] for Gk in blocks.G]
    try:
        with np.errstate(all="ignore"):
            if name == "CLARABEL":
                import clarabel

                cones = ([clarabel.NonnegativeConeT(blocks.bl.size)] if blocks.bl.size else []) + [
                    clarabel.PSDTriangleConeT(n) for n in sizes]
                settings = clarabel.DefaultSettings()
                settings.verbose = False
                if limits:
                    settings.time_limit = limits["time_limit"]
                sol = clarabel.DefaultSolver(sp.csc_matrix((m, m)), blocks.c, A, b, cones, settings).solve()
                return np.array(sol.x), str(sol.status)
            import scs

            solver = scs.SCS({"A": A, "b": b, "c": blocks.c}, {"l": blocks.bl.size, "s": sizes}, verbose=False,
                             max_iters=20000, eps_abs=1e-9, eps_rel=1e-9, **limits)
            sol = solver.solve()
            return np.asarray(sol["x"]), sol["info"]["status"]
    except (ValueError, RuntimeError, ArithmeticError) as exc:  # a solver's internal failure: try the next one
        return None, f"error: {type(exc).__name__}: {exc}"[:200]


def refuse_beyond_ipm(solvers, unknowns: int, sizes, what: str) -> None:
    """Refuse an LMI before it is assembled when the interior-point method is the first solver (the automatic choice
    of the designs, or ``solver: IPM``) and the LMI is beyond its size (:func:`fdi_cli.numerics.sdp.too_large`: every
    block taken to depend on all ``unknowns``): the dense coefficient tensors alone would take seconds and gigabytes
    to build, and the sparse solvers after it take minutes per solve (Clarabel: 76–239 s without a verified point on
    the n = 16 reference-model LMIs with 8 and 32 vertices, bench/lmi_uncertain.py), so they are used beyond the
    interior-point method's size only when chosen explicitly.

    Raises
    ------
    NumericsError
        Naming ``what``, the LMI's rows, blocks and unknowns, the limit and what would help.
    """
    from fdi_cli.numerics.sdp import dense_entries, size_refusal, too_large

    if tuple(solvers)[:1] == (IPM,) and too_large(unknowns, sizes):
        raise NumericsError(f"{what}: not solved ({IPM}: {size_refusal(unknowns, sizes, dense_entries(unknowns, sizes))}; "
                            "solver: CLARABEL takes it, at minutes per solve; fewer vertices or states, or the "
                            "multi-model route, keep it within the interior-point method's size)")


def solve_backoff(g, margin, constraints, verify, solvers=DEFAULT_SOLVERS, what: str = "LMI",
                  rel: float = 1e-5, margin_cap: float = 1.0, deadline=None) -> LMIResult:
    """min g with a verified solution, backing off from the boundary when needed.

    ``margin`` is a cvxpy variable used as the strictness margin of the constraints (``M ⪯ −margin·I``,
    ``P ⪰ margin·I``, with a lower bound on it among ``constraints``). Phase 1 minimises g; if its
    solution does not pass ``verify`` (interior-point solutions sit on the boundary of the feasible
    set, within the solver's tolerance), phase 2 fixes ``g ≤ g*·(1 + rel)`` and maximises the margin
    (up to ``margin_cap``), which moves the point inside and makes the verification robust; the
    certified value then is at most g*(1 + rel). Raises NumericsError naming ``what`` otherwise (TimeLimitError
    when ``deadline``, of :func:`solve`, cut either phase).
    """
    from fdi_cli.numerics.affine import Affine

    if isinstance(g, Affine):
        from fdi_cli.numerics.affine import Maximize, Minimize
    else:
        from cvxpy import Maximize, Minimize

    first = solve(Minimize(g), constraints, solvers=solvers, what=what, deadline=deadline)
    try:
        checks = verify() or {}
        return LMIResult(first.status, first.value, first.solver, first.attempts, checks)
    except NumericsError:
        pass
    gstar = first.value
    bound = gstar + rel * max(abs(gstar), 1e-12)
    res = solve(Maximize(margin), constraints + [g <= bound, margin <= margin_cap], solvers=solvers,
                what=f"{what} (backed off to {bound:.6g})", verify=verify, deadline=deadline)
    return LMIResult(res.status, float(g.value), res.solver, first.attempts + res.attempts, res.checks)


def verify_definite(M: np.ndarray, name: str, sign: int = 1, rtol: float | None = None,
                    scale: float | None = None) -> float:
    """Check ``sign·M ⪰ −rtol·scale·I`` for a numeric symmetric matrix; return the relative margin.

    ``sign = +1`` verifies M ≻ 0 (up to the tolerance), ``−1`` verifies M ≺ 0. The returned number is
    λ_min(sign·M)/scale (≥ −rtol when the check passes). ``scale`` defaults to max(‖M‖₂, tiny).

    Raises NumericsError naming ``name`` and the violation when the check fails.
    """
    rtol = resolve("lmi_verify_rtol", rtol)
    M = np.asarray(M, dtype=float)
    S = sign * (M + M.T) / 2
    ev = np.linalg.eigvalsh(S)
    sc = float(scale) if scale is not None else max(float(np.max(np.abs(ev))), np.finfo(float).tiny)
    margin = float(ev[0]) / sc
    if not np.isfinite(margin) or margin < -rtol:
        rel = "≻ 0" if sign > 0 else "≺ 0"
        what = name if name.endswith(rel) else f"{name} {rel}"  # names like "P1 ≻ 0" carry the relation already
        raise NumericsError(f"LMI verification failed: {what} does not hold for the returned solution "
                            f"(λ_min(±M)/scale = {margin:.3e} < −{rtol:g})")
    return margin


def lmi_coordinates(As, discrete: bool, magnitude=None) -> np.ndarray:
    """State coordinates x = T x̃ that precondition the Lyapunov-type LMIs of a family of systems.

    Every Lyapunov-type LMI (BRL, Lemmas 7.8–7.9 and 8.1–8.2; the Ch. 8 designs) is invariant under a
    state similarity (P → Tᵀ P T, A → T⁻¹ A T, B → T⁻¹ B, C → C T), so the optimum is unchanged, but the
    conditioning is not: for a strongly non-normal A (entries ~50 with eigenvalues ~ −1) the optimal P spans
    eight decades and an interior-point solver stops with a numerical error. T is

    1. the diagonal balancing of Σ|A_i| (+ ``magnitude``, e.g. |E||G| of an uncertainty channel), exact
       powers of 2 (:func:`fdi_cli.numerics.zeros.balance`), then
    2. T_l = R⁻¹ with X = RᵀR the solution of Āᵀ X + X Ā = −I (DT: Āᵀ X Ā − X = −I) for the balanced centre
       Ā = mean(A_i), so that the identity is a Lyapunov matrix of T⁻¹ Ā T (Ãᵀ + Ã ≺ 0, DT ‖Ã‖₂ < 1),

    scaled to |det T| = 1. When Ā is not stable (a polytope whose centre is unstable), or X is too ill-conditioned
    to be factorised (κ(X) > 1e12), step 2 is skipped. Returns T (n × n).
    """
    from fdi_cli.numerics.balancing import balance

    As = [np.asarray(A, dtype=float) for A in As]
    n = As[0].shape[0]
    if n == 0:
        return np.eye(0)
    mag = sum(np.abs(A) for A in As) + (0 if magnitude is None else np.abs(magnitude))
    t = balance(mag)[3]
    Ac = sum(As) / len(As) * t[None, :] / t[:, None]
    T = np.diag(t)
    ev = np.linalg.eigvals(Ac)
    domain = TimeDomain.of(discrete)
    if domain.is_stable(ev):
        X = domain.lyapunov(Ac.T, np.eye(n))[0]
        X = (X + X.T) / 2
        w = np.linalg.eigvalsh(X)
        if w[0] > 0 and w[-1] <= 1e12 * w[0]:
            R = np.linalg.cholesky(X).T  # X = Rᵀ R
            T = T @ np.linalg.inv(R)
    return T * np.exp(-np.linalg.slogdet(T)[1] / n)


def brl_coordinates(As, Cs, discrete: bool, gamma: float) -> np.ndarray | None:
    """State coordinates x = T x̃ in which a bounded-real-lemma Lyapunov matrix at γ of a family of stable systems
    (A_i, ·, C_i) is close to the identity.

    Every P of the BRL at γ (Lemma 7.8 CT, Lemma 7.9 DT) satisfies P ⪰ W_o/γ for the observability gramian W_o
    of the system (the (1,1) block minus the Schur complement of the C row); :func:`lmi_coordinates` ignores C
    and the scale γ. When the outputs see only a few directions (an error system whose states are nearly
    unobservable, e.g. the reference-model error system near the reference, Ding 2008, Sec. 8.3) the optimal P
    then spans a dozen decades and every solver stops inaccurate. Here T = R⁻¹ with
    X = RᵀR = W_o/γ + δ·(λ_max(W_o)/γ)·X_l/λ_max(X_l) for the balanced centre (mean of A_i, C_i), X_l its
    Lyapunov matrix of I (the unobservable directions, regularised by δ = ``brl_coordinates_reg``), after the
    diagonal balancing of Σ|A_i|, not rescaled: Tᵀ X T = I in the balanced coordinates (:func:`system_coordinates`
    chooses the scale). Returns None when the centre is not stable, γ ≤ 0 or the outputs are zero.

    Parameters
    ----------
    As, Cs : sequences of arrays
        State and output matrices of the systems (common state dimension).
    discrete : bool
        Time domain.
    gamma : float
        The gain level, typically the largest H∞ norm of the systems (a lower bound of the certificate).

    Returns
    -------
    numpy.ndarray or None
        T (n × n).
    """
    from fdi_cli.numerics.balancing import balance

    As = [np.asarray(A, dtype=float) for A in As]
    n = As[0].shape[0]
    if n == 0 or not gamma > 0:
        return None
    t = balance(sum(np.abs(A) for A in As))[3]
    Ac = sum(As) / len(As) * t[None, :] / t[:, None]
    Cc = sum(np.asarray(C, dtype=float) for C in Cs) / len(Cs) * t[None, :]
    if not TimeDomain.of(discrete).is_stable(np.linalg.eigvals(Ac)) or not np.any(Cc):
        return None

    def lyap(Q):
        return TimeDomain.of(discrete).lyapunov(Ac.T, Q)[0]

    Wo, Xl = lyap(Cc.T @ Cc), lyap(np.eye(n))
    Wo, Xl = (Wo + Wo.T) / (2 * gamma), (Xl + Xl.T) / 2
    top = float(np.linalg.eigvalsh(Wo)[-1])
    X = Wo + defaults["brl_coordinates_reg"] * top * Xl / float(np.linalg.eigvalsh(Xl)[-1])
    try:
        R = np.linalg.cholesky((X + X.T) / 2).T
    except np.linalg.LinAlgError:
        return None
    return np.diag(t) @ np.linalg.inv(R)


def system_coordinates(systems, scale_states: bool, gamma: float | None = None) -> tuple[np.ndarray, list]:
    """(T, the state-space systems in the coordinates x = T x̃ of :func:`brl_coordinates` at the gain level ``gamma``
    (given, and the centre stable), else of :func:`lmi_coordinates`); T = I when ``scale_states`` is off.

    The output-aware T is scaled to |det T| = 1 (the Lyapunov matrix near X then is about c²·I, c = |det T₁|^(−1/n)
    of the unscaled T₁) unless c² is below ``brl_coordinates_margin_limit`` times the LMIs' strictness margin
    (``lmi_margin`` × the largest entry of the systems' data there): then the margin, not the system, would decide
    the optimum (a nearly unobservable error system, its minimal BRL solution at a vertex spanning 2e-11 … 0.7:
    c² = 9.7e-6 against a margin of 1.1e-6 at n = 8 with 32 vertices in bench/lmi_uncertain.py, where the
    interior-point method stopped without convergence), and T₁ is used, which maps it to I.

    Parameters
    ----------
    systems : list of SS
        Systems with a common state dimension and time domain.
    scale_states : bool
        Whether to change the coordinates at all.
    gamma : float, optional
        Gain level of the output-aware coordinates.

    Returns
    -------
    tuple
        (T, list of SS).
    """
    from fdi_cli.numerics.statespace import SS

    n = systems[0].n
    if not scale_states or n == 0:
        return np.eye(n), list(systems)
    def transformed(T):
        Ti = np.linalg.inv(T)
        return [SS(Ti @ s.A @ T, Ti @ s.B, s.C @ T, s.D, s.ts) for s in systems]

    T1 = None if gamma is None else brl_coordinates([s.A for s in systems], [s.C for s in systems],
                                                    systems[0].discrete, gamma)
    if T1 is None:
        T = lmi_coordinates([s.A for s in systems], systems[0].discrete)
        return T, transformed(T)
    c = float(np.exp(-np.linalg.slogdet(T1)[1] / n))
    out = transformed(c * T1)
    scale = max(float(np.max(np.abs(M), initial=0.0)) for s in out for M in (s.A, s.B, s.C, s.D))
    if c * c >= defaults["brl_coordinates_margin_limit"] * defaults["lmi_margin"] * scale:
        return c * T1, out
    return T1, transformed(T1)


def value(expr) -> np.ndarray:
    """Numeric value of a cvxpy variable (as a float ndarray; symmetric variables symmetrised)."""
    v = np.asarray(expr.value, dtype=float)
    if v.ndim == 2 and v.shape[0] == v.shape[1]:
        return v
    return v


__all__ = ["DEFAULT_SOLVERS", "LMIResult", "brl_coordinates", "lmi_coordinates", "lmi_size", "refuse_beyond_ipm", "solve", "solve_backoff", "sym", "system_coordinates", "value",
           "verify_definite"]
