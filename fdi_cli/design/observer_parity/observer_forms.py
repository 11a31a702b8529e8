"""Observer realisations of parity relations (Ding 2008, Thm 5.7 / Alg. 5.1 and Thm 5.12).

Given a parity vector v_s = [v_{s,0} … v_{s,s}] (v_s H_{o,s} = 0) and the last column g of the
companion matrix G = [G_o g], the diagnostic observer

    z' = G z + H u + L y,      r = v y − w z − q u

with T (rows t_i = Σ_{j=i}^{s} v_{s,j} C A^{j−i}), L (row i = −v_{s,i−1} − g_i v_{s,s}),
H = T B − L D, w = [0 … 0 1], v = v_{s,s}, q = v_{s,s} D solves the Luenberger equations
T A − G T = L C, v C − w T = 0. With g = 0 it is the s-step dead-beat observer whose residual equals
the parity residual v_s (y_s − H_{u,s} u_s) exactly (Ding 2008, eq. 5.104–5.105).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdi_cli.numerics.defaults import defaults, resolve


@dataclass(frozen=True)
class DiagnosticObserver:
    G: np.ndarray
    H: np.ndarray
    L: np.ndarray
    T: np.ndarray
    v: np.ndarray  # 1 x m
    w: np.ndarray  # 1 x s
    q: np.ndarray  # 1 x k_u


def companion_last_column(poles: np.ndarray) -> np.ndarray:
    """g with det(pI − [G_o g]) = Π (p − λ_i): g_i = −c_{i−1}."""
    c = np.real_if_close(np.poly(poles))  # [1, c_{s-1}, ..., c_0]
    c = np.real(c)
    return -c[::-1][:-1].astype(float)


def companion(g: np.ndarray) -> np.ndarray:
    s = g.size
    G = np.zeros((s, s))
    if s > 1:
        G[1:, :-1] = np.eye(s - 1)
    G[:, -1] = g
    return G


def do_from_parity_vector(A, B, C, D, v_s: np.ndarray, g: np.ndarray) -> DiagnosticObserver:
    """Theorem 5.7 / 5.12: the diagnostic observer of order s for the parity vector ``v_s``."""
    m = C.shape[0]
    s = v_s.size // m - 1
    if s < 1:
        raise ValueError("a parity vector of order s >= 1 is needed")  # programming error: callers choose s ≥ 1
    blocks = v_s.reshape(s + 1, m)  # blocks[i] = v_{s,i}
    n = A.shape[0]
    CA = [C]
    for _ in range(s - 1):
        CA.append(CA[-1] @ A)
    T = np.zeros((s, n))
    for i in range(1, s + 1):
        for j in range(i, s + 1):
            T[i - 1] += blocks[j] @ CA[j - i]
    L = -(blocks[:s] + np.outer(g, blocks[s]))
    H = T @ B - L @ D
    w = np.zeros((1, s))
    w[0, -1] = 1.0
    v = blocks[s][None, :]
    return DiagnosticObserver(G=companion(g), H=H, L=L, T=T, v=v, w=w, q=v @ D)


def luenberger_residuals(A, C, obs: DiagnosticObserver) -> dict[str, float]:
    """Relative residuals ‖TA − GT − LC‖ and ‖vC − wT‖ (verification)."""
    scale = max(np.linalg.norm(obs.T @ A), np.linalg.norm(obs.L @ C), np.linalg.norm(obs.T), 1e-300)
    r1 = np.linalg.norm(obs.T @ A - obs.G @ obs.T - obs.L @ C) / scale
    scale2 = max(np.linalg.norm(obs.v @ C), np.linalg.norm(obs.T), 1e-300)
    r2 = np.linalg.norm(obs.v @ C - obs.w @ obs.T) / scale2
    return {"luenberger_TA_GT_LC": float(r1), "output_vC_wT": float(r2)}


# =============================================================================================
# Parity-vector based design core, shared by `do`, `uido`, `uido-minorder`, `ui-parity` and
# `parity` (Ding 2008, Alg. 5.1 / Thm 5.7 = Thm 5.12, Alg. 6.12, Alg. 6.13).
#
# All rank and null-space work is done on the balanced, time-scaled, output-normalised problem
# Â = T_b⁻¹ A T_b / α, Ê = T_b⁻¹ E / α, Ĉ = S C T_b (stiff plants such as EHSA need it).
# A scaled parity vector v̂ maps back by v_{s,i} = α^{−i} v̂_{s,i} S, and the observer matrix T by
# t_i = α^{−i} t̂_i T_b⁻¹ with t̂_i = Σ_{j≥i} v̂_{s,j} Ĉ Â^{j−i}: the powers of A are only ever
# formed for the scaled matrix, so T is accurate entry by entry even when A spans 1e-7 .. 5e12.
# =============================================================================================

@dataclass(frozen=True)
class ScaledParityProblem:
    """The scaled parity matrices of one order s (Ding 2008, eqs. 5.86–5.87, 6.11)."""

    s: int
    m: int
    Ah: np.ndarray
    Ch: np.ndarray
    Bh: np.ndarray
    alpha: float
    t: np.ndarray  # diagonal state scaling T_b
    out: np.ndarray  # diagonal output scaling S
    Ho: np.ndarray  # scaled H_o,s (columns normalised)
    Hd: np.ndarray  # scaled H_d,s (columns normalised; may have 0 columns)
    Hf: tuple  # scaled H_f,s per fault (columns normalised)
    basis: np.ndarray  # orthonormal rows N̂ with N̂ [Ĥ_o Ĥ_d] ≈ 0
    rank: dict  # RankInfo of [Ĥ_o Ĥ_d] as a dict
    shift: float = 0.0  # c: the observer is realised for A − cI (see do_from_scaled_vector)
    shifted: tuple | None = None  # (Â_t, Ĉ_t, α_t, t_t, out_t) of A − cI

    @property
    def dim(self) -> int:
        return int(self.basis.shape[0])

    def unscale(self, vhat: np.ndarray) -> np.ndarray:
        """v_{s,i} = α^{−i} v̂_{s,i} S."""
        v = np.array(vhat, dtype=float).reshape(self.s + 1, self.m)
        for i in range(self.s + 1):
            v[i] = v[i] * self.alpha ** (-i) * self.out
        return v.reshape(-1)

    def rescale(self, v: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`unscale`: v̂_{s,i} = α^{i} v_{s,i} S⁻¹."""
        vh = np.array(v, dtype=float).reshape(self.s + 1, self.m)
        for i in range(self.s + 1):
            vh[i] = vh[i] * self.alpha ** i / self.out
        return vh.reshape(-1)

    def fault_gains(self, vhat: np.ndarray) -> list[float]:
        """Scale-free sensitivity ‖v̂ Ĥ_f,i‖ / ‖v̂‖ per fault (columns of Ĥ_f,i normalised)."""
        nv = max(float(np.linalg.norm(vhat)), 1e-300)
        return [float(np.linalg.norm(vhat @ H)) / nv if H.size else 0.0 for H in self.Hf]

    def null_residuals(self, vhat: np.ndarray) -> dict[str, float]:
        """‖v̂ Ĥ_o,s‖ and ‖v̂ Ĥ_d,s‖ relative to ‖v̂‖ (unit columns): ≈ 1e-15 when exact."""
        nv = max(float(np.linalg.norm(vhat)), 1e-300)
        out = {"vs_Hos_relative": float(np.abs(vhat @ self.Ho).max(initial=0.0)) / nv}
        if self.Hd.size:
            out["vs_Hds_relative"] = float(np.abs(vhat @ self.Hd).max(initial=0.0)) / nv
        return out


def _unit_columns(M: np.ndarray) -> np.ndarray:
    if M.size == 0:
        return M
    nc = np.linalg.norm(M, axis=0)
    return M[:, nc > 0] / nc[nc > 0]


def shift_parity_vector(vt: np.ndarray, c: float, m: int) -> np.ndarray:
    """Coefficients of N(z) = Σ_j ṽ_j (z − c)^j in powers of z: v_k = Σ_{j≥k} C(j, k) (−c)^{j−k} ṽ_j.

    Parity spaces are invariant under the shift z = z̃ + c (a change of polynomial basis): the
    parity space of (A − cI, E, C, F) maps onto that of (A, E, C, F) by this map."""
    from math import comb

    vt = np.asarray(vt, dtype=float).reshape(-1, m)
    s = vt.shape[0] - 1
    v = np.zeros_like(vt)
    for k in range(s + 1):
        for j in range(k, s + 1):
            v[k] += comb(j, k) * (-c) ** (j - k) * vt[j]
    return v.reshape(-1)


def parity_shift(A, discrete: bool) -> float:
    """Shift c used for the null-space computation: the mean eigenvalue trace(A)/n for discrete plants
    (sampled plants have A ≈ I + A_c ts, whose clustered spectrum makes H_o,s nearly rank deficient),
    0 for continuous plants (time scaling suffices there)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if not discrete or A.shape[0] == 0:
        return 0.0
    return float(np.trace(A) / A.shape[0])


def scaled_parity_problem(A, B, C, s: int, Ed=None, Fd=None, faults=(), rtol: float | None = None,
                          alpha: float | None = None, shift: float = 0.0, output_scales=None) -> ScaledParityProblem:
    """Build the scaled parity problem of order s and the basis of {v̂ : v̂ [Ĥ_o Ĥ_d] = 0}.

    Ding 2008, eq. (5.70) (no E_d) and eq. (6.83) / Alg. 6.12 Step 1 (with E_d); scaling as in the
    balanced and time-scaled. ``faults`` is a sequence of (E_i, F_i) pairs whose parity matrices H_f,s
    are kept for the sensitivity checks. ``output_scales``: the output scaling S of
    :func:`~fdi_cli.numerics.parity.time_scale` (default the row norms of the balanced C): the metric in which the
    basis is orthonormal and the vectors are selected.
    """
    from fdi_cli.numerics.linalg import left_null_space, rank_info
    from fdi_cli.numerics.parity import (
        markov_toeplitz,
        observability_matrix,
        time_scale,
        unscale_parity_vectors,
    )

    rt = resolve("rank_rtol", rtol)
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, n)
    m = C.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    Ed = np.zeros((n, 0)) if Ed is None else np.asarray(Ed, dtype=float).reshape(n, -1)
    Fd = np.zeros((m, Ed.shape[1])) if Fd is None else np.asarray(Fd, dtype=float).reshape(m, -1)
    faults = [(np.asarray(E, float).reshape(n, -1), np.asarray(F, float).reshape(m, -1)) for E, F in faults]
    mats = [B, Ed] + [E for E, _ in faults]
    alpha, sc, scaling = time_scale(A, *mats, C=C, alpha=alpha, output_scaling=True, output_scales=output_scales)
    Ah, Ch = sc[0], sc[-1]
    Bh, Edh = sc[1], sc[2]
    S = scaling.out
    Ho = _unit_columns(observability_matrix(Ah, Ch, s))
    Hd = _unit_columns(markov_toeplitz(Ah, Edh, Ch, Fd * S[:, None], s)) if Ed.shape[1] else np.zeros((Ho.shape[0], 0))
    Hf = tuple(_unit_columns(markov_toeplitz(Ah, Eh, Ch, F * S[:, None], s)) for Eh, (_, F) in zip(sc[3:-1], faults))
    M = np.hstack([Ho, Hd])
    info = rank_info(M, rt)
    basis = left_null_space(M, rt)
    if shift:
        # null space of the shifted problem (better conditioned), mapped to the unshifted scaled basis
        At = A - shift * np.eye(n)
        alpha_t, sct, sclt = time_scale(At, Ed, C=C, output_scaling=True, output_scales=output_scales)
        Hot = _unit_columns(observability_matrix(sct[0], sct[-1], s))
        Hdt = (_unit_columns(markov_toeplitz(sct[0], sct[1], sct[-1], Fd * sclt.out[:, None], s)) if Ed.shape[1]
               else np.zeros((Hot.shape[0], 0)))
        Mt = np.hstack([Hot, Hdt])
        info = rank_info(Mt, rt)
        Nt = left_null_space(Mt, rt)
        rows = []
        for vt_hat in Nt:
            vt = unscale_parity_vectors(vt_hat[None, :], alpha_t, s, sclt.out)[0]
            v = shift_parity_vector(vt, shift, m)
            vh = np.array(v).reshape(s + 1, m)
            for i in range(s + 1):
                vh[i] = vh[i] * alpha ** i / S
            rows.append(vh.reshape(-1))
        if rows:
            Q, _ = np.linalg.qr(np.array(rows).T)
            basis = Q.T
        else:
            basis = np.zeros((0, M.shape[0]))
        shifted = (sct[0], sct[-1], float(alpha_t), sclt.T, sclt.out)
    else:
        shifted = None
    return ScaledParityProblem(s=int(s), m=m, Ah=Ah, Ch=Ch, Bh=Bh, alpha=float(alpha), t=scaling.T, out=S,
                               Ho=Ho, Hd=Hd, Hf=Hf, basis=basis, rank=info.to_dict(), shift=float(shift),
                               shifted=shifted)


def visible_faults(prob: ScaledParityProblem, tol: float | None = None) -> list[bool]:
    """Whether some vector of the (decoupled) parity space sees fault i (Ding 2008, (6.12) per fault)."""
    tol = resolve("fault_gain_rtol", tol)
    out = []
    for H in prob.Hf:
        if prob.dim == 0 or H.size == 0:
            out.append(False)
            continue
        out.append(bool(np.linalg.norm(prob.basis @ H, 2) > tol))
    return out


def select_parity_vectors(prob: ScaledParityProblem, selection: str = "auto", index: int | None = None,
                          weights=None, want=None, seed: int = 0) -> tuple[np.ndarray, dict]:
    """Rows of combination weights W (k × dim) choosing parity vectors v̂ = W N̂ from the basis.

    Ding 2008 leaves the choice of v_s free in Ch. 5–6:

    * ``auto`` — one vector, the combination that maximises the (equally weighted, normalised)
      sensitivity to every fault and the weight of the last block v_{s,s} (needed for a full-order
      observer), perturbed until every fault in ``want`` is seen, then replaced by the vector that maximises
      the smallest gain of those faults (:func:`maximin_parity_vector`) when that keeps v_{s,s} ≠ 0;
    * ``max_vss`` — maximise ‖v̂_{s,s}‖; ``first`` — the first basis vector; ``all`` — every basis
      vector (a residual vector); ``index`` — basis vector k; ``weights`` — a given combination.
    """
    dim = prob.dim
    info = {"selection": selection}
    if dim == 0:
        return np.zeros((0, 0)), info
    m = prob.m
    N = prob.basis
    if weights is not None:
        w = np.asarray(weights, dtype=float).reshape(1, -1)
        if w.shape[1] != dim:
            from fdi_cli.errors import MethodNotApplicable

            raise MethodNotApplicable("parity-vector selection", f"weights need {dim} entries (dim of the "
                                      f"parity space at s = {prob.s}), got {w.shape[1]}")
        info["selection"] = "weights"
        return w, info
    if index is not None:
        if not 0 <= int(index) < dim:
            from fdi_cli.errors import MethodNotApplicable

            raise MethodNotApplicable("parity-vector selection", f"index {index} outside the parity-space "
                                      f"basis 0..{dim - 1} at s = {prob.s}")
        info["selection"] = f"index {int(index)}"
        return np.eye(dim)[[int(index)]], info
    if selection == "all":
        return np.eye(dim), info
    if selection == "first":
        return np.eye(dim)[[0]], info
    last = N[:, -m:]
    if selection == "max_vss":
        U, _, _ = np.linalg.svd(last)
        return U[:, [0]].T, info
    # auto
    blocks = []
    for H in prob.Hf:
        K = N @ H if H.size else np.zeros((dim, 0))
        nk = np.linalg.norm(K)
        if nk > defaults["fault_gain_rtol"]:
            blocks.append(K / nk)
    nl = np.linalg.norm(last)
    if nl > 0:
        blocks.append(last / nl)
    K = np.hstack(blocks) if blocks else np.eye(dim)
    U, _, _ = np.linalg.svd(K)
    w = U[:, 0].copy()
    want = visible_faults(prob) if want is None else list(want)
    best = [float(np.linalg.norm(N @ H, 2)) if H.size else 0.0 for H in prob.Hf]
    rng = np.random.default_rng(seed)
    for attempt in range(30):  # noqa: B007 (reported after the loop)
        vh = w @ N
        gains = prob.fault_gains(vh)
        vss = float(np.linalg.norm(vh[-m:])) / max(float(np.linalg.norm(vh)), 1e-300)
        ok = all(g >= 1e-3 * b or not wnt for g, b, wnt in zip(gains, best, want))
        if ok and (vss > 1e-6 or nl <= 1e-12):
            break
        w = w + 0.3 * rng.standard_normal(dim) / np.sqrt(dim)
        w = w / np.linalg.norm(w)
    info["attempts"] = attempt + 1
    refined = maximin_parity_vector(prob, want)
    if refined is not None:
        vh = refined["w"] @ N
        vss = float(np.linalg.norm(vh[-m:])) / max(float(np.linalg.norm(vh)), 1e-300)
        current = min((g for g, wnt in zip(prob.fault_gains(w @ N), want) if wnt), default=0.0)
        if refined["min_gain"] > current and (vss > 1e-6 or nl <= 1e-12):
            w = refined["w"]
        info["maximin"] = {"min_gain": max(refined["min_gain"], current), "dual_bound": refined["dual_bound"],
                           "criterion": "max over unit v̂ of min over the seen faults of ‖v̂ Ĥ_f,i‖ / ‖v̂‖"}
    return w[None, :], info


def maximin_parity_vector(prob: ScaledParityProblem, want, iterations: int = 200) -> dict | None:
    """The parity vector of the (decoupled) parity space that maximises the smallest fault's gain.

    Criterion: max over v̂ = w N̂ of min_i ‖v̂ Ĥ_f,i‖ / ‖v̂‖ over the faults in ``want`` (scale-free gains of
    :meth:`ScaledParityProblem.fault_gains`; every vector of the space is exactly decoupled, so this picks the most
    fault-sensitive decoupled residual; Ding 2008 leaves v_s free in Secs. 5.6, 6.6):
    :func:`fdi_cli.numerics.maximin.maximin_quadratic` with M_i = N̂ Ĥ_i Ĥ_iᵀ N̂ᵀ and G = N̂ N̂ᵀ (dual bound included).

    Parameters
    ----------
    prob : ScaledParityProblem
    want : list of bool
        The faults whose smallest gain is maximised.
    iterations : int
        Multiplicative-weights steps.

    Returns
    -------
    dict or None
        ``w`` (combination weights), ``min_gain``, ``dual_bound``; None for fewer than one wanted fault or a
        one-dimensional space.
    """
    from fdi_cli.numerics.maximin import maximin_quadratic

    N = prob.basis
    Hs = [H for H, wnt in zip(prob.Hf, want) if wnt and H.size]
    if prob.dim < 2 or not Hs:
        return None
    return maximin_quadratic([(N @ H) @ (N @ H).T for H in Hs], N @ N.T, iterations)


def normalise_parity_vector(v: np.ndarray, how: str = "unit") -> float:
    """Scale factor c such that c·v is unit 2-norm (``unit``) or has largest |entry| = +1 (``max``,
    as printed in Ding 2008 Ex 5.3 and 6.7)."""
    if how == "max":
        k = int(np.argmax(np.abs(v)))
        return 1.0 / v[k] if v[k] != 0 else 1.0
    nv = float(np.linalg.norm(v))
    return 1.0 / nv if nv > 0 else 1.0


def do_from_scaled_vector(prob: ScaledParityProblem, A, B, C, D, vhat: np.ndarray, g: np.ndarray) -> DiagnosticObserver:
    """Theorem 5.7 / 5.12 (Alg. 5.1 Step 4) for a parity vector given in scaled coordinates.

    Same matrices as :func:`do_from_parity_vector` for v_s = unscale(v̂), but T is formed from the
    scaled powers Ĉ Â^k (t_i = α^{−i} t̂_i T_b⁻¹), so that stiff plants keep every digit.

    With a shift c ≠ 0 (discrete plants, :func:`parity_shift`) Thm 5.7 is applied to A − cI: the
    parity vector in z̃ = z − c is ṽ (same polynomial N(z)), g the companion column of the poles
    shifted by −c, and G = [G_o g] + cI. Then T A − G T = L C still holds (T(A − cI) − (G − cI)T = LC)
    and the residual transfer is the same as that of the companion form in z; only the realisation
    is better conditioned (no cancellation between powers of a nearly-identity A).
    """
    s, m = prob.s, prob.m
    g = np.asarray(g, dtype=float).reshape(s)
    if prob.shift:
        Aht, Cht, alpha, tt, outt = prob.shifted
        v_orig = prob.unscale(vhat)
        vt = shift_parity_vector(v_orig, -prob.shift, m)  # coefficients in z̃
        vb = vt.reshape(s + 1, m).copy()
        for i in range(s + 1):
            vb[i] = vb[i] * alpha ** i / outt
        Ah, Ch, t = Aht, Cht, tt
        blocks = vt.reshape(s + 1, m)
    else:
        Ah, Ch, alpha, t = prob.Ah, prob.Ch, prob.alpha, prob.t
        vb = np.asarray(vhat, dtype=float).reshape(s + 1, m)
        blocks = prob.unscale(vhat).reshape(s + 1, m)
    n = Ah.shape[0]
    CA = [Ch]
    for _ in range(s - 1):
        CA.append(CA[-1] @ Ah)
    That = np.zeros((s, n))
    for i in range(1, s + 1):
        for j in range(i, s + 1):
            That[i - 1] += vb[j] @ CA[j - i]
    T = np.array([That[i - 1] * alpha ** (-i) for i in range(1, s + 1)]) / t[None, :]
    L = -(blocks[:s] + np.outer(g, blocks[s]))
    H = T @ B - L @ D
    w = np.zeros((1, s))
    w[0, -1] = 1.0
    v = blocks[s][None, :]
    G = companion(g) + prob.shift * np.eye(s)
    return DiagnosticObserver(G=G, H=H, L=L, T=T, v=v, w=w, q=v @ D)


def scaled_luenberger_residual(prob: ScaledParityProblem, A, C, obs: DiagnosticObserver,
                               floor: float = 0.0) -> float:
    """‖TA − GT − LC‖ mapped to the scaled coordinates (row i · α^i, columns · T_b, / α) and taken
    relative to the largest of the three mapped terms (verified relative to the
    data scale), or to ``floor`` (the norm of the scaled parity vector: T and L may both vanish for
    static relations when m > n). Equals the plain relative residual for well-scaled plants."""
    s = obs.T.shape[0]
    alpha, t = (prob.shifted[2], prob.shifted[3]) if prob.shift else (prob.alpha, prob.t)
    rows = np.array([alpha ** i for i in range(1, s + 1)])[:, None]

    def mp(X):
        return rows * X * t[None, :] / alpha

    TA, GT, LC = obs.T @ A, obs.G @ obs.T, obs.L @ C
    den = max(np.linalg.norm(mp(TA)), np.linalg.norm(mp(GT)), np.linalg.norm(mp(LC)), floor, 1e-300)
    return float(np.linalg.norm(mp(TA - GT - LC)) / den)


def observer_system(obs: DiagnosticObserver, ts):
    """Implementation form of the DO from [u; y]: (G, [H L], −w, [−q v]) (Ding 2008, eqs. 5.36–5.37)."""
    from fdi_cli.numerics.statespace import SS

    return SS(obs.G, np.hstack([obs.H, obs.L]), -obs.w, np.hstack([-obs.q, obs.v]), ts)


def do_to_parity(L: np.ndarray, v: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Theorem 5.13 (DO → parity space): v_{s,s} = v, [v_{s,0}; …; v_{s,s−1}] = −L − g v.

    For a DO in the form (5.39) (companion G with last column g, w = [0 … 0 1]); the result lies in
    P_s. Inverse of :func:`do_from_parity_vector` (Ding 2008, Sec. 5.7.1)."""
    L = np.atleast_2d(np.asarray(L, dtype=float))
    v = np.asarray(v, dtype=float).reshape(1, -1)
    g = np.asarray(g, dtype=float).reshape(-1, 1)
    return np.vstack([-L - g @ v, v]).reshape(-1)


def parity_window_residual(v_s, Hu, y, u, s):
    """The parity relation r(k) = v_s (y_s(k) − H_u,s u_s(k)) on sampled data (Ding 2008, eq. 5.88);
    r(k) for k ≥ s (oldest sample first in the stacked window). y: (N, m), u: (N, k_u)."""
    y = np.atleast_2d(y)
    u = np.atleast_2d(u)
    N = y.shape[0]
    out = np.full(N, np.nan)
    for k in range(s, N):
        ys = y[k - s:k + 1].reshape(-1)
        us = u[k - s:k + 1].reshape(-1)
        out[k] = v_s @ (ys - Hu @ us)
    return out
