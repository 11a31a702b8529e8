"""The LMIs of the reference-model designs (Ding 2008, Alg. 8.1 / Alg. 8.2): the book's block-diagonal synthesis LMI,
the full-P and piecewise analyses at fixed (L, V), and (L, V) at fixed Lyapunov certificates."""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.robust.budget import solve_deadline
from fdi_cli.design.robust.error_system import RefModelData
from fdi_cli.errors import NumericsError, TimeLimitError
from fdi_cli.numerics.lmi import interior_point, refuse_beyond_ipm


def _val(x):
    return x if isinstance(x, np.ndarray) else np.asarray(x.value, float)


def _rows(ctx, dd, PA, PB, C, D, P, g, eps, Lx, Fy):
    from fdi_cli.analysis.brl import brl_blocks, robustify

    nb = ctx["nb"]
    rows = brl_blocks(P, PA, PB, C, D, g, ctx["plant"].discrete, squared=nb is not None)
    if nb is not None:
        if ctx["plant"].discrete:
            rows = robustify(rows, [Lx, None, None, Fy], [None, nb["Gn"], nb["Hn"], None], eps)
        else:
            rows = robustify(rows, [Lx, None, Fy], [nb["Gn"], nb["Hn"], None], eps)
    return rows


def _Ebar(ctx, L):
    nb, n = ctx["nb"], ctx["plant"].n
    return np.vstack([np.zeros((n, nb["q"])), nb["Ex"], nb["E"] - L @ nb["F"]])


def blockdiag_size(ctx) -> tuple[int, list[int]]:
    """(unknowns, PSD block sizes) of :func:`_synth_blockdiag`'s LMI: P_xx, P33, Y, V (unless fixed), γ (and ε), the
    blocks P_xx ⪰ 0, P33 ⪰ 0 and one BRL block per vertex."""
    ps, data, nb = ctx["plant"], ctx["data"], ctx["nb"]
    n, m = ps.n, ps.m
    nx = data[0].order - n
    rows = data[0].order * (2 if ps.discrete else 1) + data[0].k + ctx["kr"] + (0 if nb is None else nb["q"])
    kv = 0 if ctx["Vfix"] is not None else ctx["kr"] * m
    return nx * (nx + 1) // 2 + n * (n + 1) // 2 + n * m + kv + 2, [nx, n] + [rows] * len(data)


def _synth_blockdiag(ctx):
    """The design LMI of the book: P = blkdiag(P_xx, P33), Y = P33 L ((8.38)/(8.29) linearised)."""
    from fdi_cli.analysis.brl import I, Z, bmat, neg_def, symm
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import solve, verify_definite

    ps, data, nb, mg = ctx["plant"], ctx["data"], ctx["nb"], ctx["mg"]
    n, m = ps.n, ps.m
    nx = data[0].order - n  # [x_ref; x_l]
    what = ("Alg. 8.1 / Thm 8.1 (8.29), reference-model FDF, norm-bounded" if nb is not None
            else f"Alg. 8.2 {'(8.40)–(8.43) DT' if ps.discrete else '(8.37)–(8.39)'}, reference-model FDF, polytopic")
    refuse_beyond_ipm(interior_point(ctx["solvers"]), *blockdiag_size(ctx), what)
    Pxx = af.Variable((nx, nx), symmetric=True)
    P33 = af.Variable((n, n), symmetric=True)
    Y = af.Variable((n, m))
    V = af.Variable((ctx["kr"], m)) if ctx["Vfix"] is None else ctx["Vfix"]
    g = af.Variable()
    eps = af.Variable() if nb is not None else None

    def rows_for(dd, Pxx_, P33_, Y_, V_, g_, eps_):
        PA, PB, C, D = dd.products(Pxx_, P33_, Y_, V_)
        P = bmat([[Pxx_, Z(nx, n)], [Z(n, nx), P33_]])
        Lx = Fy = None
        if nb is not None:
            Lx = bmat([[Pxx_ @ np.vstack([np.zeros((n, nb["q"])), nb["Ex"]])], [P33_ @ nb["E"] - Y_ @ nb["F"]]])
            Fy = -(V_ @ nb["F"])
        return _rows(ctx, dd, PA, PB, C, D, P, g_, eps_, Lx, Fy)

    cons = [Pxx >> mg * I(nx), P33 >> mg * I(n)]
    sizes = []
    for dd in data:
        M = bmat(rows_for(dd, Pxx, P33, Y, V, g, eps))
        sizes.append(M.shape[0])
        cons.append(neg_def(M, mg))
    if eps is not None:
        cons.append(eps >= mg)
    if ctx["kappa"] is not None:  # ‖L̃‖ ≤ κ/‖T‖₂ implies ‖L‖ = ‖T L̃‖ ≤ κ in the original coordinates
        mu = af.Variable()
        k = float(ctx["kappa"]) / float(np.linalg.norm(ctx["T"], 2))
        cons += [P33 >> mu * I(n), mu >= mg, symm(bmat([[P33, Y], [Y.T, k ** 2 * mu * I(m)]])) >> 0]

    def verify():
        Pxv, P3v, Yv, Vv, gv = _val(Pxx), _val(P33), _val(Y), _val(V), float(g.value)
        ev = float(eps.value) if eps is not None else None
        out = {"P_xx": verify_definite(Pxv, "P_xx", 1), "P33": verify_definite(P3v, "P33", 1)}
        for i, dd in enumerate(data):
            name = "(8.29) robust BRL" if nb is not None else f"N_{i + 1} ≺ 0 (8.39)/(8.43)"
            out[name] = verify_definite(bmat(rows_for(dd, Pxv, P3v, Yv, Vv, gv, ev)), name, -1)
        return out

    try:
        # interior-point solvers only: SCS spent 100 s on the n = 12 closed-loop test's LMI for a point that failed
        res = solve(af.Minimize(g), cons, solvers=interior_point(ctx["solvers"]), what=what, verify=verify,
                    deadline=solve_deadline(ctx))
    except TimeLimitError:
        raise
    except NumericsError as exc:
        raise NumericsError(f"{exc}. Possible causes: no common quadratic Lyapunov function of the plant over the "
                            "uncertainty (quadratic stability fails), or the norm cap L_bound is too tight") from None
    L = np.linalg.solve(_val(P33), _val(Y))
    gv = float(g.value)
    gamma = math.sqrt(max(gv, 0.0)) if nb is not None else gv
    info = {"solver": res.solver, "status": res.status, "lmi_margins": res.checks, "lmi_sizes": sizes,
            "eps": float(eps.value) if eps is not None else None}
    return L, _val(V), gamma, info


def _analysis(ctx, L, V):
    """Full-P certificate of ‖r_ref − r‖ at fixed (L, V): (γ, P) (Lemma 8.2 / Lemma 8.1 + BRL). Polytopes: the first
    solver only, as in :func:`_synth_fixed` (these are refinement steps; a failure ends the refinement)."""
    from fdi_cli.analysis.robust import robust_hinf_normbounded
    from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic

    ps, nb = ctx["plant"], ctx["nb"]
    ts = ps.ts if ps.discrete else None
    systems = [dd.system(L, V, ts) for dd in ctx["data"]]
    if nb is None:
        r = robust_hinf_polytopic(systems, solvers=interior_point(ctx["solvers"]),  # output-aware coordinates
                                  deadline=solve_deadline(ctx))
        ctx.setdefault("common_p", []).append((systems, r))
        return r["gamma_lmi"], r["P"]
    r = robust_hinf_normbounded(systems[0], _Ebar(ctx, L), -V @ nb["F"], nb["Gn"], nb["Hn"], solvers=ctx["solvers"],
                                scale_states=False, deadline=solve_deadline(ctx))
    return r["gamma"], r["P"]


def _synth_fixed(ctx, cert: dict):
    """(L, V, γ) at fixed Lyapunov certificates, where the BRL is linear in (L, V, γ, ε):

    * ``{"P": P}`` — a common full P (Lemma 8.2 / Lemma 8.1 + BRL);
    * ``{"pieces": [{"data", "G", "eps"} or {"data", "P_vertices"} or {"data", "P"}, …]}`` — per piece of the
      polytope, a common P of the piece; or the slack G of the extended BRL
      (:func:`fdi_cli.analysis.brl.extended_brl_blocks`) with free matrices P_i at the piece's vertices
      (polytopes only): G A_o = G [A_xx; A_e0] − G_e L A_e1 stays linear in L; or fixed vertex matrices P_i of
      the Ramos–Peres pairs (:func:`fdi_cli.analysis.robust_polytopic.robust_hinf_polytopic_pq`).
    """
    from fdi_cli.analysis.brl import I, bmat, extended_brl_blocks, symm
    from fdi_cli.analysis.robust_polytopic import vertex_pairs
    from fdi_cli.numerics import affine as af
    from fdi_cli.numerics.lmi import solve_backoff, verify_definite

    ps, nb, mg = ctx["plant"], ctx["nb"], ctx["mg"]
    n, m = ps.n, ps.m
    no = ctx["data"][0].order
    L = af.Variable((n, m))
    V = af.Variable((ctx["kr"], m)) if ctx["Vfix"] is None else ctx["Vfix"]
    g = af.Variable()
    eps = af.Variable() if nb is not None else None
    # blocks: constraint terms [(vertex data, matrix multiplying A_o from the left, Lyapunov matrix)], ε, the free
    # P_i of an extended BRL (None: fixed-P BRL, the sum of the terms ≺ 0)
    blocks = []
    for p in cert.get("pieces", [{"P": cert.get("P"), "data": ctx["data"]}]):
        data = p["data"]
        if "G" in p:
            for dd in data:
                Pi = af.Variable((no, no), symmetric=True)
                blocks.append(([(dd, p["G"], Pi)], p["eps"], Pi))
        elif "P_vertices" in p:  # Ramos–Peres pairs: M(P_i, S_j) + M(P_j, S_i) ≺ 0
            Pv = p["P_vertices"]
            for i, j in vertex_pairs(len(data)):
                terms = [(data[j], Pv[i], Pv[i])] + ([(data[i], Pv[j], Pv[j])] if i != j else [])
                blocks.append((terms, None, None))
        else:
            blocks.extend(([(dd, p["P"], p["P"])], None, None) for dd in data)

    def rows_for(term, P_, L_, V_, g_, eps_, ew, extended):
        dd, W, _ = term
        We = W @ dd.Le
        WA = W @ dd.A0 - We @ L_ @ dd.A1
        WB = W @ dd.B0 - We @ L_ @ dd.B1
        C, D = dd.C0 - V_ @ dd.C1, dd.Dc0 - V_ @ dd.Dc1
        if extended:
            return extended_brl_blocks(P_, W, WA, WB, C, D, g_, ps.discrete, ew)
        Lx = Fy = None
        if nb is not None:
            Lx = W @ dd.S @ np.vstack([np.zeros((n, nb["q"])), nb["Ex"], nb["E"]]) - We @ L_ @ nb["F"]
            Fy = -(V_ @ nb["F"])
        return _rows(ctx, dd, WA, WB, C, D, P_, g_, eps_, Lx, Fy)

    def block_matrix(b, L_, V_, g_, eps_, Pfree=None):
        terms, ew, Pvar = b  # an extended BRL has its own free P_i (DT: ε is None)
        M = sum(bmat(rows_for(t, t[2] if Pfree is None else Pfree, L_, V_, g_, eps_, ew, Pvar is not None))
                for t in terms)
        if Pvar is not None:
            return M
        T = _lyapunov_congruence(sum(t[2] for t in terms) / len(terms), M.shape[0], ps.discrete)
        return T.T @ M @ T

    mu = af.Variable()  # strictness margin (≥ mg), maximised when the optimum must be backed off
    cons = [mu >= mg]
    for b in blocks:
        M = block_matrix(b, L, V, g, eps)
        cons.append(symm(M) << -mu * I(M.shape[0]))
    cons += [b[2] >> mu * I(no) for b in blocks if b[2] is not None]
    if eps is not None:
        cons.append(eps >= mg)
    if ctx["kappa"] is not None:  # ‖T L̃‖₂ ≤ κ: the cap on L in the original coordinates
        k = float(ctx["kappa"])
        cons.append(symm(bmat([[k * I(n), ctx["T"] @ L], [(ctx["T"] @ L).T, k * I(m)]])) >> 0)
    def verify():
        ev = float(eps.value) if eps is not None else None
        out = {}
        for i, b in enumerate(blocks):
            kind = "extended BRL" if b[2] is not None else "fixed-P BRL"
            Pfree = None if b[2] is None else _val(b[2])
            out[f"{kind} {i}"] = verify_definite(block_matrix(b, _val(L), _val(V), float(g.value), ev, Pfree),
                                                 f"{kind} {i}", -1)
            if b[2] is not None:
                out[f"P_{i}"] = verify_definite(Pfree, f"P_{i}", 1)
        return out

    solve_backoff(g, mu, cons, verify, solvers=interior_point(ctx["solvers"]), margin_cap=1e-3 * ctx["scale"],
                  what="reference-model design, (L, V) at fixed Lyapunov certificates", deadline=solve_deadline(ctx))
    gv = float(g.value)
    return _val(L), _val(V), (math.sqrt(max(gv, 0.0)) if nb is not None else gv)


def _lyapunov_congruence(P: np.ndarray, size: int, discrete: bool) -> np.ndarray:
    """T = blkdiag(P^(-1/2) per state block row (one CT, two DT), I) for a BRL matrix M of ``size`` rows at a fixed
    Lyapunov matrix P: Tᵀ M T ≺ 0 ⟺ M ≺ 0, and Tᵀ M T is the BRL in the state coordinates where P = I. The fixed
    P of a full-P analysis spans many decades (P ⪰ W_o/γ, Ding 2008, Sec. 8.3, near-unobservable error states):
    at it the BRL matrix of the closed-loop n = 6 test has entries from 1e-2 (the γ blocks) to 1e5 and the
    interior-point method stalls; in these coordinates it is balanced."""
    w, U = np.linalg.eigh((P + P.T) / 2)
    Q = (U / np.sqrt(w)) @ U.T
    no = P.shape[0]
    T = np.eye(size)
    for k in range(2 if discrete else 1):
        T[k * no:(k + 1) * no, k * no:(k + 1) * no] = Q
    return T


def _analysis_piece(ctx, L, V, data, eps=None, tighten=False) -> dict:
    """Certificate of ‖r_ref − r‖ at fixed (L, V) on the piece of the polytope spanned by the vertex ``data``
    (:func:`fdi_cli.analysis.robust_polytopic.piece_certificate`, the Ramos–Peres pairs deferred; ``tighten``: those pairs
    alone): {gamma, lower (max vertex gain), data, P | G, eps | P_vertices, deferred}."""
    from fdi_cli.analysis.robust_polytopic import piece_certificate, robust_hinf_polytopic_pq

    ps = ctx["plant"]
    systems = [dd.system(L, V, ps.ts if ps.discrete else None) for dd in data]
    r = (robust_hinf_polytopic_pq(systems, solvers=ctx["solvers"], deadline=solve_deadline(ctx)) if tighten
         else piece_certificate(systems, solvers=ctx["solvers"], eps_values=eps, defer=True,
                                common=_solved_common_p(ctx, systems), deadline=solve_deadline(ctx)))
    cert = ({"G": r["G"], "eps": r["eps"]} if "G" in r else {"P_vertices": r["P_vertices"]} if "P_vertices" in r
            else {"P": r["P"]})
    return {"gamma": r["gamma_lmi"], "lower": r["vertex_gamma_lower"], "data": data,
            "deferred": r.get("deferred", False), **cert}


def _solved_common_p(ctx, systems) -> dict | None:
    """The common-P result (Lemma 8.2) of a full-P analysis solved on the same vertex systems (equal matrices: the
    whole polytope at an (L, V) the common-P rounds analysed, typically the one they ended with; the last analysis of
    the rounds may be of a candidate they rejected), else None."""
    for done, r in reversed(ctx.get("common_p", [])):
        if len(done) == len(systems) and all(np.array_equal(getattr(a, k), getattr(b, k))
                                             for a, b in zip(done, systems) for k in "ABCD"):
            return r
    return None


def _piece_data(ctx, W) -> list:
    """RefModelData at the vertices of a sub-simplex (rows of W: barycentric weights; the loop blocks are affine
    in the weights, in closed loop as the hull of the vertex loops)."""
    from fdi_cli.model.loop import combine_vertices

    loops, (Lo, Vo) = [dd.loop for dd in ctx["data"]], ctx["ref"]
    return [RefModelData(ctx["plant"], Lo, Vo, loop=combine_vertices(loops, w), tracking=ctx["tracking"]) for w in W]
