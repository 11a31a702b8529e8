"""Robust analysis over model uncertainty (Ding 2008, Sec. 8.1, Lemmas 8.1–8.4).

* :func:`brl_blocks` / :func:`robustify` — the bounded real lemma (Lemma 7.8 CT, Lemma 7.9 DT) built
  from the products ``P A``, ``P B`` (so that structured P and the observer change of variables
  ``Y = P L`` can be used by the designs), and Lemma 8.1's bounding step
  ``M0 + Lm Δ Nm + (·)ᵀ < 0  ⇐  [[M0 + ε Nmᵀ Nm, Lm], [Lmᵀ, −ε I]] < 0`` for ΔᵀΔ ≤ I
  (the standard use of Lemma 8.1).
* :func:`robust_hinf_polytopic` — Lemma 8.2: ‖y‖₂ < γ‖d‖₂ over a polytope with a common P (only
  sufficient: quadratic stability); CT (8.6) and the DT analogue of Lemma 7.9.
* :func:`robust_hinf_normbounded` — Lemma 8.1 + BRL (the form of Theorem 8.1 (8.29) / Theorem 9.1–9.2)
  for ``ΔA = Ē Δ Ḡ``, ``ΔB = Ē Δ H̄``, ``ΔC = F Δ Ḡ``, ``ΔD = F Δ H̄``.
* :func:`robust_hminus_polytopic` — Lemma 8.3 corrected (the printed (8.7) is
  infeasible; the corrected vertex condition is the 2×2 Riccati form of Thm 7.13 case I). Vertex
  positivity does not imply positivity inside the polytope (C_βᵀC_β is convex in β): reported as a
  *vertex heuristic*, validated by sampling interior points.
* :func:`ms_stability` — Lemma 8.4: mean-square stability of x(k+1) = (A + Σ p_i A_i) x by the
  Kronecker spectral radius ρ(A⊗A + Σ σ_i² A_i⊗A_i) < 1 (exact) and by the LMI
  A P Aᵀ − P + Σ σ_i² A_i P A_iᵀ < 0, cross-checked.
* :func:`generator_hinf_bound` — certified ‖d → r‖ (or u, f) of a residual generator composed with
  every plant of the declared uncertainty (internal form), and :func:`sampled_gains` — the same
  gain computed independently on sampled plants.

cvxpy/scipy are imported inside the functions only.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.lmi import (
    DEFAULT_SOLVERS,
    brl_coordinates,
    interior_point,
    lmi_coordinates,
    solve,
    solve_backoff,
    system_coordinates,
    verify_definite,
)
from fdi_cli.numerics.statespace import SS


# ------------------------------------------------------------------------------------------------
# lib-agnostic block matrices (numpy for verification, cvxpy for solving)
# ------------------------------------------------------------------------------------------------
def _is_expr(x) -> bool:
    return hasattr(x, "is_constant") and hasattr(x, "value") and not isinstance(x, np.ndarray)


def bmat(rows):
    """``np.block`` for arrays, ``cp.bmat`` as soon as one block is a cvxpy expression."""
    if any(_is_expr(b) for r in rows for b in r):
        import cvxpy as cp

        return cp.bmat(rows)
    return np.block([[np.asarray(b, float) for b in r] for r in rows])


def symm(M):
    return (M + M.T) / 2


def Z(r, c):
    return np.zeros((r, c))


def I(k):  # noqa: E743 - block algebra reads better with I
    return np.eye(k)


def brl_blocks(P, PA, PB, C, D, g, discrete: bool, squared: bool) -> list[list]:
    """Block rows of the BRL matrix that must be ≺ 0.

    CT (Lemma 7.8): ``[[He(PA), PB, Cᵀ], [·, −gI, Dᵀ], [·, ·, −hI]]``;
    DT (Lemma 7.9): ``[[−P, PA, PB, 0], [·, −P, 0, Cᵀ], [·, ·, −gI, Dᵀ], [·, ·, ·, −hI]]``.
    ``squared``: g = γ², h = 1 (the form of (8.29)); else the "γ-form" g = h = γ of (8.6).
    """
    n, nw, nr = PA.shape[0], PB.shape[1], C.shape[0]
    h = 1.0 if squared else g
    if not discrete:
        return [[PA + PA.T, PB, C.T],
                [PB.T, -g * I(nw), D.T],
                [C, D, -h * I(nr)]]
    return [[-P, PA, PB, Z(n, nr)],
            [PA.T, -P, Z(n, nw), C.T],
            [PB.T, Z(nw, n), -g * I(nw), D.T],
            [Z(nr, n), C, D, -h * I(nr)]]


def extended_brl_blocks(P, G, GA, GB, C, D, g, discrete: bool, eps=None) -> list[list]:
    """Block rows of the *extended* (dilated) BRL that must be ≺ 0, with a slack G decoupled from P.

    DT (de Oliveira, Geromel & Bernussou 2002): ``[[P − G − Gᵀ, GA, GB, 0], [·, −P, 0, Cᵀ],
    [·, ·, −γI, Dᵀ], [·, ·, ·, −γI]] ≺ 0``; since G + Gᵀ − P ⪯ G P⁻¹ Gᵀ, a congruence with
    diag(G⁻¹, I, I, I) and a Schur complement give the BRL of Lemma 7.9.
    CT (Finsler's lemma on ẋ = Ax + Bw with the multiplier [G; εG; 0], Pipeleers et al. 2009):
    ``[[He(GA), P − G + ε(GA)ᵀ, GB, Cᵀ], [·, −ε He(G), εGB, 0], [·, ·, −γI, Dᵀ], [·, ·, ·, −γI]] ≺ 0``
    implies the BRL of Lemma 7.8 with the same P, for any fixed ε > 0.

    Both are affine in (P, A, B, C, D) for a fixed G, so vertex matrices P_i with one G certify
    ‖·‖∞ < γ on the whole polytope with the parameter-dependent P(β) = Σ βᵢ P_i (constant β).
    ``GA``, ``GB`` are passed as products so that the designs can use Y = G L.
    """
    n, nw, nr = GA.shape[0], GB.shape[1], C.shape[0]
    if discrete:
        return [[P - G - G.T, GA, GB, Z(n, nr)],
                [GA.T, -P, Z(n, nw), C.T],
                [GB.T, Z(nw, n), -g * I(nw), D.T],
                [Z(nr, n), C, D, -g * I(nr)]]
    X12 = P - G + eps * GA.T
    return [[GA + GA.T, X12, GB, C.T],
            [X12.T, -eps * (G + G.T), eps * GB, Z(n, nr)],
            [GB.T, eps * GB.T, -g * I(nw), D.T],
            [C, Z(nr, n), D, -g * I(nr)]]


def robustify(rows: list[list], Lm_rows: list, Nm_cols: list, eps) -> list[list]:
    """Lemma 8.1 (a): append the ``[Lm; −εI]`` row/column and add ``ε Nmᵀ Nm``.

    ``Lm_rows[i]`` is the block of Lm in block row i (None = zero), ``Nm_cols[j]`` the block of Nm in
    block column j (None = zero). The result ≺ 0 implies ``M0 + Lm Δ Nm + (·)ᵀ ≺ 0`` for all ΔᵀΔ ≤ I.
    """
    sizes = [r[i].shape[0] for i, r in enumerate(rows)]
    q = next(L.shape[1] for L in Lm_rows if L is not None)
    p = next(N.shape[0] for N in Nm_cols if N is not None)
    Nf = [N if N is not None else Z(p, s) for N, s in zip(Nm_cols, sizes)]
    out = []
    for i, r in enumerate(rows):
        new = []
        for j, b in enumerate(r):
            if np.any(Nf[i]) and np.any(Nf[j]):
                b = b + eps * (Nf[i].T @ Nf[j])
            new.append(b)
        new.append(Lm_rows[i] if Lm_rows[i] is not None else Z(sizes[i], q))
        out.append(new)
    out.append([(L.T if L is not None else Z(q, s)) for L, s in zip(Lm_rows, sizes)] + [-eps * I(q)])
    return out


def neg_def(M, margin: float):
    """cvxpy constraint sym(M) ⪯ −margin I."""
    k = M.shape[0]
    return symm(M) << -margin * np.eye(k)


def _scale(*mats) -> float:
    vals = [float(np.max(np.abs(M))) for M in mats if M is not None and np.size(M)]
    return max(vals + [1e-300]) if vals else 1.0


def _verify_all(mats: dict, tol: float | None = None) -> dict:
    """Verify every (name -> (numeric matrix, sign)) and return name -> relative margin."""
    out = {}
    for name, (M, sign) in mats.items():
        out[name] = verify_definite(M, name, sign, rtol=tol)
    return out


def _vertex_setup(systems: list[SS], scale_states: bool, what: str, gamma: float | None = None):
    """Checks and data shared by the polytopic bounds: every vertex stable (else NumericsError naming ``what`` and
    the eigenvalue), the vertex systems in the LMI coordinates of :func:`~fdi_cli.numerics.lmi.system_coordinates` (``gamma``: the gain level
    of the output-aware ones), the data scale and the strictness margin. Returns (T, systems in the new
    coordinates, scale, margin)."""
    if not systems:
        raise NumericsError(f"robust H∞ ({what}): no vertex systems")
    discrete = systems[0].discrete
    for i, s in enumerate(systems):
        if not s.is_stable():
            ev = s.poles()
            raise NumericsError(f"robust H∞ ({what}): vertex {i} is unstable (eigenvalue "
                                f"{ev[np.argmax(np.abs(ev) if discrete else ev.real)]:.4g})")
    T, sysd = system_coordinates(systems, scale_states, gamma)
    sc = _scale(*[M for s in sysd for M in (s.A, s.B, s.C, s.D)])
    return T, sysd, sc, defaults["lmi_margin"] * sc


def _back(T: np.ndarray, M: np.ndarray) -> np.ndarray:
    """A Lyapunov-type matrix found in the coordinates x̃ = T⁻¹x, in the original ones: T⁻ᵀ M T⁻¹."""
    Ti = np.linalg.inv(T)
    return Ti.T @ M @ Ti


# ------------------------------------------------------------------------------------------------
# Lemma 8.2: robust H∞ over a polytope
# ------------------------------------------------------------------------------------------------
def robust_hinf_polytopic(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True) -> dict:
    """Lemma 8.2 (CT (8.6)) / its DT analogue (Lemma 7.9 per vertex): min γ with a common P ≻ 0.

    With ``scale_states`` the LMI is solved in the output-aware coordinates of
    :func:`fdi_cli.numerics.lmi.brl_coordinates` at the largest vertex gain, and, when that fails, once more in
    those of :func:`fdi_cli.numerics.lmi.lmi_coordinates` (a similarity: the optimum is the same).
    Returns ``{"gamma", "P", "solver", "status", "margins", "vertex_gamma_lower"}``; raises
    NumericsError (naming the failed condition) when a vertex is unstable or the LMI is infeasible.
    Only *sufficient* (quadratic stability); ``vertex_gamma_lower`` = max exact vertex H∞ norm is
    a lower bound of the true worst case.
    """
    from fdi_cli.numerics.norms import hinf_norm

    _vertex_setup(systems, False, "Lemma 8.2")  # every vertex stable before the norms
    gains = [hinf_norm(s) for s in systems]
    lower = max(gains)
    try:
        out = _common_p_lmi(*_vertex_setup(systems, scale_states, "Lemma 8.2", lower), solvers)
    except NumericsError:
        As, Cs = [s.A for s in systems], [s.C for s in systems]
        if not scale_states or brl_coordinates(As, Cs, systems[0].discrete, lower) is None:
            raise  # the Lyapunov coordinates were the ones tried
        out = _common_p_lmi(*_vertex_setup(systems, scale_states, "Lemma 8.2"), solvers)
    return {**out, "gamma": max(out["gamma_lmi"], lower), "vertex_gamma_lower": lower, "vertex_gains": gains}


def _common_p_lmi(T, sysd, sc, mg, solvers) -> dict:
    """min γ of Lemma 8.2 on the vertex systems ``sysd`` in the coordinates x = T x̃ (P returned in the original
    ones)."""
    import cvxpy as cp

    discrete, n = sysd[0].discrete, sysd[0].n
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    cons = [P >> mg * I(n)]
    for s in sysd:
        cons.append(neg_def(bmat(brl_blocks(P, P @ s.A, P @ s.B, s.C, s.D, g, discrete, squared=False)), mg))

    def verify():
        Pv, gv = P.value, float(g.value)
        mats = {"P": (Pv, 1)}
        for i, s in enumerate(sysd):
            mats[f"(8.6) vertex {i}"] = (bmat(brl_blocks(Pv, Pv @ s.A, Pv @ s.B, s.C, s.D, gv, discrete, False)), -1)
        return _verify_all(mats)

    res = solve(cp.Minimize(g), cons, solvers=solvers, what="robust H∞ bound, Lemma 8.2 (common P over the vertices)",
                verify=verify)
    return {"gamma_lmi": float(g.value), "P": _back(T, P.value), "solver": res.solver, "status": res.status,
            "margins": res.checks}


#: ε of the CT extended BRL, in units of 1/max‖A_i‖ (line search: the LMI is convex for fixed ε only), in the
#: order tried (one per decade; the search stops at the vertex bound): 1–10 was best on random reference-model
#: error systems, 100 was needed for a lightly damped polytope without a common Lyapunov matrix
EPS_GRID = (1.0, 10.0, 0.1, 100.0)


def robust_hinf_polytopic_pd(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True,
                             eps_values=None) -> dict:
    """Robust H∞ bound over a polytope with a parameter-dependent Lyapunov matrix P(β) = Σ βᵢ P_i:
    min γ s.t. the extended BRL (:func:`extended_brl_blocks`) holds at every vertex with one slack G.

    A refinement of Lemma 8.2 (Ding 2008, Sec. 8.1) for *constant* uncertain parameters: every common-P
    certificate is (up to ε) a feasible point (G = P), so the bound is never much worse and often
    far less conservative. CT: line search over ε (``eps_values``, absolute; default EPS_GRID/max‖A_i‖ of
    the scaled data; the best is kept, the search stops within 1e-4 of the vertex gains). Only the first
    of ``solvers`` is used for the search (a first-order fallback returns unverifiable points here). Returns
    ``{"gamma", "gamma_lmi", "P_vertices", "G", "eps", "solver", "status", "margins", "vertex_gains"}``;
    raises NumericsError when no ε gives a verified solution.
    """
    import cvxpy as cp

    from fdi_cli.numerics.norms import hinf_norm

    T, sysd, sc, mg = _vertex_setup(systems, scale_states, "parameter-dependent P")
    discrete, n = systems[0].discrete, sysd[0].n
    Ps = [cp.Variable((n, n), symmetric=True) for _ in sysd]
    G = cp.Variable((n, n))
    g = cp.Variable()
    eps = None if discrete else cp.Parameter(nonneg=True)

    def rows(P, Gv, s, gv, ev):
        return extended_brl_blocks(P, Gv, Gv @ s.A, Gv @ s.B, s.C, s.D, gv, discrete, ev)

    mu = cp.Variable()  # strictness margin (≥ mg), maximised when the optimum must be backed off
    cons = ([P >> mu * I(n) for P in Ps] + [mu >= mg]
            + [symm(bmat(rows(P, G, s, g, eps))) << -mu * np.eye(2 * n + s.n_inputs + s.n_outputs)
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
        if eps is not None:
            eps.value = float(ev)

        def verify(ev=ev):
            mats = {f"P_{i}": (P.value, 1) for i, P in enumerate(Ps)}
            for i, (P, s) in enumerate(zip(Ps, sysd)):
                mats[f"extended BRL vertex {i}"] = (bmat(rows(P.value, G.value, s, float(g.value), ev)), -1)
            return _verify_all(mats)

        try:
            res = solve_backoff(g, mu, cons, verify, solvers=interior_point(solvers), margin_cap=1e-3 * sc,
                                what="robust H∞ bound, parameter-dependent P (extended BRL at the vertices)")
        except NumericsError as exc:
            errors.append(str(exc))
            continue
        if best is None or res.value < best["gamma_lmi"]:
            best = {"gamma_lmi": res.value, "P_vertices": [_back(T, P.value) for P in Ps],
                    "G": _back(T, G.value), "eps": ev, "solver": res.solver, "status": res.status,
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


def robust_hinf_polytopic_pq(systems: list[SS], solvers=DEFAULT_SOLVERS, scale_states: bool = True) -> dict:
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
    import cvxpy as cp

    from fdi_cli.numerics.norms import hinf_norm

    T, sysd, sc, mg = _vertex_setup(systems, scale_states, "parameter-dependent P, Ramos–Peres")
    discrete, n = systems[0].discrete, sysd[0].n
    Ps = [cp.Variable((n, n), symmetric=True) for _ in sysd]
    g = cp.Variable()

    def pair(Pa, Pb, gv, i, j):
        Mi = bmat(brl_blocks(Pa[i], Pa[i] @ sysd[j].A, Pa[i] @ sysd[j].B, sysd[j].C, sysd[j].D, gv, discrete, False))
        if i == j:
            return Mi
        return Mi + bmat(brl_blocks(Pb[j], Pb[j] @ sysd[i].A, Pb[j] @ sysd[i].B, sysd[i].C, sysd[i].D, gv, discrete,
                                    False))

    mu = cp.Variable()
    cons = [P >> mu * I(n) for P in Ps] + [mu >= mg]
    for i, j in vertex_pairs(len(sysd)):
        M = pair(Ps, Ps, g, i, j)
        cons.append(symm(M) << -mu * I(M.shape[0]))

    def verify():
        Pv = [P.value for P in Ps]
        mats = {f"P_{i}": (P, 1) for i, P in enumerate(Pv)}
        for i, j in vertex_pairs(len(sysd)):
            mats[f"BRL pair ({i}, {j})"] = (pair(Pv, Pv, float(g.value), i, j), -1)
        return _verify_all(mats)

    res = solve_backoff(g, mu, cons, verify, solvers=interior_point(solvers), margin_cap=1e-3 * sc,
                        what="robust H∞ bound, parameter-dependent P (Ramos–Peres vertex pairs)")
    gains = [hinf_norm(s) for s in systems]
    return {"gamma": max(res.value, max(gains)), "gamma_lmi": res.value, "P_vertices": [_back(T, P.value) for P in Ps],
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
                      defer: bool = False) -> dict:
    """The best certificate of one (sub-)polytope: Lemma 8.2's common P (cheap, and tight on small pieces) or,
    when that exceeds the vertex gains by more than ``rtol``, a parameter-dependent one: the extended BRL with
    vertex P_i (:func:`robust_hinf_polytopic_pd`, ε from ``eps_values``) while it has at most PD_MAX_UNKNOWNS
    unknowns, else the Ramos–Peres pairs (:func:`robust_hinf_polytopic_pq`) up to PQ_MAX_UNKNOWNS. The result of
    the winner: common P → key ``P``; extended BRL → keys ``G``, ``eps``, ``P_vertices``; Ramos–Peres →
    ``P_vertices`` only. With ``defer``, a certified common P is returned with ``deferred: True`` instead of solving
    the Ramos–Peres pairs (10–20 times its cost): :func:`tighten_worst` solves them only for the pieces that
    determine the bound."""
    best = None
    try:
        best = robust_hinf_polytopic(systems, solvers=interior_point(solvers))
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
            r = refine(systems, solvers=solvers, **kw)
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
                                rtol: float = 1e-3, stop=None) -> dict:
    """Robust H∞ bound over a polytope with *piecewise* parameter-dependent Lyapunov matrices.

    The better of Lemma 8.2 (common P) and :func:`robust_hinf_polytopic_pd` on the whole polytope, then,
    while the worst piece's bound exceeds
    the H∞ norms at its own vertices by more than ``rtol`` (relative) and fewer than ``max_pieces``
    pieces exist, that piece is bisected along its longest edge (:func:`split_longest_edge`) and both
    halves are certified separately. The bound is the max over the pieces (valid for constant β; it
    tends to the true worst case as the pieces shrink). Returns ``{"gamma", "gamma_lmi", "pieces",
    "vertex_gains", "vertex_gamma_lower", "margins"}`` with ``pieces`` = [(W, γ_piece)]. ``stop()`` (optional)
    returning True ends the splitting and tightening (a time budget; the bound stays valid, only looser).
    """
    from fdi_cli.numerics.norms import hinf_norm

    X = np.array([np.concatenate([np.ravel(getattr(s, k)) for k in "ABCD"]) for s in systems])

    def summary(best):
        return {"gamma": best["gamma_lmi"], "lower": best["vertex_gamma_lower"], "margins": best["margins"],
                "eps": best.get("eps"), "deferred": best.get("deferred", False)}

    def certify(W, parent):  # the halves reuse the ε of their parent's extended BRL (one solve instead of the search)
        return summary(piece_certificate([combine_systems(systems, w) for w in W], solvers=solvers, rtol=rtol,
                                         eps_values=None if parent is None else parent.get("eps"), defer=True))

    def tighten(p):
        return summary(robust_hinf_polytopic_pq([combine_systems(systems, w) for w in p["W"]], solvers=solvers))

    pieces = bisect_pieces(certify, X, max_pieces, rtol, tighten, stop)
    gains = [hinf_norm(s) for s in systems]
    g = max(p["gamma"] for p in pieces)
    if not math.isfinite(g):
        raise NumericsError(f"robust H∞ bound with piecewise parameter-dependent P: no certificate for some of "
                            f"{len(pieces)} pieces of the polytope")
    margins = {f"piece {i}: {k}": v for i, p in enumerate(pieces) for k, v in p["margins"].items()}
    return {"gamma": max(g, max(gains)), "gamma_lmi": g, "pieces": [(p["W"], p["gamma"]) for p in pieces],
            "vertex_gains": gains, "vertex_gamma_lower": max(gains), "margins": margins}


# ------------------------------------------------------------------------------------------------
# norm-bounded: Lemma 8.1 + BRL
# ------------------------------------------------------------------------------------------------
def robust_hinf_normbounded(sys: SS, Bp: np.ndarray, Dp: np.ndarray, Cz: np.ndarray, Dzw: np.ndarray,
                            solvers=DEFAULT_SOLVERS, scale_states: bool = True) -> dict:
    """min γ with ‖r‖₂ < γ‖w‖₂ for the system ``x' = (A + Bp Δ Cz) x + (B + Bp Δ Dzw) w``,
    ``r = (C + Dp Δ Cz) x + (D + Dp Δ Dzw) w`` and every ΔᵀΔ ≤ I (also time varying).

    Lemma 8.1 (a) applied to the BRL in the γ²-form of Theorem 8.1 (8.29) (CT) and Theorem 9.2 (9.37)
    (DT, the multiplier on the Ḡ, H̄ side). One SDP in (P, ε, γ²). ``Cz``, ``Dzw`` must already be
    normalised (multiplied by the σ_max bound).
    """
    import cvxpy as cp

    discrete = sys.discrete
    n = sys.n
    T = (lmi_coordinates([sys.A], discrete, np.abs(Bp) @ np.ones((Bp.shape[1], Cz.shape[0])) @ np.abs(Cz))
         if scale_states and n else np.eye(n))
    Ti = np.linalg.inv(T)
    A, B, C = Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T
    Bp_, Cz_ = Ti @ Bp, Cz @ T
    # balance the φ channel: Δ is invariant under φ → sφ, z → z/s
    a, b = np.linalg.norm(np.vstack([Bp_, Dp])), np.linalg.norm(np.hstack([Cz_, Dzw]))
    if a > 0 and b > 0:
        s = math.sqrt(b / a)
        Bp_, Dp_, Cz_, Dzw_ = Bp_ * s, Dp * s, Cz_ / s, Dzw / s
    else:
        Dp_, Dzw_ = Dp, Dzw
    sc = _scale(A, B, C, sys.D, Bp_, Dp_, Cz_, Dzw_)
    mg = defaults["lmi_margin"] * sc
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    eps = cp.Variable()

    def rows_of(Pv, gv, ev):
        rows = brl_blocks(Pv, Pv @ A, Pv @ B, C, sys.D, gv, discrete, squared=True)
        if not (np.any(Bp_) or np.any(Dp_)) or not (np.any(Cz_) or np.any(Dzw_)):
            return rows
        if discrete:
            Lm = [Pv @ Bp_, None, None, Dp_]
            Nm = [None, Cz_, Dzw_, None]
        else:
            Lm = [Pv @ Bp_, None, Dp_]
            Nm = [Cz_, Dzw_, None]
        return robustify(rows, Lm, Nm, ev)

    M = bmat(rows_of(P, g, eps))
    cons = [P >> mg * I(n), neg_def(M, mg), eps >= mg]

    def verify():
        Pv, gv, ev = P.value, float(g.value), float(eps.value)
        return _verify_all({"P": (Pv, 1), "(8.29)/(9.37) robust BRL": (bmat(rows_of(Pv, gv, ev)), -1)})

    what = "robust H∞ bound, Lemma 8.1 + BRL (Thm 8.1 (8.29) / Thm 9.2 (9.37) form)"
    res = solve(cp.Minimize(g), cons, solvers=solvers, what=what, verify=verify)
    gamma = math.sqrt(max(float(g.value), 0.0))
    return {"gamma": gamma, "eps": float(eps.value), "P": _back(T, P.value), "solver": res.solver, "status": res.status,
            "margins": res.checks}


# ------------------------------------------------------------------------------------------------
# Lemma 8.3 (corrected): robust H− over a polytope (vertex heuristic)
# ------------------------------------------------------------------------------------------------
def robust_hminus_polytopic(systems: list[SS], solvers=DEFAULT_SOLVERS, interior_samples: int = 0,
                            seed: int = 0) -> dict:
    """Lemma 8.3 corrected: max γ² with X = Xᵀ (sign-indefinite) and

    CT: ``[[A_iᵀX + XA_i + C_iᵀC_i, XE_i + C_iᵀF_i], [·, F_iᵀF_i − γ²I]] ≻ 0``,
    DT: ``[[A_iᵀXA_i − X + C_iᵀC_i, A_iᵀXE_i + C_iᵀF_i], [·, F_iᵀF_i + E_iᵀXE_i − γ²I]] ≻ 0``

    for every vertex. Needs F_i of full column rank (CT). **Vertex heuristic**: with
    ``interior_samples`` > 0 the H− index of systems at random convex combinations of the vertex
    data is computed by frequency sweep and its minimum reported (``interior_min``).
    """
    import cvxpy as cp

    from fdi_cli.numerics.norms import hminus_index

    discrete = systems[0].discrete
    n, k = systems[0].n, systems[0].n_inputs
    if not discrete:
        for i, s in enumerate(systems):
            sv = np.linalg.svd(s.D, compute_uv=False)
            if sv.size < k or sv[-1] <= 1e-10 * max(sv[0], 1e-300):
                raise NumericsError(f"robust H− (Lemma 8.3): vertex {i}: F lacks full column rank, the H− index "
                                    "over the whole axis is 0 (ill posed)")
    sc = _scale(*[M for s in systems for M in (s.A, s.B, s.C, s.D)])
    mg = defaults["lmi_margin"] * sc
    X = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()

    def mat(Xv, gv, s):
        A, E, C, F = s.A, s.B, s.C, s.D
        if discrete:
            return bmat([[A.T @ Xv @ A - Xv + C.T @ C, A.T @ Xv @ E + C.T @ F],
                         [E.T @ Xv @ A + F.T @ C, F.T @ F + E.T @ Xv @ E - gv * I(k)]])
        return bmat([[A.T @ Xv + Xv @ A + C.T @ C, Xv @ E + C.T @ F],
                     [E.T @ Xv + F.T @ C, F.T @ F - gv * I(k)]])

    cons = [symm(mat(X, g, s)) >> mg * I(n + k) for s in systems] + [g >= 0]

    def verify():
        return _verify_all({f"Lemma 8.3 (corrected) vertex {i}": (mat(X.value, float(g.value), s), 1)
                            for i, s in enumerate(systems)})

    res = solve(cp.Maximize(g), cons, solvers=solvers, what="robust H− bound, Lemma 8.3 (corrected, vertex check)",
                verify=verify)
    out = {"gamma": math.sqrt(max(float(g.value), 0.0)), "solver": res.solver, "status": res.status,
           "margins": res.checks, "heuristic": "vertex condition; interior points not certified (Lemma 8.3)",
           "vertex_hminus": [hminus_index(s) for s in systems]}
    if interior_samples:
        rng = np.random.default_rng(seed)
        vals = []
        for _ in range(interior_samples):
            b = rng.dirichlet(np.ones(len(systems)))
            s = SS(*(sum(bi * getattr(si, key) for bi, si in zip(b, systems)) for key in "ABCD"), systems[0].ts)
            vals.append(hminus_index(s))
        out["interior_min"] = float(min(vals))
    return out


def quadratic_stability(As, discrete: bool, solvers=DEFAULT_SOLVERS) -> bool:
    """Whether the vertex matrices have a common quadratic Lyapunov matrix P ⪰ I:
    A_iᵀP + PA_i ⪯ −I (CT) / A_iᵀPA_i − P ⪯ −I (DT). Necessary for every common-P robust LMI here."""
    import cvxpy as cp

    n = As[0].shape[0]
    T = lmi_coordinates(As, discrete)
    Ti = np.linalg.inv(T)
    As = [Ti @ A @ T for A in As]
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> I(n)]
    for A in As:
        M = A.T @ P @ A - P if discrete else A.T @ P + P @ A
        cons.append(symm(M) << -I(n))

    def verify():
        out = {}
        for i, A in enumerate(As):
            Pv = P.value
            M = A.T @ Pv @ A - Pv if discrete else A.T @ Pv + Pv @ A
            out[f"vertex {i}"] = verify_definite(M, f"Lyapunov vertex {i}", -1, rtol=1e-9)
        return out

    try:
        solve(cp.Minimize(cp.trace(P)), cons, solvers=solvers, what="quadratic stability", verify=verify)
        return True
    except NumericsError:
        return False


#: bisection steps of :func:`common_lyapunov_margin` (the deciding number to about 3 significant digits)
COMMON_P_BISECTIONS = 10


def common_lyapunov_margin(As, discrete: bool, solvers=DEFAULT_SOLVERS) -> dict:
    """Whether the vertex matrices have a common quadratic Lyapunov matrix (:func:`quadratic_stability`, one small
    LMI), and if not the deciding number: CT the smallest shift α* with a common P for every A_i − α I (the
    vertices lack the stability margin α* ≥ 0), DT the smallest ρ* with a common P for every A_i/ρ (ρ* ≥ 1), by
    bisection between the largest vertex spectral abscissa (radius), a lower bound, and the value at which P = I
    works. Necessary for every common-P LMI of Ch. 8 (Lemma 8.2, Alg. 8.2, Sec. 8.4.2). Returns {exists,
    margin, deciding}."""
    As = [np.asarray(A, float) for A in As]
    if quadratic_stability(As, discrete, solvers):
        return {"exists": True, "margin": None, "deciding": "a common Lyapunov matrix exists"}
    n = As[0].shape[0]
    if discrete:
        lo = max(float(np.max(np.abs(np.linalg.eigvals(A)))) for A in As)
        hi = max(float(np.linalg.norm(A, 2)) for A in As) * (1 + 1e-6)
        lo = max(lo, 1.0)

        def ok(x):
            return quadratic_stability([A / x for A in As], True, solvers)
    else:
        lo = max(max(float(np.max(np.linalg.eigvals(A).real)) for A in As), 0.0)
        hi = max(float(np.max(np.linalg.eigvalsh(A + A.T))) / 2 for A in As) + 1e-6 * max(
            1.0, max(float(np.linalg.norm(A, 2)) for A in As))

        def ok(x):
            return quadratic_stability([A - x * np.eye(n) for A in As], False, solvers)
    for _ in range(COMMON_P_BISECTIONS):
        mid = (lo + hi) / 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    what = (f"common P only for A_i/ρ with ρ ≥ {hi:.4g} > 1: the vertices would need spectral radius below "
            f"1/{hi:.4g} of their own" if discrete else
            f"common P only for A_i − αI with α ≥ {hi:.4g} > 0: the vertices lack a common stability margin of "
            f"{hi:.4g}")
    return {"exists": False, "margin": hi, "deciding": what}


# ------------------------------------------------------------------------------------------------
# Lemma 8.4: mean-square stability
# ------------------------------------------------------------------------------------------------
def ms_operator(A: np.ndarray, As, variances) -> np.ndarray:
    """A⊗A + Σ σ_i² A_i⊗A_i: vec(M(k+1)) = this · vec(M(k)) for M = E[x xᵀ] (Def. 8.1)."""
    K = np.kron(A, A)
    for Ai, v in zip(As, variances):
        K = K + v * np.kron(Ai, Ai)
    return K


def ms_stability(A: np.ndarray, As, variances, lmi: bool = True, solvers=DEFAULT_SOLVERS) -> dict:
    """Lemma 8.4: MS stability of x(k+1) = (A + Σ p_i(k) A_i) x(k), E p_i² = ``variances[i]``.

    Primary test: ρ(A⊗A + Σ σ_i² A_i⊗A_i) < 1 (exact). Cross-check (``lmi``): feasibility of
    P ⪰ I, A P Aᵀ − P + Σ σ_i² A_i P A_iᵀ ⪯ −I (homogeneous, so this normalisation is no loss).
    Returns ``{"stable", "rho", "lmi_feasible", "consistent"}``.
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(ms_operator(A, As, variances))))) if n else 0.0
    out = {"stable": rho < 1.0, "rho": rho}
    if lmi and n:
        import cvxpy as cp

        P = cp.Variable((n, n), symmetric=True)
        M = A @ P @ A.T - P
        for Ai, v in zip(As, variances):
            M = M + v * (Ai @ P @ Ai.T)
        cons = [P >> I(n), symm(M) << -I(n)]

        def verify():
            Pv = P.value
            Mv = A @ Pv @ A.T - Pv + sum(v * (Ai @ Pv @ Ai.T) for Ai, v in zip(As, variances))
            return _verify_all({"P": (Pv, 1), "Lemma 8.4 LMI": (Mv, -1)}, tol=defaults["lmi_verify_rtol_coarse"])

        try:
            solve(cp.Minimize(cp.trace(P)), cons, solvers=solvers, what="Lemma 8.4 MS-stability LMI", verify=verify)
            feas = True
        except NumericsError:
            feas = False
        out["lmi_feasible"] = feas
        # near ρ = 1 the LMI is ill conditioned: only flag an inconsistency away from the boundary
        out["consistent"] = feas == out["stable"] or abs(rho - 1.0) < 1e-3
    return out


# ------------------------------------------------------------------------------------------------
# residual generators composed with uncertain plants
# ------------------------------------------------------------------------------------------------
def _channel_cols(form, channel: str):
    return list(range(form.slices[channel].start, form.slices[channel].stop))


def _error_transform(n: int, nl: int) -> np.ndarray:
    """T with T⁻¹ = T: [x_l; z] → [x_l; x − z], x = the first n of the nl loop states."""
    X = np.eye(n, nl)
    return np.block([[np.eye(nl), np.zeros((nl, n))], [X, -np.eye(n)]])


def _error_coordinates(sys: SS, n: int, nl: int | None = None) -> SS:
    """Similarity [x_l; z] → [x_l; x − z] when the generator has the plant's order (observer-based generators:
    z ≈ x, so the difference is the well-conditioned estimation error); x_l is the plant state (open loop, nl = n)
    or [x; x_c] (closed loop). Exact for any generator."""
    nl = n if nl is None else nl
    if sys.n != nl + n:
        return sys
    T = _error_transform(n, nl)
    return SS(T @ sys.A @ T, T @ sys.B, sys.C @ T, sys.D, sys.ts)


def composed_channel(pv, gen_system: SS, channel: str = "d") -> SS:
    """``channel`` → r of the generator composed with the plant ``pv`` in the loop the spec declares: the internal
    form (open loop) or plant + controller + generator (:func:`fdi_cli.model.loop.compose_generator`, Ding 2008,
    Sec. 3.6; channel u is then the reference w), in error coordinates."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.loop import compose_generator, controller_of

    K = controller_of(pv)
    if K is None:
        form = internal_form(pv, gen_system)
        return _error_coordinates(form.system.columns(_channel_cols(form, channel)), pv.n)
    sys, sl = compose_generator(pv, K, gen_system)
    c = sl["ref" if channel == "u" else channel]
    return _error_coordinates(sys.columns(list(range(c.start, c.stop))), pv.n, sys.n - gen_system.n)


def generator_hinf_bound(plant, unc, gen_system: SS, channel: str = "d", solvers=DEFAULT_SOLVERS, stop=None) -> dict:
    """Certified sup over the declared uncertainty of ‖``channel`` → r‖ (channel u, d or f) of
    the generator composed with the plant (the internal form, :func:`fdi_cli.model.internal.internal_form`).

    Polytopic / parametric: Lemma 8.2 on the vertex internal forms; when that common-P bound exceeds the vertex
    gains, the piecewise parameter-dependent bound (:func:`robust_hinf_polytopic_split`, ended by ``stop()``, and not
    begun when ``stop()`` is already true and the common-P bound exists) if smaller. Norm-bounded: Lemma 8.1 + BRL on the LFT with Bp = [E; B_gy F], Dp = D_gy F, Cz = bound·[G 0],
    Dzw = bound·(H | J | 0).
    """
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.loop import compose_generator, controller_of, normbounded_loop
    from fdi_cli.model.uncertainty import NormBounded, as_polytope

    poly = as_polytope(unc, plant)
    if poly is not None:
        systems = [composed_channel(pv, gen_system, channel) for pv in poly.vertex_plants(plant)]
        try:
            out = robust_hinf_polytopic(systems, solvers=solvers)
            out["lemma"] = "Lemma 8.2 (common P over the vertices)"
        except NumericsError:
            out = None
        spent = out is not None and stop is not None and stop()  # a valid common-P bound, the budget spent
        if (out is None or out["gamma_lmi"] > out["vertex_gamma_lower"] * (1 + 1e-6)) and not spent:
            try:
                pd = robust_hinf_polytopic_split(systems, solvers=solvers, stop=stop)
            except NumericsError:
                if out is None:
                    raise
            else:
                if out is None or pd["gamma"] < out["gamma"]:
                    out = {**pd, "lemma": f"extended BRL, parameter-dependent P on {len(pd['pieces'])} "
                           "piece(s) of the polytope (constant uncertain parameters)"}
        out["worst_vertex"] = int(np.argmax(out["vertex_gains"]))
        return out
    if isinstance(unc, NormBounded):
        if gen_system.discrete != plant.discrete:
            raise NumericsError("norm-bounded uncertainty: the generator and the plant must share the time domain")
        K = controller_of(plant)
        if K is None:
            form = internal_form(plant, gen_system)
            sys = form.system.columns(_channel_cols(form, channel))
            ku = plant.ku
            Bgy, Dgy = gen_system.B[:, ku:], gen_system.D[:, ku:]
            Bp = np.vstack([unc.E, Bgy @ unc.F])
            Cz = np.hstack([unc.Gs, np.zeros((unc.p, gen_system.n))])
            Dp = Dgy @ unc.F
            Dzw = {"u": unc.Hs, "d": unc.Js, "f": np.zeros((unc.p, plant.kf))}[channel]
            nl = plant.n
        else:  # the loop with φ = Δ z as an extra input (E, F appended to E_d, F_d): its columns are Bp, Dp
            nbl = normbounded_loop(plant, unc.E, unc.F, unc.Gs, unc.Hs, unc.Js, K)
            if np.max(np.abs(nbl["Dzphi"]), initial=0.0) > 0:
                raise NumericsError("norm-bounded uncertainty in closed loop with a direct path z → φ "
                                    "(H · controller feedthrough · F ≠ 0): Lemma 8.1 does not apply")
            pe = replace(plant, Ed=np.hstack([unc.E, plant.Ed]), Fd=np.hstack([unc.F, plant.Fd]))
            full, sl = compose_generator(pe, K, gen_system)
            phi = list(range(sl["d"].start, sl["d"].start + unc.q))
            c = sl["ref" if channel == "u" else channel]
            sys = full.columns(list(range(c.start + (unc.q if channel == "d" else 0), c.stop)))
            Bp, Dp = full.B[:, phi], full.D[:, phi]
            nl = full.n - gen_system.n
            Cz = np.hstack([nbl["Gz"], np.zeros((unc.p, gen_system.n))])
            kr = sl["ref"].stop
            Dzw = {"u": nbl["Hz"][:, :kr], "d": nbl["Hz"][:, kr:kr + plant.kd], "f": nbl["Hz"][:, kr + plant.kd:]}[channel]
        if gen_system.n == plant.n:
            T = _error_transform(plant.n, nl)
            sys = _error_coordinates(sys, plant.n, nl)
            Bp, Cz = T @ Bp, Cz @ T
        out = robust_hinf_normbounded(sys, Bp, Dp, Cz, Dzw, solvers=solvers)
        out["lemma"] = "Lemma 8.1 + BRL"
        return out
    raise NumericsError(f"robust H∞ bound: uncertainty kind {getattr(unc, 'kind', unc)!r} has no H∞ certificate "
                        "(stochastic uncertainty: use the mean-square bounds of Thms 8.2–8.3)")


def sampled_gains(plant, unc, gen_system: SS, count: int = 200, seed: int = 0, channel: str = "d") -> dict:
    """H∞ norm of ``channel`` → r of the generator composed with ``count`` sampled plants (all polytope
    vertices first), computed independently of any LMI; also the stability of each composition."""
    from fdi_cli.numerics.norms import hinf_norm

    rng = np.random.default_rng(seed)
    gains, stable = [], []
    for pv in unc.sample(plant, count, rng):
        s = composed_channel(pv, gen_system, channel)
        ok = s.is_stable()
        stable.append(ok)
        gains.append(hinf_norm(s) if ok else np.inf)
    return {"gains": np.asarray(gains), "stable": np.asarray(stable), "max": float(np.max(gains))}


def robustness_table(plant, unc, generators: dict, count: int = 50, seed: int = 1) -> list[dict]:
    """Nominal and sampled worst-case ‖R_d‖∞ and H−(R_f) of each generator composed with the plant and with
    ``count`` plants sampled from ``unc`` (vertices first) — the before/after comparison
    (reference model vs robust design). Pure function; ``generators``: name → SS [u; y] → r.
    Each row: generator, nominal_Rd, worst_Rd, nominal_Hminus, worst_Hminus, unstable (sampled compositions
    that are unstable; their gains are ∞ and they are left out of the H− minimum), Rd_gains (all samples)."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm, hminus_index

    def indices(pv, gen):
        form = internal_form(pv, gen)
        if not form.system.is_stable():
            return np.inf, np.nan
        rd = hinf_norm(form.block("d")) if plant.kd else np.nan
        hm = hminus_index(form.block("f")) if plant.kf else np.nan
        return rd, hm

    plants = list(unc.sample(plant, count, np.random.default_rng(seed)))
    rows = []
    for name, gen in generators.items():
        rd0, hm0 = indices(plant, gen)
        vals = np.array([indices(pv, gen) for pv in plants])
        stable = np.isfinite(vals[:, 0])
        rows.append({"generator": name, "nominal_Rd": float(rd0), "worst_Rd": float(np.max(vals[:, 0])),
                     "nominal_Hminus": float(hm0),
                     "worst_Hminus": float(np.nanmin(vals[stable, 1])) if plant.kf and stable.any() else float("nan"),
                     "unstable": int(np.sum(~stable)), "Rd_gains": vals[:, 0].tolist()})
    return rows


def stochastic_monte_carlo(plant, unc, L, V, u, d, f, runs: int = 2000, seed: int = 0, dist: str = "normal") -> dict:
    """Monte Carlo of the FDF (L, V) on the stochastically uncertain plant (Ding 2008 (8.52)–(8.56)),
    x(0) = x̂(0) = 0, inputs u (N×k_u), d (N×k_d), f (N×k_f) common to all runs. Returns the sample mean
    ``r_mean`` (N×k_r) and the sample variance ``r_var`` = E‖r − r̄‖² (N,)."""
    rng = np.random.default_rng(seed)
    A, B, C, D, Ed, Fd, Ef, Ff = plant.A, plant.B, plant.C, plant.D, plant.Ed, plant.Fd, plant.Ef, plant.Ff
    N, n = u.shape[0], plant.n
    x = np.zeros((runs, n))
    xh = np.zeros((runs, n))
    R = np.zeros((N, runs, V.shape[0]))
    s = np.asarray(unc.stds)
    for k in range(N):
        if dist == "uniform":
            pk = rng.uniform(-1, 1, (runs, unc.count)) * math.sqrt(3.0) * s
        else:
            pk = rng.standard_normal((runs, unc.count)) * s
        def pert(key, base, pk=pk):
            out = np.broadcast_to(base, (runs,) + base.shape).copy()
            for i, t in enumerate(unc.terms):
                if np.any(t[key]):
                    out += pk[:, i, None, None] * t[key][None]
            return out
        Ak, Bk, Ck, Dk, Ek, Fk = (pert(kk, M) for kk, M in (("A", A), ("B", B), ("C", C), ("D", D), ("Ed", Ed),
                                                              ("Fd", Fd)))
        y = (np.einsum("rij,rj->ri", Ck, x) + np.einsum("rij,j->ri", Dk, u[k]) + np.einsum("rij,j->ri", Fk, d[k])
             + Ff @ f[k])
        res = y - xh @ C.T - u[k] @ D.T
        R[k] = res @ V.T
        x = (np.einsum("rij,rj->ri", Ak, x) + np.einsum("rij,j->ri", Bk, u[k]) + np.einsum("rij,j->ri", Ek, d[k])
             + Ef @ f[k])
        xh = xh @ A.T + u[k] @ B.T + res @ L.T
    mean = R.mean(axis=1)
    var = ((R - mean[:, None, :]) ** 2).sum(axis=2).mean(axis=1)
    return {"r_mean": mean, "r_var": var}


def reference_residual(plant, Lopt, Vopt, d, f) -> np.ndarray:
    """r_ref(k) of the nominal reference FDF (A − L_opt C, ...) driven by d, f from x_ref(0) = 0."""
    A_ref = plant.A - Lopt @ plant.C
    Ed, Ef = plant.Ed - Lopt @ plant.Fd, plant.Ef - Lopt @ plant.Ff
    x = np.zeros(plant.n)
    out = []
    for k in range(d.shape[0]):
        out.append(Vopt @ (plant.C @ x + plant.Fd @ d[k] + plant.Ff @ f[k]))
        x = A_ref @ x + Ed @ d[k] + Ef @ f[k]
    return np.array(out)


__all__ = ["reference_residual", "robustness_table", "stochastic_monte_carlo", "bmat", "brl_blocks", "generator_hinf_bound", "ms_operator", "ms_stability", "robust_hinf_normbounded",
           "robust_hinf_polytopic", "robust_hminus_polytopic", "robustify", "sampled_gains"]
