"""Robust H∞ bounds over a polytope of systems (Ding 2008, Sec. 8.1, Lemma 8.2, and its refinements for
constant uncertain parameters).

* :func:`robust_hinf_polytopic` — Lemma 8.2: ‖y‖₂ < γ‖d‖₂ over a polytope with a common P (only
  sufficient: quadratic stability); CT (8.6) and the DT analogue of Lemma 7.9.
* :func:`robust_hinf_polytopic_pd` — a parameter-dependent P(β) = Σ βᵢ P_i by the extended BRL with one slack G.
* :func:`robust_hinf_polytopic_pq` — P(β) = Σ βᵢ P_i without slack (Ramos & Peres 2002 vertex pairs).
* :func:`robust_hinf_polytopic_split` — piecewise parameter-dependent certificates: the polytope bisected along
  its longest edge (:func:`bisect_pieces`, :func:`piece_certificate`, :func:`tighten_worst`).

cvxpy is imported inside the functions only.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.analysis.brl import (
    I,
    bmat,
    brl_blocks,
    data_scale,
    extended_brl_blocks,
    neg_def,
    strict_input_weight,
    symm,
    to_original_coordinates,
    verify_all,
)
from fdi_cli.errors import NumericsError, TimeLimitError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.lmi import (
    DEFAULT_SOLVERS,
    brl_coordinates,
    interior_point,
    refuse_beyond_ipm,
    solve,
    solve_backoff,
    system_coordinates,
)
from fdi_cli.numerics.statespace import SS


def _vertex_setup(systems: list[SS], scale_states: bool, what: str, gamma: float | None = None):
    """Checks and data shared by the polytopic bounds: every vertex stable (else NumericsError naming ``what`` and
    the eigenvalue), the vertex systems in the LMI coordinates of :func:`~fdi_cli.numerics.lmi.system_coordinates`
    (``gamma``: the gain level of the output-aware ones), the data scale and the strictness margin. Returns (T,
    systems in the new coordinates, scale, margin)."""
    if not systems:
        raise NumericsError(f"robust H∞ ({what}): no vertex systems")
    for i, s in enumerate(systems):
        if not s.is_stable():
            raise NumericsError(f"robust H∞ ({what}): vertex {i} is unstable (eigenvalue "
                                f"{s.domain.least_stable(s.poles()):.4g})")
    T, sysd = system_coordinates(systems, scale_states, gamma)
    sc = data_scale(*[M for s in sysd for M in (s.A, s.B, s.C, s.D)])
    return T, sysd, sc, defaults["lmi_margin"] * sc


def robust_hinf_polytopic(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True,
                          deadline=None) -> dict:
    """Lemma 8.2 (CT (8.6)) / its DT analogue (Lemma 7.9 per vertex): min γ with a common P ≻ 0.

    With ``scale_states`` the LMI is solved in the output-aware coordinates of
    :func:`fdi_cli.numerics.lmi.brl_coordinates` at the largest vertex gain, and, when that fails, once more in
    those of :func:`fdi_cli.numerics.lmi.lmi_coordinates` (a similarity: the optimum is the same).
    Returns ``{"gamma", "P", "solver", "status", "margins", "vertex_gamma_lower"}``; raises
    NumericsError (naming the failed condition) when a vertex is unstable or the LMI is infeasible.
    Only *sufficient* (quadratic stability); ``vertex_gamma_lower`` = max exact vertex H∞ norm is
    a lower bound of the true worst case. ``deadline``: the wall-clock cap of the solves
    (:func:`fdi_cli.numerics.lmi.solve`; TimeLimitError when it cuts them). The first-order solvers in ``solvers``
    are left out (:func:`fdi_cli.numerics.lmi.interior_point`) unless they are the only ones.
    """
    from fdi_cli.numerics.norms import hinf_norm

    _vertex_setup(systems, False, "Lemma 8.2")  # every vertex stable before the norms
    gains = [hinf_norm(s) for s in systems]
    lower = max(gains)
    try:
        out = _common_p_lmi(*_vertex_setup(systems, scale_states, "Lemma 8.2", lower), solvers, deadline)
    except TimeLimitError:
        raise
    except NumericsError:
        As, Cs = [s.A for s in systems], [s.C for s in systems]
        if not scale_states or brl_coordinates(As, Cs, systems[0].discrete, lower) is None:
            raise  # the Lyapunov coordinates were the ones tried
        out = _common_p_lmi(*_vertex_setup(systems, scale_states, "Lemma 8.2"), solvers, deadline)
    return {**out, "gamma": max(out["gamma_lmi"], lower), "vertex_gamma_lower": lower, "vertex_gains": gains}


def _common_p_lmi(T, sysd, sc, mg, solvers, deadline=None) -> dict:
    """min γ of Lemma 8.2 on the vertex systems ``sysd`` in the coordinates x = T x̃ (P returned in the original
    ones)."""
    from fdi_cli.numerics import affine as af

    discrete, n = sysd[0].discrete, sysd[0].n
    what = "robust H∞ bound, Lemma 8.2 (common P over the vertices)"
    brl = n * (2 if discrete else 1) + sysd[0].B.shape[1] + sysd[0].C.shape[0]
    refuse_beyond_ipm(solvers, n * (n + 1) // 2 + 1, [n] + [brl] * len(sysd), what)
    P = af.Variable((n, n), symmetric=True)
    g = af.Variable()
    cons = [P >> mg * I(n)]
    for s in sysd:
        cons.append(neg_def(bmat(brl_blocks(P, P @ s.A, P @ s.B, s.C, s.D, g, discrete, squared=False)), mg))

    def verify():
        Pv, gv = P.value, float(g.value)
        mats = {"P": (Pv, 1)}
        for i, s in enumerate(sysd):
            mats[f"(8.6) vertex {i}"] = (bmat(brl_blocks(Pv, Pv @ s.A, Pv @ s.B, s.C, s.D, gv, discrete, False)), -1)
        return verify_all(mats)

    # interior-point solvers only (as the refinements): SCS spent seconds here on points that failed the verification
    res = solve(af.Minimize(g), cons, solvers=interior_point(solvers), what=what, verify=verify, deadline=deadline)
    gv = float(g.value)
    if min(res.checks.values()) < 0:  # verified within the tolerance only: γ raised until every vertex LMI is strict
        if res.checks["P"] < 0:
            raise NumericsError(f"{what}: the returned P is not positive definite (within the verification tolerance "
                                "only), so it certifies no bound")
        Pv = P.value
        for s in sysd:
            M0, M1 = (bmat(brl_blocks(Pv, Pv @ s.A, Pv @ s.B, s.C, s.D, gg, discrete, False)) for gg in (0.0, 1.0))
            gv = strict_input_weight(M0, np.flatnonzero(np.diag(M0 - M1) > 0.5), gv)  # where γ enters as −γI
    return {"gamma_lmi": gv, "P": to_original_coordinates(T, P.value), "solver": res.solver,
            "status": res.status, "margins": res.checks}


#: ε of the CT extended BRL, in units of 1/max‖A_i‖ (line search: the LMI is convex for fixed ε only), in the
#: order tried (one per decade; the search stops at the vertex bound): 1–10 was best on random reference-model
#: error systems, 100 was needed for a lightly damped polytope without a common Lyapunov matrix
EPS_GRID = (1.0, 10.0, 0.1, 100.0)


def robust_hinf_polytopic_pd(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True,
                             eps_values=None, deadline=None) -> dict:
    """Robust H∞ bound over a polytope with a parameter-dependent Lyapunov matrix P(β) = Σ βᵢ P_i:
    min γ s.t. the extended BRL (:func:`extended_brl_blocks`) holds at every vertex with one slack G.

    A refinement of Lemma 8.2 (Ding 2008, Sec. 8.1) for *constant* uncertain parameters: every common-P
    certificate is (up to ε) a feasible point (G = P), so the bound is never much worse and often
    far less conservative. CT: line search over ε (``eps_values``, absolute; default EPS_GRID/max‖A_i‖ of
    the scaled data; the best is kept, the search stops within 1e-4 of the vertex gains). Only the first
    of ``solvers`` is used for the search (a first-order fallback returns unverifiable points here). Returns
    ``{"gamma", "gamma_lmi", "P_vertices", "G", "eps", "solver", "status", "margins", "vertex_gains"}``;
    raises NumericsError when no ε gives a verified solution. ``deadline`` (:func:`robust_hinf_polytopic`) ends the
    search: with the best ε so far, or TimeLimitError before any.
    """
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.norms import hinf_norm

    T, sysd, sc, mg = _vertex_setup(systems, scale_states, "parameter-dependent P")
    discrete, n = systems[0].discrete, sysd[0].n
    Ps = [af.Variable((n, n), symmetric=True) for _ in sysd]
    G = af.Variable((n, n))
    g = af.Variable()

    def rows(P, Gv, s, gv, ev):
        return extended_brl_blocks(P, Gv, Gv @ s.A, Gv @ s.B, s.C, s.D, gv, discrete, ev)

    mu = af.Variable()  # strictness margin (≥ mg), maximised when the optimum must be backed off

    def constraints(ev):  # the LMI is affine for a fixed ε
        return ([P >> mu * I(n) for P in Ps] + [mu >= mg]
                + [symm(bmat(rows(P, G, s, g, ev))) << -mu * np.eye(2 * n + s.n_inputs + s.n_outputs)
                   for P, s in zip(Ps, sysd)])
    if discrete:
        grid = [None]
    elif eps_values is None:
        tau = 1.0 / max(float(np.linalg.norm(s.A, 2)) for s in sysd)
        grid = [c * tau for c in EPS_GRID]
    else:
        grid = list(np.atleast_1d(eps_values))
    gains = [hinf_norm(s) for s in systems]
    best, errors = None, []
    for ev in grid:
        if best is not None and best["gamma_lmi"] <= max(gains) * (1 + 1e-4):
            break  # the vertex gains are a lower bound: no ε can do much better
        def verify(ev=ev):
            mats = {f"P_{i}": (P.value, 1) for i, P in enumerate(Ps)}
            for i, (P, s) in enumerate(zip(Ps, sysd)):
                mats[f"extended BRL vertex {i}"] = (bmat(rows(P.value, G.value, s, float(g.value), ev)), -1)
            return verify_all(mats)

        try:
            res = solve_backoff(g, mu, constraints(None if discrete else float(ev)), verify,
                                solvers=interior_point(solvers), margin_cap=1e-3 * sc,
                                what="robust H∞ bound, parameter-dependent P (extended BRL at the vertices)",
                                deadline=deadline)
        except TimeLimitError:
            if best is None:
                raise
            break
        except NumericsError as exc:
            errors.append(str(exc))
            continue
        if best is None or res.value < best["gamma_lmi"]:
            best = {"gamma_lmi": res.value, "P_vertices": [to_original_coordinates(T, P.value) for P in Ps],
                    "G": to_original_coordinates(T, G.value), "eps": ev, "solver": res.solver, "status": res.status,
                    "margins": res.checks}
    if best is None:
        raise NumericsError("robust H∞ bound with a parameter-dependent P: infeasible for every ε tried ("
                            + (errors[-1] if errors else "no attempt") + ")")
    best.update({"gamma": max(best["gamma_lmi"], max(gains)), "vertex_gains": gains,
                 "vertex_gamma_lower": max(gains)})
    return best


def vertex_pairs(k: int) -> list[tuple[int, int]]:
    """Index pairs (i, j), i ≤ j, of the conditions of :func:`robust_hinf_polytopic_pq`."""
    return [(i, j) for i in range(k) for j in range(i, k)]


def robust_hinf_polytopic_pq(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True,
                             deadline=None) -> dict:
    """Robust H∞ bound over a polytope with P(β) = Σ βᵢ P_i and no slack (Ramos & Peres 2002): the BRL matrix
    M(β) is a homogeneous quadratic form in β, M(β) = Σᵢ βᵢ² M(P_i, S_i) + Σ_{i<j} βᵢβⱼ (M(P_i, S_j) + M(P_j, S_i))
    (M affine in P and in the system S, the constant terms multiplied by (Σβ)² = 1), so
    M(P_i, S_i) ≺ 0 and M(P_i, S_j) + M(P_j, S_i) ≺ 0 certify ‖·‖∞ < γ for every constant β.

    The conditions keep the size of the BRL of Lemmas 7.8/7.9 (n + inputs + outputs in CT), where the extended BRL
    of :func:`robust_hinf_polytopic_pd` doubles the state block, so this is the parameter-dependent certificate that
    stays affordable for large n (Clarabel's cost grows with the cube of the LMI size). Equal P_i give Lemma 8.2, so
    it is never worse than the common P. Returns ``{"gamma", "gamma_lmi", "P_vertices", "solver", "status",
    "margins", "vertex_gains", "vertex_gamma_lower"}``.
    """
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.norms import hinf_norm

    T, sysd, sc, mg = _vertex_setup(systems, scale_states, "parameter-dependent P, Ramos–Peres")
    discrete, n = systems[0].discrete, sysd[0].n
    Ps = [af.Variable((n, n), symmetric=True) for _ in sysd]
    g = af.Variable()

    def pair(Pa, Pb, gv, i, j):
        Mi = bmat(brl_blocks(Pa[i], Pa[i] @ sysd[j].A, Pa[i] @ sysd[j].B, sysd[j].C, sysd[j].D, gv, discrete, False))
        if i == j:
            return Mi
        return Mi + bmat(brl_blocks(Pb[j], Pb[j] @ sysd[i].A, Pb[j] @ sysd[i].B, sysd[i].C, sysd[i].D, gv, discrete,
                                    False))

    mu = af.Variable()
    cons = [P >> mu * I(n) for P in Ps] + [mu >= mg]
    for i, j in vertex_pairs(len(sysd)):
        M = pair(Ps, Ps, g, i, j)
        cons.append(symm(M) << -mu * I(M.shape[0]))

    def verify():
        Pv = [P.value for P in Ps]
        mats = {f"P_{i}": (P, 1) for i, P in enumerate(Pv)}
        for i, j in vertex_pairs(len(sysd)):
            mats[f"BRL pair ({i}, {j})"] = (pair(Pv, Pv, float(g.value), i, j), -1)
        return verify_all(mats)

    res = solve_backoff(g, mu, cons, verify, solvers=interior_point(solvers), margin_cap=1e-3 * sc,
                        what="robust H∞ bound, parameter-dependent P (Ramos–Peres vertex pairs)", deadline=deadline)
    gains = [hinf_norm(s) for s in systems]
    return {"gamma": max(res.value, max(gains)), "gamma_lmi": res.value, "P_vertices": [to_original_coordinates(T, P.value) for P in Ps],
            "solver": res.solver, "status": res.status, "margins": res.checks, "vertex_gains": gains,
            "vertex_gamma_lower": max(gains)}


def split_longest_edge(W: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bisect the longest edge of a sub-simplex of the polytope.

    ``W`` (k × n_v): the piece's vertices as barycentric weights over the n_v polytope vertices; ``X``
    (n_v × p): the vertex data as rows (edge length = ‖(W_a − W_b) X‖). Returns the two halves, each
    with the midpoint replacing one end of the edge; their union is the piece.
    """
    k = W.shape[0]
    pairs = [(a, b) for a in range(k) for b in range(a + 1, k)]
    a, b = max(pairs, key=lambda ab: float(np.linalg.norm((W[ab[0]] - W[ab[1]]) @ X)))
    mid = (W[a] + W[b]) / 2
    W1, W2 = W.copy(), W.copy()
    W1[b], W2[a] = mid, mid
    return W1, W2


def combine_systems(systems: list[SS], w: np.ndarray) -> SS:
    """Σ w_j S_j matrix-wise: the system at a point of the polytope when the data are affine in β."""
    return SS(*(sum(wj * getattr(s, key) for wj, s in zip(w, systems)) for key in "ABCD"), systems[0].ts)


#: largest extended-BRL LMI (unknowns Σ_i n(n+1)/2 + n² of the P_i and G) that :func:`piece_certificate`
#: solves: Clarabel's cost grows with the cube of the LMI size (1181 unknowns, n = 18 with 5 vertices: ~60 s per
#: solve, and the ε search needs up to eight)
PD_MAX_UNKNOWNS = 700
#: largest Ramos–Peres LMI (unknowns Σ_i n(n+1)/2, k(k+1)/2 BRL conditions of the plain size) tried instead
PQ_MAX_UNKNOWNS = 2000


def pd_unknowns(n: int, vertices: int) -> int:
    """Number of unknowns of :func:`robust_hinf_polytopic_pd` (P_i symmetric, G full) for n states."""
    return vertices * n * (n + 1) // 2 + n * n


def _pq_affordable(systems: list[SS], solvers) -> bool:
    """Whether the Ramos–Peres LMI of ``systems`` is within the interior-point method's size when that is the first
    solver: else only a sparse solver could take it, at minutes per solve (n = 18, 5 vertices: ~60 s with
    Clarabel), which a refinement step cannot afford."""
    from fdi_cli.numerics.lmi import IPM
    from fdi_cli.numerics.sdp import too_large

    s, k = systems[0], len(systems)
    brl = s.n * (2 if s.discrete else 1) + s.B.shape[1] + s.C.shape[0]
    return tuple(solvers)[:1] != (IPM,) or not too_large(k * s.n * (s.n + 1) // 2 + 2,
                                                          [s.n] * k + [brl] * (k * (k + 1) // 2))


def piece_certificate(systems: list[SS], solvers=DEFAULT_SOLVERS, rtol: float = 1e-3, eps_values=None,
                      defer: bool = False, common: dict | None = None, deadline=None) -> dict:
    """The best certificate of one (sub-)polytope: Lemma 8.2's common P (cheap, and tight on small pieces) or,
    when that exceeds the vertex gains by more than ``rtol``, a parameter-dependent one: the extended BRL with
    vertex P_i (:func:`robust_hinf_polytopic_pd`, ε from ``eps_values``) while it has at most PD_MAX_UNKNOWNS
    unknowns, else the Ramos–Peres pairs (:func:`robust_hinf_polytopic_pq`) up to PQ_MAX_UNKNOWNS. The result of
    the winner: common P → key ``P``; extended BRL → keys ``G``, ``eps``, ``P_vertices``; Ramos–Peres →
    ``P_vertices`` only. With ``defer``, a certified common P is returned with ``deferred: True`` instead of solving
    the Ramos–Peres pairs (10–20 times its cost): :func:`tighten_worst` solves them only for the pieces that
    determine the bound. ``common``: the result of :func:`robust_hinf_polytopic` on these ``systems`` with the
    interior-point solver, when already solved (it is not solved again). ``deadline``: see
    :func:`robust_hinf_polytopic` (a cut common P is raised, a cut refinement keeps the common P)."""
    best = common
    if best is None:
        try:
            best = robust_hinf_polytopic(systems, solvers=interior_point(solvers), deadline=deadline)
        except TimeLimitError:
            raise
        except NumericsError:
            pass
    n, k = systems[0].n, len(systems)
    loose = best is None or best["gamma_lmi"] > best["vertex_gamma_lower"] * (1 + rtol)
    refine, kw = None, {}
    if loose and k > 1 and pd_unknowns(n, k) <= PD_MAX_UNKNOWNS:
        refine, kw = robust_hinf_polytopic_pd, {"eps_values": eps_values}
    elif loose and k > 1 and k * n * (n + 1) // 2 <= PQ_MAX_UNKNOWNS and _pq_affordable(systems, solvers):
        if defer and best is not None:
            return {**best, "deferred": True}
        refine = robust_hinf_polytopic_pq
    if refine is not None:
        try:
            r = refine(systems, solvers=solvers, deadline=deadline, **kw)
        except NumericsError:
            if best is None:
                raise
        else:
            if best is None or r["gamma_lmi"] < best["gamma_lmi"]:
                best = r
    if best is None:
        raise NumericsError(f"robust H∞ bound: no common P over the {k} vertices of the piece (Lemma 8.2), and no "
                            "parameter-dependent LMI within the size limits; a smaller piece may have one")
    return best


def tighten_worst(pieces: list[dict], tighten, stop=None) -> list[dict]:
    """While the worst piece's certificate is marked ``deferred`` (a costlier one exists that was not tried, see
    :func:`piece_certificate`), replace it by ``tighten(piece)`` when that is lower (else keep it, unmarked), so that
    the costly certificates are solved only where they decide the bound. ``tighten`` returns a certificate dict
    (``gamma``, …) or raises NumericsError; ``stop()`` (optional) returning True ends the tightening (a time
    budget: the deferred pieces keep their valid, looser bounds)."""
    pieces = list(pieces)
    while pieces and not (stop is not None and stop()):
        i = max(range(len(pieces)), key=lambda j: pieces[j]["gamma"])
        p = pieces[i]
        if not p.get("deferred"):
            break
        kept = {k: v for k, v in p.items() if k != "deferred"}
        try:
            t = tighten(p)
        except NumericsError:
            t = kept
        pieces[i] = {**t, "W": p["W"]} if t["gamma"] < p["gamma"] else kept
    return pieces


def bisect_pieces(certify, X: np.ndarray, max_pieces: int, rtol: float = 1e-3, tighten=None,
                  stop=None) -> list[dict]:
    """Branch on the polytope: certify it whole, then, while the worst piece's bound exceeds the gains at its own
    vertices by more than ``rtol`` (relative) and fewer than ``max_pieces`` pieces exist, bisect that piece along
    its longest edge (:func:`split_longest_edge`; ``X``: vertex data as rows) and certify both halves.

    ``certify(W, parent)`` (W: the piece's vertices as barycentric weights; parent: the certificate of the piece
    that was split, None for the whole polytope, so that e.g. its ε is reused) returns a dict with at least
    ``gamma`` and ``lower``. When it raises NumericsError on a half, the half keeps its parent's certificate (valid on every
    subset, so the bound never gets worse by splitting; key ``inherited``); an uncertified whole polytope gets
    γ = ∞ and is split like a loose piece. ``tighten`` (optional, see :func:`tighten_worst`) is applied before
    each split; ``stop()`` (optional) returning True ends the splitting (a time budget). Returns the pieces, each the
    certificate dict plus ``W``.
    """
    def piece(W, parent=None):
        try:
            return {"W": W, **certify(W, parent)}
        except NumericsError:
            if parent is not None and math.isfinite(parent["gamma"]):
                return {**parent, "W": W, "inherited": True}
            return {"W": W, "gamma": math.inf, "lower": 0.0, "margins": {}}

    pieces = [piece(np.eye(X.shape[0]))]
    while True:
        if tighten is not None:
            pieces = tighten_worst(pieces, tighten, stop)
        if len(pieces) >= max_pieces or (stop is not None and stop()):
            break
        worst = max(pieces, key=lambda p: p["gamma"])
        if worst["gamma"] <= worst["lower"] * (1 + rtol):
            break
        pieces = [p for p in pieces if p is not worst] + [piece(W, worst) for W in split_longest_edge(worst["W"], X)]
    return pieces


def robust_hinf_polytopic_split(systems: list[SS], max_pieces: int = 4, solvers=DEFAULT_SOLVERS,
                                rtol: float = 1e-3, stop=None, common: dict | None = None, deadline=None) -> dict:
    """Robust H∞ bound over a polytope with *piecewise* parameter-dependent Lyapunov matrices.

    The better of Lemma 8.2 (common P) and :func:`robust_hinf_polytopic_pd` on the whole polytope, then,
    while the worst piece's bound exceeds
    the H∞ norms at its own vertices by more than ``rtol`` (relative) and fewer than ``max_pieces``
    pieces exist, that piece is bisected along its longest edge (:func:`split_longest_edge`) and both
    halves are certified separately. The bound is the max over the pieces (valid for constant β; it
    tends to the true worst case as the pieces shrink). Returns ``{"gamma", "gamma_lmi", "pieces",
    "vertex_gains", "vertex_gamma_lower", "margins"}`` with ``pieces`` = [(W, γ_piece)]. ``stop()`` (optional)
    returning True ends the splitting and tightening (a time budget; the bound stays valid, only looser).
    ``common``: the result of :func:`robust_hinf_polytopic` on ``systems`` when already solved (the whole polytope's
    common P is not solved again). ``deadline``: see :func:`robust_hinf_polytopic` (a piece cut by it keeps its
    parent's bound, as a failed one).
    """
    from fdi_cli.numerics.norms import hinf_norm

    X = np.array([np.concatenate([np.ravel(getattr(s, k)) for k in "ABCD"]) for s in systems])

    def summary(best):
        return {"gamma": best["gamma_lmi"], "lower": best["vertex_gamma_lower"], "margins": best["margins"],
                "eps": best.get("eps"), "deferred": best.get("deferred", False)}

    def certify(W, parent):  # the halves reuse the ε of their parent's extended BRL (one solve instead of the search)
        return summary(piece_certificate([combine_systems(systems, w) for w in W], solvers=solvers, rtol=rtol,
                                         eps_values=None if parent is None else parent.get("eps"), defer=True,
                                         common=common if parent is None else None, deadline=deadline))

    def tighten(p):
        return summary(robust_hinf_polytopic_pq([combine_systems(systems, w) for w in p["W"]], solvers=solvers,
                                                deadline=deadline))

    pieces = bisect_pieces(certify, X, max_pieces, rtol, tighten, stop)
    gains = [hinf_norm(s) for s in systems]
    g = max(p["gamma"] for p in pieces)
    if not math.isfinite(g):
        raise NumericsError(f"robust H∞ bound with piecewise parameter-dependent P: no certificate for some of "
                            f"{len(pieces)} pieces of the polytope")
    margins = {f"piece {i}: {k}": v for i, p in enumerate(pieces) for k, v in p["margins"].items()}
    return {"gamma": max(g, max(gains)), "gamma_lmi": g, "pieces": [(p["W"], p["gamma"]) for p in pieces],
            "vertex_gains": gains, "vertex_gamma_lower": max(gains), "margins": margins}


__all__ = ["EPS_GRID", "PD_MAX_UNKNOWNS", "PQ_MAX_UNKNOWNS", "bisect_pieces", "combine_systems", "pd_unknowns",
           "piece_certificate", "robust_hinf_polytopic", "robust_hinf_polytopic_pd", "robust_hinf_polytopic_pq",
           "robust_hinf_polytopic_split", "split_longest_edge", "tighten_worst", "vertex_pairs"]
