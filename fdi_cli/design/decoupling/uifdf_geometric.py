"""Unknown-input fault detection filters (Ding 2008, Ch. 6, Sec. 6.3–6.5.1).

Methods
-------
* ``uifdf-geometric`` — the geometric approach (Ding 2008, Sec. 6.4.2: Alg. 6.6, Lemma 6.3, Alg. 6.7,
  Thm 6.9, Cor. 6.2–6.5, Alg. 6.8). Alg. 6.6 (dual Wonham recursion) gives the
  supremal subspace S of rows t with

      t [A  E_d] ∈ S·[I 0] + R^{1×m}·[C  F_d],

  i.e. T₂ [A E_d] = A₂₂ T₂ [I 0] + K [C F_d] for an orthonormal basis T₂ of S. For F_d = 0 this is
  the supremal (Aᵀ, Cᵀ)-invariant subspace in ker E_dᵀ of Alg. 6.6 (and the minimum-norm K gives the
  book's L_max = T₂ᵀK, Ex 6.4); for F_d ≠ 0 it is the row-space form of the augmentation of Cor. 6.5.
  The d-free outputs are Y_a (y − D u) = C̄₂ T₂ x + …, Y_a C = C̄₂ T₂, Y_a F_d = 0 (the V₂ block of
  Lemma 6.3). The unobservable part of (A₂₂, C̄₂) — the invariant zeros of (A, E_d, C, F_d)
  (Thm 6.9) — is split off by an orthogonal staircase (Alg. 6.8 Step 3), leaving (A₂₂₁, C̄₂₁):

  - ``form: reduced`` (Alg. 6.8, eq. 6.42): z' = (A₂₂₁ − L₂₂₁C̄₂₁) z + (T₂₁B − K_t D) u + K_t y,
    r = V₂ (Y_a (y − D u) − C̄₂₁ z), K_t = K₂₁ + L₂₂₁ Y_a. Exists whenever the PUIDP does (Cor. 6.4).
  - ``form: full`` (Alg. 6.7, eqs. 6.33–6.37): the full-order FDF x̂' = (A − LC) x̂ + (B − LD) u + L y,
    r = V₂ Y_a (y − C x̂ − D u) with L = T₂₁ᵀ K_t + N Z (N ⟂ T₂₁; Z stabilises the complementary block,
    Lemma 6.3's Ā₁₁ − L₁₁C̄₁ together with the fixed invariant zeros). Needs the invariant zeros stable
    (Cor. 6.2/6.3/6.5).

  Decoupling is structural (orthonormal bases, SVD null spaces, no powers of A), so it stays at
  rounding level for high orders where the parity route (``uido``) loses digits.

* ``uido-gefang`` — Ge & Fang's unknown-input diagnostic observer with a Jordan-block G
  (Ding 2008, Sec. 6.5.1, Thm 6.10 / Alg. 6.9; see :mod:`fdi_cli.design.decoupling.uido_gefang`).
* ``uifdf-eigen`` (Alg. 6.5) and ``ui-freq`` (Alg. 6.3) are in :mod:`fdi_cli.design.decoupling.uifdf_eigen` and :mod:`fdi_cli.design.decoupling.ui_freq`; they reuse the decomposition here.

scipy is imported inside functions only.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import DECOUPLE_FIELD, decoupled_columns, decoupling_exists
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import expect_count, option_error
from fdi_cli.numerics.defaults import defaults, resolve
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Matrix, Num, Poles, Str

ALTERNATIVES = ["uido", "uido-minorder", "uido-gefang", "uio"]


# ---- shared geometric machinery ---------------------------------------------------------------

def _colnormalise(M: np.ndarray) -> np.ndarray:
    nc = np.linalg.norm(M, axis=0)
    return M / np.where(nc > 0, nc, 1.0)[None, :]


def _orth_rows(M: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis (rows) of the row space of M, singular values above the *absolute* ``tol``
    (M is a block of a matrix with orthonormal rows, so its singular values are at most 1)."""
    if M.size == 0:
        return np.zeros((0, M.shape[1]))
    _, sv, Vh = np.linalg.svd(M, full_matrices=False)
    return Vh[: int(np.sum(sv > tol))].copy()


def supremal_decoupled_rows(A, C, Ed, Fd, rtol: float | None = None):
    """Ding 2008, Alg. 6.6 (dual Wonham recursion), in row form and with F_d
    (Cor. 6.5): S₀ = R^{1×n}, S_{i+1} = {t : t[A E_d] = [σ 0] + k[C F_d], σ ∈ S_i}, until the dimension
    stops falling. Returns (T₂ with orthonormal rows spanning S*, the list of dimensions).

    Column scaling of the stacked matrix and row scaling of [C F_d] leave the t-projection of the left
    null space unchanged, so both are normalised before every rank decision."""
    rtol = resolve("rank_rtol", rtol)
    from fdi_cli.numerics.linalg import left_null_space

    n = A.shape[0]
    kd = Ed.shape[1]
    rn = np.linalg.norm(np.hstack([C, Fd]), axis=1)
    Cs = C / np.where(rn > 0, rn, 1.0)[:, None]
    Fs = Fd / np.where(rn > 0, rn, 1.0)[:, None]
    Cs, Fs = Cs[rn > 0], Fs[rn > 0]
    S = np.eye(n)
    dims = [n]
    for _ in range(n + 1):
        M = np.block([[A, Ed], [-Cs, -Fs], [-S, np.zeros((S.shape[0], kd))]])
        scale = np.linalg.norm(M[:, :n], axis=0).max(initial=0.0)
        Mh = M.copy()
        if scale > 0:
            Mh[:, :n] /= scale
        if kd:
            Mh[:, n:] = _colnormalise(Mh[:, n:])
        N = left_null_space(Mh, rtol)
        Snew = _orth_rows(N[:, :n], rtol) if N.shape[0] else np.zeros((0, n))
        dims.append(Snew.shape[0])
        done = Snew.shape[0] == S.shape[0]
        S = Snew
        if done or S.shape[0] == 0:
            break
    return S, dims


def decoupled_subsystem(A, C, Ed, Fd, T2, rtol: float | None = None):
    """The d-free subsystem on S* (Ding 2008, Lemma 6.3 / eq. 6.32):
    minimum-norm [A₂₂ K] with T₂[A E_d] = A₂₂T₂[I 0] + K[C F_d] (Alg. 6.6 last two solves), and the
    d-free output rows [Y_a, C̄₂] with Y_a C = C̄₂ T₂, Y_a F_d = 0 (orthonormal stacked rows)."""
    rtol = resolve("rank_rtol", rtol)
    from fdi_cli.numerics.linalg import left_null_space

    m = C.shape[0]
    n2, kd = T2.shape[0], Ed.shape[1]
    M = np.block([[T2, np.zeros((n2, kd))], [C, Fd]])
    rhs = T2 @ np.hstack([A, Ed])
    X = np.linalg.lstsq(M.T, rhs.T, rcond=None)[0].T
    A22, K = X[:, :n2], X[:, n2:]
    # d-free outputs: [a, b] [[C, F_d], [-T2, 0]] = 0
    rn = np.linalg.norm(np.hstack([C, Fd]), axis=1)
    rs = np.where(rn > 0, 1.0 / np.where(rn > 0, rn, 1.0), 1.0)
    Mo = np.block([[rs[:, None] * C, rs[:, None] * Fd], [-T2, np.zeros((n2, kd))]])
    N = left_null_space(_colnormalise(Mo), rtol)
    Ya, Cb = N[:, :m] * rs[None, :], N[:, m:]
    # drop rows with Y_a = 0 (they would need b T2 = 0, impossible for b != 0): none expected
    keep = np.linalg.norm(Ya, axis=1) > 1e-12 * max(np.linalg.norm(Ya), 1e-300)
    return A22, K, Ya[keep], Cb[keep]


def unobservable_split(A22, Cb, rtol: float | None = None):
    """Orthogonal staircase for the unobservable subspace N of (A₂₂, C̄₂) (Ding 2008, Alg. 6.8 Step 3,
    eq. 6.40): N₀ = ker C̄₂, N_{i+1} = {x ∈ N_i : A₂₂x ∈ N_i}. Returns (O, N): O orthonormal rows with
    O N = 0, so O A₂₂ = A₂₂₁ O and C̄₂ = C̄₂₁ O; the eigenvalues of Nᵀ A₂₂ N are the invariant zeros of
    (A, E_d, C, F_d) (Thm 6.9)."""
    rtol = resolve("rank_rtol", rtol)
    from fdi_cli.numerics.linalg import null_space

    n2 = A22.shape[0]
    if n2 == 0:
        return np.zeros((0, 0)), np.zeros((0, 0))
    if Cb.shape[0] == 0:
        Nb = np.eye(n2)
    else:
        Nb = null_space(Cb / max(np.linalg.norm(Cb, 2), 1e-300), rtol)
    an = max(np.linalg.norm(A22, 2), 1e-300)
    for _ in range(n2 + 1):
        if Nb.shape[1] == 0:
            break
        P = A22 @ Nb - Nb @ (Nb.T @ A22 @ Nb)
        Z = null_space(P / an, rtol)
        if Z.shape[1] == Nb.shape[1]:
            break
        Nb = Nb @ Z
    from fdi_cli.numerics.linalg import orth

    if Nb.shape[1]:
        Nb = orth(Nb)
        O = null_space(Nb.T).T
    else:
        O = np.eye(n2)
    return O, Nb


def _stabilising_riccati_gain(A, C, weights, dom: TimeDomain):
    """Filter-Riccati gain with weights (Q, R, S, decay) (S the cross term, None for none; decay the degree of
    stability of :func:`fdi_cli.design.observer_parity.fdf.riccati_gain`), solved on the norm-scaled
    pair (A/‖A‖, C/‖C‖) (continuous; discrete: C/‖C‖ only) with the weights scaled so that the solution P is that
    of (A, C, Q, R, S): the CT equation divided by sa is
    Â P + P Âᵀ + Q/sa − (P Ĉᵀ + S/sc)(sa R / sc²)⁻¹(Ĉ P + Sᵀ/sc) = 0. Only stability of A − LC is verified here
    (the decoupling is structural); None if no stabilising solution is found."""
    from fdi_cli.numerics.factorization import solve_filter_riccati

    k, q = A.shape[0], C.shape[0]
    sa = dom.time_scale(max(np.linalg.norm(A, 2), 1e-12))
    sc = max(np.linalg.norm(C, 2), 1e-300)
    # None: identity weights on the normalised pair (the complementary block of the full-order UIFDF)
    Q, R, S, decay = weights or (np.eye(k) * sa, np.eye(q) * (sc**2 / sa), None, 0.0)
    As = (1.0 + decay) * A if dom.discrete else A + decay * np.eye(k)  # as fdf.riccati_gain's decay
    Ah, Ch = As / sa, C / sc
    try:
        L = solve_filter_riccati(Ah, Ch, Q / sa, R * (sa / sc**2), None if S is None else S / sc, dom.discrete).L
    except NumericsError:  # no stabilising gain: the caller reports the failed condition
        return None
    L = L * sa / sc  # A_s − LC = sa (Â − L̂ Ĉ): stable with Â − L̂ Ĉ (verified by the solver)
    return L / (1.0 + decay) if dom.discrete else L


def block_weights(plant, T, K, Y) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The filter weights (Q_b, R_b, S_b) of a decoupled block ξ = T x with T A = A_b T + K C and outputs Y y = C_b ξ
    (+ Y v), from the plant's default weights (Q, R) (:func:`fdi_cli.design.observer_parity.fdf.default_filter_weights`):
    ξ' = A_b ξ + K (y − v) + T w, so Q_b = T Q Tᵀ + K R Kᵀ, R_b = Y R Yᵀ and the cross term S_b = −K R Yᵀ — the
    Kalman filter of the block (Ding 2008, Sec. 7.2, with correlated noise). Its gain is the same for every basis
    of the block and every choice of K (A_b → A_b + X C_b, K → K − X Y shifts the gain by X), so the plant in other
    coordinates (x = T' z) or with outputs in other units (y → S y) gets the same residual. The decay of the plant's
    default gain (fdf.default_decay) is passed on."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights

    Q, R, decay = default_filter_weights(plant)
    return T @ Q @ T.T + K @ R @ K.T, Y @ R @ Y.T, -K @ R @ Y.T, decay


def output_whitening(plant, Y) -> np.ndarray:
    """The default post-filter of the d-free output combinations Y y: (Y R Yᵀ)^{−1/2}, R of
    :func:`~fdi_cli.design.observer_parity.fdf.default_filter_weights` (the V_opt = (F_d F_dᵀ)^{−1/2} of the unified
    solution, Ding 2008, Sec. 7.10, Thm 7.16, with F_d F_dᵀ → R): unit-free, y → S y changes the residual only by
    an orthogonal factor."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights
    from fdi_cli.numerics.factorization import inv_sqrt_psd

    R = Y @ default_filter_weights(plant)[1] @ Y.T
    return inv_sqrt_psd((R + R.T) / 2, "the weight Y_a R Y_aᵀ of the d-free outputs")


def output_injection(A, C, poles, dom: TimeDomain, method: str, what: str, weights):
    """Gain L with eig(A − LC) = poles (:func:`~fdi_cli.numerics.placement.place_poles` on the transposes), or, when
    poles is None, the filter-Riccati gain with ``weights`` (Q, R, S, decay) (:func:`block_weights`; None: identity
    weights on the norm-scaled pair, for a block whose gain the residual does not see).
    Returns (L, how, pole error or None)."""
    from fdi_cli.design.common import pole_error

    k = A.shape[0]
    if k == 0:
        return np.zeros((0, C.shape[0])), "none", None
    if poles is None:
        if C.shape[0] == 0:
            if not dom.is_stable(np.linalg.eigvals(A)):
                raise MethodNotApplicable(method, f"the {what} has no output to inject and is unstable "
                                          f"(eigenvalues {np.round(np.linalg.eigvals(A), 6).tolist()})",
                                          ALTERNATIVES)
            return np.zeros((k, 0)), "none", None
        L = _stabilising_riccati_gain(A, C, weights, dom)
        if L is None:
            raise MethodNotApplicable(method, f"the {what} cannot be stabilised by output injection: it has "
                                      "unstable fixed modes (invariant zeros of (A, E_d, C, F_d))", ALTERNATIVES)
        return L, "riccati", None
    from fdi_cli.numerics.placement import place_poles

    poles = np.asarray(poles)
    if poles.size != k:
        raise MethodNotApplicable(method, f"the {what} has order {k}: give {k} poles, got {poles.size}")
    if C.shape[0] == 0:
        raise MethodNotApplicable(method, f"the {what} has no output to inject: its poles are fixed at "
                                  f"{np.round(np.linalg.eigvals(A), 6).tolist()}")
    import warnings

    try:
        with warnings.catch_warnings():  # KNV convergence notes: the result is verified below
            warnings.simplefilter("ignore", UserWarning)
            L = place_poles(A.T, C.T, poles).T
    except ValueError as exc:
        raise MethodNotApplicable(method, f"pole placement of the {what} failed ({exc}); fixed modes "
                                  "(invariant zeros) cannot be moved — omit the poles for a Riccati gain",
                                  ALTERNATIVES) from None
    return L, "placed", pole_error(poles, np.linalg.eigvals(A - L @ C))


def geometric_decomposition(plant, cols, rtol: float | None = None) -> dict:
    """Alg. 6.6 + Lemma 6.3 + Alg. 6.8 Step 3 on the plant's E_d/F_d columns ``cols``."""
    A, C = plant.A, plant.C
    Ed, Fd = plant.Ed[:, cols], plant.Fd[:, cols]
    T2, dims = supremal_decoupled_rows(A, C, Ed, Fd, rtol)
    A22, K, Ya, Cb = decoupled_subsystem(A, C, Ed, Fd, T2, rtol)
    O, Nu = unobservable_split(A22, Cb, rtol)
    zeros = np.linalg.eigvals(Nu.T @ A22 @ Nu) if Nu.shape[1] else np.zeros(0, complex)
    T21 = O @ T2
    return {"T2": T2, "dims": dims, "A22": A22, "K": K, "Ya": Ya, "Cb": Cb, "O": O, "zeros": zeros,
            "T21": T21, "A221": O @ A22 @ O.T, "K21": O @ K, "C21": Cb @ O.T, "Ed": Ed, "Fd": Fd}


# ---- uifdf-geometric ---------------------------------------------------------------------------

GEOMETRIC_OPTIONS = Map({
    "form": F(Str(enum=["full", "reduced"],
                  doc="full: full-order UIFDF (Alg. 6.7, eqs. 6.33-6.37); reduced: the d-free observable part "
                      "only (Alg. 6.8, eq. 6.42)"), default="full"),
    "poles": F(Poles("poles of the residual block A_221 - L_221 C_21 (as many as its order, reported as "
                     "residual_order); default: filter-Riccati gain")),
    "poles_complement": F(Poles("form full: poles of the complementary block (n - residual_order values); "
                                "default: filter-Riccati gain")),
    "V2": F(Matrix("post-filter V_2 (rows x number of d-free outputs) of r = V_2 (Y_a y - C_21 z); default: "
                   "(Y_a R Y_a^T)^(-1/2), R the default filter weight of the outputs (as fdf)")),
    "rank_tol": F(Num(exclusive_minimum=0, maximum=1e-2, doc="relative rank tolerance of the subspace "
                                                               "recursions (default 1e-9)")),
    **DECOUPLE_FIELD,
}, exclusive=[])


def _applies_geometric(plant) -> str | None:
    return decoupling_exists(plant)


def _fault_checks(plant, gen) -> dict:
    from fdi_cli.model.internal import relative_transfer

    return {f.name: relative_transfer(plant, gen, "f", [f.column]) for f in plant.additive_faults}


def _full_order_filter(plant, geo, Kt, V2, opts: dict, dom: TimeDomain, method: str):
    """Alg. 6.7 (eqs. 6.33–6.37): the full-order FDF with L = T₂₁ᵀ K_t + N Z, Z stabilising the complementary
    block N ⟂ T₂₁. Returns (generator, its matrices L, v, how Z was found, Z's pole error or None)."""
    from fdi_cli.numerics.linalg import null_space
    from fdi_cli.numerics.statespace import SS

    A, B, C, D, n = plant.A, plant.B, plant.C, plant.D, plant.n
    T21 = geo["T21"]
    N = null_space(T21) if T21.shape[0] else np.eye(n)
    Lp = T21.T @ Kt
    A11 = N.T @ (A - Lp @ C) @ N
    expect_count(opts, "poles_complement", A11.shape[0], "the order of the complementary block")
    # Z only places modes the residual does not see (r = V₂ Y_a (y − C x̂) depends on the residual block alone,
    # Alg. 6.7): its weights (None: identity on the normalised pair, fast modes) change no transfer matrix of r
    Z, how_c, perr_c = output_injection(A11, C @ N, opts.get("poles_complement"), dom, method,
                                        "complementary block", None)
    if not dom.is_stable(np.linalg.eigvals(A11 - Z @ C @ N)):
        raise MethodNotApplicable(method, "the complementary block of the full-order UIFDF cannot be "
                                  "stabilised (unstable invariant zeros of (A, E_d, C, F_d), Cor. 6.2); "
                                  "use form: reduced (Alg. 6.8, Cor. 6.4)", ALTERNATIVES)
    L = Lp + N @ Z
    v = V2 @ geo["Ya"]
    gen = SS(A - L @ C, np.hstack([B - L @ D, L]), -v @ C, np.hstack([-v @ D, v]), dom.ts)
    return gen, L, v, how_c, perr_c


def _structural_checks(plant, geo, gen, cols) -> dict:
    """The identities of Alg. 6.6 / Lemma 6.3 (relative): T₂[A E_d] = A₂₂T₂[I 0] + K[C F_d], Y_a C = C̄₂T₂,
    Y_a F_d = 0; and the composition of the generator with the plant."""
    from fdi_cli.model.internal import relative_transfer

    A, C = plant.A, plant.C
    T2, A22, K, Cb, Ya = geo["T2"], geo["A22"], geo["K"], geo["Cb"], geo["Ya"]
    Ed, Fd = geo["Ed"], geo["Fd"]
    checks = {}
    lhs = T2 @ np.hstack([A, Ed])
    rhs = A22 @ np.hstack([T2, np.zeros((T2.shape[0], Ed.shape[1]))]) + K @ np.hstack([C, Fd])
    den = max(np.linalg.norm(A) + np.linalg.norm(Ed), np.linalg.norm(K) * (np.linalg.norm(C) + np.linalg.norm(Fd)),
              1e-300)
    checks["invariance_residual"] = float(np.linalg.norm(lhs - rhs) / den)
    checks["output_residual"] = float(np.linalg.norm(Ya @ C - Cb @ T2) / max(np.linalg.norm(Ya) * np.linalg.norm(C),
                                                                              1e-300))
    checks["YaFd"] = float(np.linalg.norm(Ya @ Fd) / max(np.linalg.norm(Ya) * np.linalg.norm(Fd), 1e-300)) \
        if np.any(Fd) else 0.0
    checks["generator_eigenvalues"] = [[float(z.real), float(z.imag)] for z in gen.poles()]
    checks["known_input_decoupling"] = relative_transfer(plant, gen, "u")
    checks["Rd_relative"] = relative_transfer(plant, gen, "d", cols)
    checks["fault_relative_transfer"] = _fault_checks(plant, gen)
    return checks


def design_uifdf_geometric(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.6 + 6.7 (full order) / 6.8 (reduced order, eq. 6.42), Sec. 6.4.2."""
    from fdi_cli.numerics.statespace import SS

    method = "uifdf-geometric"
    cols = decoupled_columns(plant, opts, method, ["fdf", "do"])
    geo = geometric_decomposition(plant, cols, opts.get("rank_tol"))
    B, D, n, m = plant.B, plant.D, plant.n, plant.m
    dom = TimeDomain.of(plant.discrete, plant.ts)
    Ya, T21, A221, K21, C21 = geo["Ya"], geo["T21"], geo["A221"], geo["K21"], geo["C21"]
    q = Ya.shape[0]
    if q == 0:
        raise MethodNotApplicable(method, "no d-free output combination (Y_a C = C_2 T_2, Y_a F_d = 0) exists: "
                                  "rank C <= rank E_d (Thm 6.9)", ALTERNATIVES)
    nr = T21.shape[0]
    expect_count(opts, "poles", A221.shape[0], "the order of the residual block")
    L221, how_r, perr_r = output_injection(A221, C21, opts.get("poles"), dom, method, "residual block",
                                           block_weights(plant, T21, K21, Ya))
    Kt = K21 + L221 @ Ya
    Ar = A221 - L221 @ C21
    V2 = opts.get("V2") if opts.get("V2") is not None else output_whitening(plant, Ya)
    if V2.shape[1] != q:
        raise option_error(opts, "V2", f"expected {q} columns (the number of d-free outputs)")
    form = opts.get("form", "full")
    checks = {"form": form, "subspace_dims_alg_6_6": geo["dims"], "dim_S": int(geo["T2"].shape[0]),
              "residual_order": int(nr), "dfree_outputs": int(q),
              "invariant_zeros": [[float(z.real), float(z.imag)] for z in geo["zeros"]],
              "invariant_zeros_stable": dom.is_stable(geo["zeros"], zeros=True), "gain_residual_block": how_r}
    mats = {"T2": geo["T2"], "T21": T21, "A22": geo["A22"], "K": geo["K"], "Ya": Ya, "C2": geo["Cb"],
            "A221": A221, "C21": C21, "L221": L221, "V2": V2}
    if not np.any(geo["Fd"]):
        mats["L_max"] = geo["T2"].T @ geo["K"]  # Alg. 6.6 min-norm L_max (Ex 6.4)
    if form == "reduced":
        gen = SS(Ar, np.hstack([T21 @ B - Kt @ D, Kt]), -V2 @ C21, np.hstack([-V2 @ Ya @ D, V2 @ Ya]), dom.ts)
        perr = perr_r
    else:
        gen, L, v, how_c, perr_c = _full_order_filter(plant, geo, Kt, V2, opts, dom, method)
        mats.update({"L": L, "v": v, "L0": L - mats.get("L_max", np.zeros((n, m)))})
        checks["gain_complement"] = how_c
        perr = None if perr_r is None and perr_c is None else max(perr_r or 0.0, perr_c or 0.0)
        if perr_c is not None:
            checks["pole_relative_error_complement"] = perr_c
    if perr_r is not None:
        checks["pole_relative_error_residual_block"] = perr_r
    if perr is not None:
        checks["pole_relative_error"] = perr
    checks.update(_structural_checks(plant, geo, gen, cols))
    if not gen.is_stable():
        raise NumericsError(f"{method}: the generator is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    bad = max(checks["invariance_residual"], checks["output_residual"], checks["YaFd"])
    if (bad > defaults["equation_rtol"] or checks["Rd_relative"] > defaults["decoupling_rtol"]
            or checks["known_input_decoupling"] > defaults["known_input_rtol"]):
        raise NumericsError(f"{method}: the design does not verify (structure {bad:.2e}, R_d "
                            f"{checks['Rd_relative']:.2e}, R_u {checks['known_input_decoupling']:.2e})")
    names = tuple(f"r{i + 1}" for i in range(V2.shape[0]))
    notes = [f"dim S* = {checks['dim_S']} (Alg. 6.6 dims {geo['dims']}), residual dynamics of order {nr}, "
             f"{q} d-free output(s)"]
    warns = []
    if geo["zeros"].size:
        warns.append(f"(A, E_d, C, F_d) has invariant zeros {np.round(geo['zeros'], 6).tolist()}: fixed "
                     "unobservable modes of (A_22, C_2) (Thm 6.9), dropped from the residual block")
    return DesignResult(ResidualGenerator(gen, method, opts, names, mats), checks=checks, notes=notes,
                        warnings=warns)


METHODS = [
    Method(
        name="uifdf-geometric",
        section="Ding 2008, Sec. 6.4.2, Alg. 6.6 + 6.7 (full order) / 6.8 (reduced order, eq. 6.42); Cor. 6.5 "
                "for F_d != 0",
        summary="unknown-input fault detection filter by the geometric approach: supremal d-decoupled "
                "(A^T, C^T)-invariant subspace, orthonormal bases (robust for high-order plants)",
        options=GEOMETRIC_OPTIONS,
        conditions="k_d > 0 and the PUIDP is solvable (Thm 6.2 / Cor. 6.3, 6.5); form full also needs stable "
                   "invariant zeros of (A, E_d, C, F_d) (Cor. 6.2), form reduced does not (Cor. 6.4)",
        applies=_applies_geometric,
        design=design_uifdf_geometric,
        priority=4,
    ),
]
