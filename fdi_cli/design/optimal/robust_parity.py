"""Robust parity relations (Ding 2008, Sec. 7.3.2 and 7.5): optimal parity matrices/vectors,
choice of the parity order, and approximate decoupling by truncating H_{d,s}.

Common core: Q_base,s an orthonormal row basis of the parity space
(Q H_{o,s} = 0), H̄_{d,s} = Q H_{d,s}, H̄_{f,s} = Q H_{f,s}, SVD H̄_{d,s} = U [S 0] Vᵀ (assumption
rank H̄_{d,s} = α: perfect decoupling unsolvable). ``parity-opt`` returns V̄_s = S⁻¹Uᵀ (Thms 7.1,
7.3, 7.4: optimal for every σ_i(V̄H̄_f)/‖V̄H̄_d‖₂ at once), normalised by ‖S⁻¹Uᵀ‖ for the difference
index (Thm 7.5, Def. 7.1), or the optimal parity *vectors* of §7.5.5 in a corrected reading
((7.149)–(7.151) are garbled; (7.150) uses MMᵀ, not MᵀM; (7.123) has H̄_f).

Parity relations are realised as dead-beat (or given-pole) diagnostic observers (Thm 5.12), one per
row, so the generator is one discrete state space; continuous plants are ZOH-discretised with ts.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, stack_outputs
from fdi_cli.spec.schema import AnyOf, Bool, F, Map, Num, Poles, Str

ORDER = F(AnyOf(Num(integer=True, minimum=1), Str(enum=["auto", "min"]),
                expected="a whole number s >= 1, 'auto' or 'min'",
                doc="parity order s: a number, 'auto' (= sigma_max) or 'min' (sigma_min)"), default="auto")
POLES = F(Poles("poles of each observer realisation (s values); dead-beat (all 0) if omitted"))


# ---------------------------------------------------------------------------------------------
# shared parity machinery (on plant.sampled(method): the discrete, or ZOH-sampled, plant)
# ---------------------------------------------------------------------------------------------
def parity_data(plant_d, s: int, method: str) -> dict:
    """Q_base,s (orthonormal rows), H_{o,s}, H_{d,s}, H_{f,s}, H̄_{d,s}, H̄_{f,s} and α."""
    from fdi_cli.numerics.parity import markov_toeplitz, observability_matrix, parity_space

    A, C = plant_d.A, plant_d.C
    Vsc, info = parity_space(A, C, s)
    alpha = Vsc.shape[0]
    if alpha == 0:
        raise MethodNotApplicable(method, f"the parity space of order s = {s} is empty (m(s+1) = rank H_o,s)")
    Ho = observability_matrix(A, C, s)
    U, sv, _ = np.linalg.svd(Ho)
    Q = U[:, Ho.shape[0] - alpha:].T  # orthonormal left null space, dimension from the scaled rank decision
    res = np.linalg.norm(Q @ Ho) / max(np.linalg.norm(Ho), 1e-300)
    if res > 1e-8:  # badly scaled (stiff) data: orthonormalise the scaled-and-mapped basis instead
        Q = np.linalg.qr(Vsc.T)[0].T
        res = np.linalg.norm(Q @ Ho) / max(np.linalg.norm(Ho), 1e-300)
        if res > 1e-8:
            raise NumericsError(f"{method}: parity basis does not verify (‖Q H_o,s‖/‖H_o,s‖ = {res:.2e})")
    Hd = markov_toeplitz(A, plant_d.Ed, C, plant_d.Fd, s)
    Hf = markov_toeplitz(A, plant_d.Ef, C, plant_d.Ff, s)
    return {"s": s, "Q": Q, "Ho": Ho, "Hd": Hd, "Hf": Hf, "Hd_bar": Q @ Hd, "Hf_bar": Q @ Hf, "alpha": alpha,
            "basis_residual": float(res)}


def choose_order(plant_d, order, method: str) -> int:
    from fdi_cli.design.observer_parity.parity import parity_order

    try:
        s, _ = parity_order(plant_d, order)
    except MethodNotApplicable as exc:
        raise MethodNotApplicable(method, exc.condition) from None
    return s


def decoupling_defect(data: dict) -> str | None:
    """PUIDP test: rank H̄_{d,s} < α means a perfectly decoupled residual exists."""
    from fdi_cli.numerics.linalg import rank_info

    Hb = data["Hd_bar"]
    if Hb.shape[1] == 0:
        return "the plant has no unknown inputs d (use parity)"
    sc = np.linalg.norm(Hb, axis=0)
    Hn = Hb[:, sc > 0] / sc[sc > 0] if np.any(sc > 0) else Hb[:, :0]
    r = rank_info(Hn, defaults["rank_rtol"]).rank if Hn.size else 0
    if r < data["alpha"]:
        return (f"rank H̄_d,s = {r} < α = dim P_s = {data['alpha']} at s = {data['s']}: perfect unknown-input "
                "decoupling is solvable — use an exact-decoupling method of Ch. 6 (e.g. uido, ui-parity)")
    return None


def realise_rows(plant_d, Vs: np.ndarray, s: int, poles, method: str) -> tuple[SS, dict]:
    """One diagnostic observer per parity row (Thm 5.12), stacked; verified (Luenberger equations)."""
    from fdi_cli.design.observer_parity.observer_forms import (
        companion_last_column,
        do_from_parity_vector,
        luenberger_residuals,
    )

    A, B, C, D = plant_d.A, plant_d.B, plant_d.C, plant_d.D
    if poles is not None:
        if poles.size != s:
            raise MethodNotApplicable(method, f"option poles needs s = {s} values, got {poles.size}")
        g = companion_last_column(poles)
    else:
        g = np.zeros(s)
    systems, worst = [], {"luenberger_TA_GT_LC": 0.0, "output_vC_wT": 0.0}
    for v in np.atleast_2d(Vs):
        obs = do_from_parity_vector(A, B, C, D, v, g)
        for key, val in luenberger_residuals(A, C, obs).items():
            worst[key] = max(worst[key], val)
        systems.append(SS(obs.G, np.hstack([obs.H, obs.L]), -obs.w, np.hstack([-obs.q, obs.v]), plant_d.ts))
    if max(worst.values()) > 1e-8:
        raise NumericsError(f"{method}: diagnostic-observer realisation does not verify: {worst}")
    return stack_outputs(*systems), worst


def mnorm(M: np.ndarray, norm: str) -> float:
    return float(np.linalg.norm(M, {"1": 1, "2": 2, "inf": np.inf}[norm])) if M.size else 0.0


def _decomp(data):
    U, S, _ = np.linalg.svd(data["Hd_bar"], full_matrices=False)
    Vbar = (U / S[None, :]).T  # S⁻¹ Uᵀ
    return U, S, Vbar, Vbar @ data["Hf_bar"]


# ---------------------------------------------------------------------------------------------
# parity-opt
# ---------------------------------------------------------------------------------------------
OPT_OPTIONS = Map({
    "order": ORDER,
    "form": F(Str("parity matrix (all rows of S⁻¹Uᵀ) or one optimal parity vector", enum=["matrix", "vector"]),
              default="matrix"),
    "norm": F(Str("matrix norm of the indices (Thm 7.1 / §7.5.5)", enum=["1", "2", "inf"]), default="2"),
    "index": F(Str("performance index", enum=["ratio_plus", "ratio_minus", "sigma_i", "difference"]),
               default="ratio_plus"),
    "alpha_f": F(Num("weight α_f of the difference index (7.137)", exclusive_minimum=0), default=1.0),
    "alpha_d": F(Num("weight α_d of the difference index (7.137)", exclusive_minimum=0), default=1.0),
    "normalize": F(Bool("nominal solution S⁻¹Uᵀ/‖S⁻¹Uᵀ‖ (Def. 7.1); always on for index=difference"),
                   default=False),
    "poles": POLES,
})


def design_parity_opt(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thms 7.1–7.5, Alg. 7.4 and §7.5.5 (vector forms in the corrected reading of
    (7.149)–(7.151)); realised by Thm 5.12."""
    pd = plant.sampled("parity-opt")
    s = choose_order(pd, opts.get("order", "auto"), "parity-opt")
    data = parity_data(pd, s, "parity-opt")
    bad = decoupling_defect(data)
    if bad:
        raise MethodNotApplicable("parity-opt", bad)
    U, S, Vbar, M = _decomp(data)
    norm, index, form = opts.get("norm", "2"), opts.get("index", "ratio_plus"), opts.get("form", "matrix")
    af, ad = float(opts.get("alpha_f", 1.0)), float(opts.get("alpha_d", 1.0))
    nV = mnorm(Vbar, norm)
    sig = np.linalg.svd(M, compute_uv=False)
    checks = {"order_s": s, "parity_space_dim": data["alpha"], "basis_residual": data["basis_residual"],
              "singular_values_Hd_bar": S.tolist(), "sigma_i_M": sig.tolist(), "norm": norm, "index": index,
              "form": form}
    notes = []
    if form == "matrix":
        Vb = Vbar
        checks["whitening_error"] = float(np.linalg.norm(Vbar @ data["Hd_bar"] @ data["Hd_bar"].T @ Vbar.T
                                                         - np.eye(data["alpha"])))
        checks["claimed_J_plus"] = mnorm(M, norm)  # (7.121)-(7.123)
        checks["claimed_J_minus"] = float(sig[-1]) if sig.size else 0.0  # (7.131)
        checks["claimed_J_difference"] = (af * mnorm(M, norm) - ad) / nV  # (7.139)
    else:
        if norm == "2":
            w, Vec = np.linalg.eigh(M @ M.T)
            if index == "ratio_minus":
                nz = np.nonzero(w > 1e-12 * max(w[-1], 1e-300))[0]
                j = int(nz[0]) if nz.size else 0
            else:
                j = int(np.argmax(w))
            vbar = Vec[:, j][None, :]
        elif norm == "1":  # matrix 1-norm of a row vector = max |entry|: sign vector of the max-abs-sum column
            jstar = int(np.argmax(np.abs(M).sum(axis=0)))
            vbar = np.sign(M[:, jstar])[None, :]
            vbar[vbar == 0] = 1.0
        else:  # inf: row vector norm = abs sum: unit vector of the max-abs-sum row
            vbar = np.zeros((1, M.shape[0]))
            vbar[0, int(np.argmax(np.abs(M).sum(axis=1)))] = 1.0
        Vb = vbar @ Vbar
        rf = mnorm(vbar @ M, norm)
        rd = mnorm(vbar @ Vbar @ data["Hd_bar"], norm)
        checks["claimed_J_plus"] = mnorm(M, norm) if norm != "2" or index != "ratio_minus" else float(sig[-1])
        checks["achieved_matrix_ratio"] = rf / rd if rd > 0 else np.inf
        if norm != "2":
            notes.append("for the 1-/∞-norms the substitution ‖V̄H̄_d‖ = ‖Ṽ‖ of Thm 7.1 is exact only for the "
                         "2-norm; 'achieved_matrix_ratio' is the value of the chosen vector")
        checks["claimed_J_squared"] = float(checks["claimed_J_plus"] ** 2) if norm == "2" else None  # (7.126)
    if opts.get("normalize") or index == "difference":
        Vb = Vb / mnorm(Vb, norm)
        notes.append("nominal solution: V̄_s normalised to unit norm (Ding 2008, Def. 7.1)")
    Vs = Vb @ data["Q"]
    gen, worst = realise_rows(pd, Vs, s, opts.get("poles"), "parity-opt")
    checks.update(worst)
    names = tuple(f"r{i + 1}" for i in range(Vs.shape[0]))
    mats = {"parity_vectors": Vs, "Vbar": Vb, "Q_base": data["Q"], "U": U, "S": S}
    return DesignResult(ResidualGenerator(gen, "parity-opt", opts, names, mats), checks=checks, notes=notes)


# ---------------------------------------------------------------------------------------------
# parity-order-select
# ---------------------------------------------------------------------------------------------
def optimal_parity_vector(data) -> tuple[float, np.ndarray]:
    """J_s,opt = λ_max of the pencil (H̄_f H̄_fᵀ, H̄_d H̄_dᵀ) (Thm 7.2, (7.130)) and its vector v_s.

    Raises NumericsError when H̄_d H̄_dᵀ is not numerically positive definite (its Cholesky factor fails)."""
    from scipy.linalg import eigh

    Hd, Hf = data["Hd_bar"], data["Hf_bar"]
    Md, Mf = Hd @ Hd.T, Hf @ Hf.T
    try:
        w, Vec = eigh((Mf + Mf.T) / 2, (Md + Md.T) / 2)
    except np.linalg.LinAlgError as exc:
        raise NumericsError(f"parity-order-select: H̄_d H̄_dᵀ is not numerically positive definite ({exc}); the "
                            "pencil of Thm 7.2 has no finite λ_max — some parity direction sees no disturbance "
                            "(an exact-decoupling method of Ch. 6 applies) or the data are badly scaled") from None
    return float(w[-1]), Vec[:, -1] @ data["Q"]


SELECT_OPTIONS = Map({
    "s_start": F(Num("first parity order tried (>= sigma_min)", integer=True, minimum=1)),
    "s_max": F(Num("largest parity order tried", integer=True, minimum=1), default=50),
    "tol": F(Num("stop when the relative gain (J_s − J_{s−1})/J_s <= tol", exclusive_minimum=0), default=1e-3),
    "poles": POLES,
})


def design_parity_order_select(plant, opts: dict) -> DesignResult:
    """Ding 2008, Thm 7.6 / Alg. 7.5: increase s until the optimal (squared) ratio J_s,opt of
    Thm 7.2 stops improving; design the optimal parity vector at that s (realised by Thm 5.12)."""
    from fdi_cli.numerics.parity import observability_indices

    pd = plant.sampled("parity-order-select")
    smin, _, _ = observability_indices(pd.A, pd.C)
    s = int(opts.get("s_start") or max(smin, 1))
    smax = int(opts.get("s_max", 50))
    tol = float(opts.get("tol", 1e-3))
    table, prev, chosen, warnings = {}, None, None, []
    while s <= smax:
        try:
            data = parity_data(pd, s, "parity-order-select")
        except MethodNotApplicable:
            s += 1
            continue
        bad = decoupling_defect(data)
        if bad:
            raise MethodNotApplicable("parity-order-select", bad)
        J, v = optimal_parity_vector(data)
        table[s] = J
        if prev is not None:
            if J < prev[0] * (1 - 1e-9):
                warnings.append(f"J_s decreased from s = {s - 1} to s = {s} ({prev[0]:.6g} → {J:.6g}); Thm 7.6 says "
                                "it increases — numerical trouble (ill-conditioned H_o,s?)")
            if J - prev[0] <= tol * J:
                chosen = (s, J, v, data)
                break
        prev = (J, v, data)
        s += 1
    if chosen is None:
        if prev is None:
            raise MethodNotApplicable("parity-order-select", f"no parity space of order <= s_max = {smax}")
        sl = max(table)
        chosen = (sl, table[sl], prev[1], prev[2])
        warnings.append(f"parity-order-select: no convergence to tol = {tol:g} up to s_max = {smax}; using s = {sl}")
    s, J, v, data = chosen
    gen, worst = realise_rows(pd, v[None, :], s, opts.get("poles"), "parity-order-select")
    checks = {"order_s": s, "J_table": {int(k): float(x) for k, x in table.items()}, "claimed_J_squared": J,
              "claimed_J_ratio_2": float(np.sqrt(J)), **worst}
    rg = ResidualGenerator(gen, "parity-order-select", opts, ("r1",), {"parity_vectors": v[None, :]})
    return DesignResult(rg, checks=checks, warnings=warnings,
                        notes=["J_s,opt is the squared ratio ‖v H_f‖²/‖v H_d‖² (Thm 7.2); its s → ∞ limit is the "
                               "H2/H2 optimum (Thm 7.8, method h2h2)"])


# ---------------------------------------------------------------------------------------------
# ud-approx-parity (Alg 7.3)
# ---------------------------------------------------------------------------------------------
APPROX_OPTIONS = Map({
    "order": ORDER,
    "rank": F(Num("rank of the approximation Ĥ_d,s (default α − 1)", integer=True, minimum=0)),
    "poles": POLES,
})


def design_ud_approx_parity(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 7.3: truncate the SVD of H_{d,s} to rank α − 1, decouple the approximation
    (w Q Ĥ_{d,s} = 0) and use v_s = w Q. Errors use the corrected Frobenius formula."""
    pd = plant.sampled("ud-approx-parity")
    s = choose_order(pd, opts.get("order", "auto"), "ud-approx-parity")
    data = parity_data(pd, s, "ud-approx-parity")
    bad = decoupling_defect(data)
    if bad:
        raise MethodNotApplicable("ud-approx-parity", bad)
    alpha = data["alpha"]
    k = int(opts["rank"]) if opts.get("rank") is not None else alpha - 1
    if k >= alpha:
        raise MethodNotApplicable("ud-approx-parity", f"rank {k} must be below α = {alpha} for a decoupling vector")
    U, sv, Vt = np.linalg.svd(data["Hd"], full_matrices=False)
    Hhat = (U[:, :k] * sv[:k]) @ Vt[:k]
    Ub, sb, _ = np.linalg.svd(data["Q"] @ Hhat)
    w = Ub[:, -1][None, :]
    v = w @ data["Q"]
    dec = float(np.linalg.norm(w @ data["Q"] @ Hhat) / max(np.linalg.norm(Hhat), 1e-300))
    if dec > 1e-9:
        raise NumericsError(f"ud-approx-parity: w Q Ĥ_d,s ≠ 0 (relative {dec:.2e})")
    err2 = float(sv[k]) if sv.size > k else 0.0
    errF = float(np.sqrt(np.sum(sv[k:] ** 2)))
    gen, worst = realise_rows(pd, v, s, opts.get("poles"), "ud-approx-parity")
    checks = {"order_s": s, "parity_space_dim": alpha, "approx_rank": k, "approx_error_2": err2,
              "approx_error_fro": errF, "decoupling_of_approximation": dec,
              "claimed_bound_vHd_2": err2, "vHd_2": float(np.linalg.norm(v @ data["Hd"], 2)), **worst}
    rg = ResidualGenerator(gen, "ud-approx-parity", opts, ("r1",), {"parity_vectors": v, "Hd_hat": Hhat})
    return DesignResult(rg, checks=checks, notes=["approximate decoupling is a baseline: the optimisation methods "
                                                  "(parity-opt) are never worse (Ding 2008, Sec. 7.3.3, Claim)"])


def _applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    if plant.kd == 0:
        return "the plant has no unknown inputs d (use parity)"
    if plant.kf == 0:
        return "the plant has no additive faults"
    if not plant.can_be_sampled:
        return "a continuous plant needs plant.ts (sampling time) for the parity relation"
    try:
        pd = plant.sampled("parity-opt")
        s = choose_order(pd, "auto", "parity-opt")
        return decoupling_defect(parity_data(pd, s, "parity-opt"))
    except (MethodNotApplicable, NumericsError) as exc:
        return getattr(exc, "condition", str(exc))


def _order_select_applies(plant) -> str | None:
    """parity-order-select raises s until J_s converges and refuses at the first s with rank H̄_d,s < α: besides
    the test at the automatic order (:func:`_applies`), perfect decoupling must be unsolvable at every order
    (Ding 2008, Thm 6.2)."""
    from fdi_cli.design.common import decoupling_exists

    why = _applies(plant)
    if why is None and decoupling_exists(plant) is None:
        return ("perfect unknown-input decoupling is solvable at some parity order (Ding 2008, Thm 6.2), where the "
                "order search stops — use an exact-decoupling method of Ch. 6 (e.g. uido, ui-parity)")
    return why


COND = "plant.ts for continuous plants; k_d > 0; rank H̄_d,s = α (perfect decoupling unsolvable)"
METHODS = [
    Method("parity-opt", "Ding 2008, Sec. 7.5, Thms 7.1–7.5, Alg. 7.4",
           "optimal parity matrix/vector S⁻¹Uᵀ for the S/R, S−/R, σ_i/R and difference indices",
           OPT_OPTIONS, COND, _applies, design_parity_opt, priority=6, aliases=("parity_opt",)),
    Method("parity-order-select", "Ding 2008, Sec. 7.5, Thm 7.6, Alg. 7.5",
           "optimal parity vector with the parity order s increased until J_s,opt converges",
           SELECT_OPTIONS, COND + " at every order s", _order_select_applies, design_parity_order_select, priority=5, aliases=("parity_order_select",)),
    Method("ud-approx-parity", "Ding 2008, Sec. 7.3.2, Alg. 7.3",
           "approximate decoupling: parity vector decoupling the rank-(α−1) SVD truncation of H_d,s",
           APPROX_OPTIONS, COND, _applies, design_ud_approx_parity, priority=2, aliases=("ud_approx_parity",)),
]
