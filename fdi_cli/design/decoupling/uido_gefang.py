"""Ge & Fang unknown-input diagnostic observer (Ding 2008, Sec. 6.5.1, Thm 6.10 / Alg. 6.9).

G is one Jordan block, G = q I_s + N (ones on the sub-diagonal, eq. 6.52). Thm 6.10 writes the rows
as T_i = Σ_{k<i} X_{i−k} M_k with M_k = (1/k!) C Q^{(k)}(q), Q(q) = c(q)(qI − A)⁻¹, and L = −c(G) X. Here the same family is solved as one linear problem in [T, L, v]
(avoiding the powers of A and c(G) of (6.54) and the resolvent powers (qI − A)⁻ᵏ; see gefang_uido_rows). The
decoupling conditions T E_d = L F_d (corrected: (6.50)–(6.51) print wC(pI − G)⁻¹(E_d − LF_d) + vF_d for w(pI − G)⁻¹(T E_d − L F_d) + v F_d) and the output
condition w T = v C, v F_d = 0 with w = e_sᵀ (no loss of generality: a polynomial in N commuting
with G maps any w with w_s ≠ 0 to e_sᵀ) are solved **jointly** for [T, L_1 … L_s, v] (rather than
the greedy recursion of Alg. 6.9 Steps 6–10), for s = 1, 2, … (Alg. 6.9 Steps 3, 9):
the first s with a solution that sees every decouplable fault is used (Remark 6.5: minimal order).
The book's X follows as X = −c(G)⁻¹ L (reported for small n). Everything is computed on the balanced,
time-scaled data and mapped back.

    z' = G z + H u + L y,  r = v y − w z − (v D) u,  H = T B − L D.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import DECOUPLE_FIELD, decoupled_columns, decoupling_exists
from fdi_cli.design.observer_parity.observers import order_field
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import resolve
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Num

OPTIONS = Map({
    "pole": F(Num(doc="the eigenvalue q of the Jordan block G (Alg. 6.9 Step 4); default −α (continuous, α = "
                      "spectral radius of the balanced A) or 0.5 (discrete)")),
    "order": order_field("observer order s: a number, 'min' (smallest s with a decoupled solution seeing some "
                         "fault, Remark 6.5) or 'auto' (smallest s at which every fault decouplable by Thm 6.2 "
                         "is seen)"),
    **DECOUPLE_FIELD,
})


def _jordan(q: float, s: int) -> np.ndarray:
    return q * np.eye(s) + np.diag(np.ones(s - 1), -1)


def gefang_uido_rows(Ah, Ch, Edh, Fdh, qh: float, s: int, rtol: float | None = None):
    """Basis of the solutions x = [T (row-major), L_1 … L_s, v] of the joint linear problem (scaled
    data), and the map x ↦ (T, L, v). Returns (list of (T, L, v) per basis vector, the map).

    The unknowns include T itself: the equations T_i (A − qI) − T_{i−1} − L_i C = 0, T E_d − L F_d = 0,
    T_s − v C = 0, v F_d = 0 are all first order in the data. Eliminating T through the resolvent,
    T_i = Σ_j ± L_j C R^{i−j+1} with R = (qI − A)⁻¹, is exact in theory but its columns grow like
    ‖R‖^s (q near an eigenvalue of A, s up to n + 1): the rank decision then admits spurious null
    vectors (relative residual 1e-3 … 1e-1) and the order is rejected."""
    from fdi_cli.numerics.linalg import null_space

    n, m = Ah.shape[0], Ch.shape[0]
    kd = Edh.shape[1]
    G = _jordan(qh, s)
    I_s, I_n = np.eye(s), np.eye(n)
    nT, nL = s * n, s * m
    # row-major vec: vec(X K) = (I ⊗ Kᵀ) vec X, vec(G X) = (G ⊗ I) vec X
    es = I_s[-1:]
    blocks = [
        [np.kron(I_s, Ah.T) - np.kron(G, I_n), -np.kron(I_s, Ch.T), np.zeros((nT, m))],  # TA − GT − LC
        [np.kron(I_s, Edh.T), -np.kron(I_s, Fdh.T), np.zeros((s * kd, m))],               # T E_d − L F_d
        [np.kron(es, I_n), np.zeros((n, nL)), -Ch.T],                                      # e_sᵀT − v C
        [np.zeros((kd, nT + nL)), Fdh.T],                                                  # v F_d
    ]
    Mx = np.vstack([np.hstack(b) for b in blocks])

    def rows_of(x):
        return x[:nT].reshape(s, n), x[nT:nT + nL].reshape(s, m), x[nT + nL:]

    sc = np.linalg.norm(Mx, axis=0)
    sc = np.where(sc > 0, sc, 1.0)
    Nb = null_space(Mx / sc[None, :], resolve("rank_rtol", rtol)) / sc[:, None]
    # drop the trivial directions T = 0 (L, v in the left null space of C when m > rank C): they carry
    # no observer and, mixed in, make T pure rounding noise; keep the part of the basis that moves T
    if Nb.shape[1]:
        Nb = np.linalg.qr(Nb)[0]
        _, sv, Vh = np.linalg.svd(Nb[:nT], full_matrices=False)
        Nb = Nb @ Vh[:int(np.sum(sv > 1e-8))].T
    return [rows_of(Nb[:, k]) for k in range(Nb.shape[1])], rows_of


def _scaled_data(plant, cols, opts: dict, method: str):
    """The balanced, time-scaled data (α, Â, Ĉ, Ê_d, F̂_d, scaling) and the Jordan eigenvalue q (Alg. 6.9 Step 4)."""
    from fdi_cli.numerics.parity import time_scale

    dom = TimeDomain.of(plant.discrete, plant.ts)
    Ed, Fd = plant.Ed[:, cols], plant.Fd[:, cols]
    alpha, (Ah, Edh, Ch), sc = time_scale(plant.A, Ed, C=plant.C, output_scaling=True, alpha=dom.time_scale(None))
    Fdh = sc.out[:, None] * Fd
    q = opts.get("pole")
    if q is None:
        q = 0.5 if dom.discrete else -alpha  # the documented default pole of each domain
    q = float(q)
    if not dom.is_stable([q]):
        raise MethodNotApplicable(method, f"option pole q = {q} is not stable")
    if np.min(np.abs(np.linalg.eigvals(plant.A) - q)) < 1e-9 * max(1.0, abs(q)):
        raise MethodNotApplicable(method, f"q = {q} is an eigenvalue of A: (qI − A) is singular (choose another pole)")
    return alpha, (Ah, Ch, Edh, Fdh), sc, q


def _unscaled_observer(plant, cols, x, rows_of, alpha: float, sc, q: float, s: int):
    """(T, L, v, G, w, H, generator) of one null vector x of the scaled problem, mapped back, or the reason it is
    rejected (a str): T E_d − L F_d and e_sᵀT − v C must hold on the original data."""
    from fdi_cli.numerics.statespace import SS

    Ed, Fd = plant.Ed[:, cols], plant.Fd[:, cols]
    Th, Lsh, vh = rows_of(x)
    # map back: T = T̂ D⁻¹, L = α L̂ S, v = v̂ S
    # (the scaled Jordan block q/α I + N is α⁻¹(qI + αN); the row scaling diag(α^{s−i}) maps
    # qI + αN to qI + N and keeps w = e_sᵀ)
    rs = (alpha ** (s - 1 - np.arange(s)))[:, None]
    T = rs * Th / sc.T[None, :]
    L = rs * alpha * Lsh * sc.out[None, :]
    v = (vh * sc.out)[None, :]
    nrm = max(np.abs(T).max(), 1e-300)
    T, L, v = T / nrm, L / nrm, v / nrm
    tres = np.linalg.norm(T @ Ed - L @ Fd) / max(np.linalg.norm(T) * np.linalg.norm(Ed),
                                                  np.linalg.norm(L) * np.linalg.norm(Fd), 1e-300)
    if tres > 1e-8 or np.linalg.norm(T[-1] - v[0] @ plant.C) > 1e-8 * max(np.linalg.norm(T), 1e-300):
        return f"numerically inconsistent null vector ({tres:.1e})"
    G = _jordan(q, s)
    w = np.zeros((1, s))
    w[0, -1] = 1.0
    H = T @ plant.B - L @ plant.D
    gen = SS(G, np.hstack([H, L]), -w, np.hstack([-v @ plant.D, v]), TimeDomain.of(plant.discrete, plant.ts).ts)
    return T, L, v, G, w, H, gen


def _search_order(plant, cols, opts: dict, method: str):
    """Alg. 6.9 Steps 3, 9 / Remark 6.5: the first order s whose decoupled solution sees the faults the option
    ``order`` asks for (every decouplable one for 'auto', some for 'min'). Returns (s, (T, L, v, G, w, H, gen),
    fault transfers, q, table of the orders tried)."""
    from fdi_cli.analysis.decoupling import puidp
    from fdi_cli.model.internal import relative_transfer

    alpha, (Ah, Ch, Edh, Fdh), sc, q = _scaled_data(plant, cols, opts, method)
    per = puidp(plant)["per_fault"]
    want = [f for f in plant.additive_faults if per[f.name]["solvable"]]
    mode = opts.get("order", "auto")
    orders = list(range(1, plant.n + 2)) if mode in ("auto", "min") else [int(mode)]
    table = []
    rng = np.random.default_rng(0)
    for s in orders:
        sols, rows_of = gefang_uido_rows(Ah, Ch, Edh, Fdh, q / alpha, s)
        table.append({"s": s, "dim": len(sols)})
        if not sols:
            continue
        # a generic combination sees every fault seen by some basis vector
        w8 = rng.standard_normal(len(sols))
        x = sum(c * np.concatenate([T.ravel(), Ls.ravel(), v]) for c, (T, Ls, v) in zip(w8, sols))
        obs = _unscaled_observer(plant, cols, x, rows_of, alpha, sc, q, s)
        if isinstance(obs, str):
            table[-1]["rejected"] = obs
            continue
        gen = obs[-1]
        seen = {f.name: relative_transfer(plant, gen, "f", [f.column]) for f in plant.additive_faults}
        ok = (all(seen[f.name] > 1e-8 for f in want) if mode == "auto" else
              any(seen[f.name] > 1e-8 for f in want) if mode == "min" else True)
        if ok:
            return s, obs, seen, q, table
    raise MethodNotApplicable(method, f"no Jordan-form UIDO of order s <= {orders[-1]} sees every decouplable "
                              f"fault (orders tried: {table})", ["uido", "uifdf-geometric"])


def _book_parameter_X(A, G, L, q: float, checks: dict) -> np.ndarray | None:
    """The book's parameter X = −c(G)⁻¹ L (Thm 6.10) for small n (c(G) grows like |q|^n); records c(q)."""
    if A.shape[0] > 12:
        return None
    a = np.real(np.poly(A))  # highest power first
    s = G.shape[0]
    cG = np.zeros((s, s))
    for coef in a:
        cG = cG @ G + coef * np.eye(s)
    try:
        X = -np.linalg.solve(cG, L)
    except np.linalg.LinAlgError:
        return None
    checks["c_of_q"] = float(np.polyval(a, q))
    return X


def design_uido_gefang(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 6.10 / Alg. 6.9 (joint solve in [T, L, v]; see the module docstring)."""
    from fdi_cli.model.internal import relative_transfer

    method = "uido-gefang"
    cols = decoupled_columns(plant, opts, method, ["do-gefang", "fdf"])
    A, C, D = plant.A, plant.C, plant.D
    Ed, Fd = plant.Ed[:, cols], plant.Fd[:, cols]
    s, (T, L, v, G, w, H, gen), seen, q, table = _search_order(plant, cols, opts, method)
    luen = float(np.linalg.norm(T @ A - G @ T - L @ C) /
                 max(np.linalg.norm(T) * np.linalg.norm(A), np.linalg.norm(L) * np.linalg.norm(C), 1e-300))
    ted = float(np.linalg.norm(T @ Ed - L @ Fd) /
                max(np.linalg.norm(T) * np.linalg.norm(Ed), np.linalg.norm(L) * np.linalg.norm(Fd), 1e-300))
    outres = float(np.linalg.norm(w @ T - v @ C) / max(np.linalg.norm(T), 1e-300))
    checks = {"order_s": s, "q": q, "order_search": table, "luenberger_TA_GT_LC": luen, "TEd_LFd_relative": ted,
              "output_wT_vC": outres, "generator_eigenvalues": [[q, 0.0]] * s,
              "known_input_decoupling": relative_transfer(plant, gen, "u"),
              "Rd_relative": relative_transfer(plant, gen, "d", cols), "fault_relative_transfer": seen}
    mats = {"G": G, "T": T, "L": L, "H": H, "v": v, "w": w, "q": v @ D}
    X = _book_parameter_X(A, G, L, q, checks)
    if X is not None:
        mats["X"] = X
    if max(luen, ted, outres) > 1e-8 or checks["Rd_relative"] > 1e-7 or checks["known_input_decoupling"] > 1e-8:
        raise NumericsError(f"{method}: the design does not verify (Luenberger {luen:.2e}, T E_d − L F_d {ted:.2e}, "
                            f"wT − vC {outres:.2e}, R_d {checks['Rd_relative']:.2e}); try another pole q or "
                            "uifdf-geometric")
    return DesignResult(ResidualGenerator(gen, method, opts, ("r1",), mats), checks=checks,
                        notes=[f"Jordan-form UIDO of order s = {s}, G = {q:g} I + N (Thm 6.10)"])


METHODS = [
    Method(
        name="uido-gefang",
        invariance=("depends on the state coordinates: Alg. 6.9 is solved on the balanced, row-normalised data and its "
                    "solution is taken in those coordinates"),
        section="Ding 2008, Sec. 6.5.1, Thm 6.10 / Alg. 6.9",
        summary="Ge & Fang unknown-input diagnostic observer with a Jordan-block G = qI + N (joint solve of the "
                "decoupling and output conditions, smallest order)",
        options=OPTIONS,
        conditions="k_d > 0 and the PUIDP is solvable (Thm 6.2); q stable and not an eigenvalue of A; practical "
                   "for moderate n (a dense null space of size s(n + m) + m)",
        applies=decoupling_exists,
        design=design_uido_gefang,
        priority=1,
    ),
]
