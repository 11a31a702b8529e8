"""Unknown-input fault detection filter by eigenstructure assignment (Ding 2008, Sec. 6.4.1:
Lemmas 6.1–6.2, Thms 6.5–6.8, Cor. 6.1, Alg. 6.5).

Method ``uifdf-eigen``
----------------------
The FDF x̂' = (A − LC) x̂ + (B − LD) u + L y, r = v (y − C x̂ − D u) decouples d iff the d-controllable
modes of (A − LC, E_d − LF_d) are unobservable through vC (Thm 6.8 / Cor. 6.1; eq. 6.29). Alg. 6.5
builds L from n left eigenvectors α_i and parameter rows p_i with α_i L = p_i, so that
α_i (A − LC) = λ_i α_i:

* Steps 1–3 (decoupled rows): left null vectors [γ_i θ_i] of the Rosenbrock pencil
  [A − λ_i I, E_d; C, F_d] give α_i = γ_i, p_i = −θ_i with α_i (E_d − L F_d) = 0. For m > rank G_yd such vectors exist at freely chosen λ_i; they all lie in
  the supremal d-decoupled row space S* of Alg. 6.6 (reused from :mod:`fdi_cli.design.decoupling.uifdf_geometric`). They are
  computed in the S* coordinates T₂[A E_d] = A₂₂T₂[I 0] + K[C F_d], Y_a C = C̄₂T₂, Y_a F_d = 0:
  [ξ η][A₂₂ − λI; C̄₂] = 0 gives γ = ξT₂, θ = −ξK + ηY_a (an exact left null vector of the pencil).
  On the observable part (A₂₂₁, C̄₂₁) the λ_i are free (option ``poles``; ξ = −η C̄₂₁(A₂₂₁ − λI)⁻¹O with
  a seeded random η, the book's step-4 formula on the reduced pair); the remaining λ_i are the invariant
  zeros of (A, E_d, C, F_d) (step 1, fixed, Thm 6.9), with ξ from the left eigenvectors of the
  unobservable block.
* Step 4 (free rows): α_i = p_i C (A − λ_i I)⁻¹ for the n − dim S* poles ``poles_complement`` and seeded
  random p_i (the rank of [α] is checked: rank [α] = n).
* Step 5: L = [α]⁻¹[p] (complex conjugate pairs enter as real and imaginary parts).
* Step 7: v C ∈ span{α_i : decoupled} and v F_d = 0, i.e. v = V₂ Y_a (the d-free output combinations).

F_d ≠ 0 is handled as in Cor. 6.5 (the same derivation with E_d − LF_d). Needs stable invariant zeros
of (A, E_d, C, F_d) (Cor. 6.2/6.3): they are eigenvalues of A − LC. scipy is imported inside
functions only.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import DECOUPLE_FIELD, decoupled_columns, decoupling_exists
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Matrix, Num, Poles

METHOD = "uifdf-eigen"
ALTERNATIVES = ["uifdf-geometric", "uido", "uido-minorder"]

OPTIONS = Map({
    "poles": F(Poles("eigenvalues assigned to the decoupled (residual) part: as many as the order of the "
                     "observable part of the d-free subsystem (reported as residual_order); default: distinct "
                     "real poles")),
    "poles_complement": F(Poles("eigenvalues of the free rows (Alg. 6.5 step 4): n - dim S* values; default: "
                                "distinct real poles")),
    "V2": F(Matrix("post-filter V_2 (rows x number of d-free outputs) of v = V_2 Y_a; identity if omitted")),
    "rank_tol": F(Num(exclusive_minimum=0, maximum=1e-2, doc="relative rank tolerance of the subspace "
                                                               "recursions (default 1e-9)")),
    **DECOUPLE_FIELD,
}, exclusive=[])



def _pairs(poles, what):
    """One representative per real pole / conjugate pair (Im > 0)."""
    poles = np.asarray(poles, complex)
    out, used = [], np.zeros(poles.size, bool)
    for i, z in enumerate(poles):
        if used[i]:
            continue
        used[i] = True
        if abs(z.imag) <= 1e-12 * max(abs(z), 1.0):
            out.append(complex(z.real, 0.0))
            continue
        j = [k for k in range(poles.size) if not used[k] and abs(poles[k] - np.conj(z)) <= 1e-9 * max(abs(z), 1)]
        if not j:
            raise MethodNotApplicable(METHOD, f"the {what} poles must come in conjugate pairs ({z} has none)")
        used[j[0]] = True
        out.append(complex(z.real, abs(z.imag)))
    return out


def _append(rows, prows, alpha, p, lam):
    s = np.linalg.norm(alpha)
    alpha, p = alpha / s, p / s
    if lam.imag == 0:
        rows.append(alpha.real)
        prows.append(p.real)
    else:
        rows += [alpha.real, alpha.imag]
        prows += [p.real, p.imag]


def default_poles(k_res, k_cmp, alpha, discrete, avoid):
    """Distinct real defaults: −α·[1 … 3] (continuous) / [0.05 … 0.7] (discrete), residual block first,
    shifted slightly away from ``avoid`` (invariant zeros, eig A, eig A_221: A − λI must be invertible)."""
    k = k_res + k_cmp
    if k == 0:
        return np.zeros(0), np.zeros(0)
    # the documented default grid of each domain (not a stability decision: the values are stable by construction)
    grid = np.linspace(0.05, 0.7, k) if discrete else -alpha * np.linspace(1.0, 3.0, k)
    step = (0.65 if discrete else 2 * alpha) / max(k, 1) / 3
    for i, g in enumerate(grid):
        while np.any(np.abs(np.asarray(avoid) - g) < 0.5 * step):
            g = g + 0.37 * step * (-1 if discrete else 1) * (-1) ** i
        grid[i] = g
    return grid[:k_res], grid[k_res:]


def eigenstructure_gain(A, C, geo, poles_res, poles_cmp, seed: int = 0):
    """Ding 2008, Alg. 6.5 Steps 1–6 on the decomposition ``geo`` of :func:`uifdf.geometric_decomposition`.
    Returns (L, [α], [p], number of decoupled rows)."""
    from fdi_cli.numerics.linalg import null_space

    rng = np.random.default_rng(seed)
    n, m = A.shape[0], C.shape[0]
    T2, A22, K, Ya, O = geo["T2"], geo["A22"], geo["K"], geo["Ya"], geo["O"]
    A221, C21 = geo["A221"], geo["C21"]
    nr, q = A221.shape[0], Ya.shape[0]
    rows, prows = [], []
    # Steps 1-3, free part of S*: [ξ η][A22 - λI; C2] = 0 with ξ = ζ O
    for lam in _pairs(poles_res, "residual block"):
        M = A221 - lam * np.eye(nr)
        if np.linalg.cond(M) > 1e12:
            raise MethodNotApplicable(METHOD, f"pole {lam} is an eigenvalue of the d-free block A_221 (Alg. 6.5 "
                                      "needs A_221 - λI invertible); choose other poles", ALTERNATIVES)
        eta = rng.standard_normal(q)
        zeta = -np.linalg.solve(M.T, (eta @ C21).T).T
        xi = zeta @ O
        _append(rows, prows, xi @ T2, xi @ K - eta @ Ya, lam)
    # Steps 1-3, invariant zeros: left eigenvectors b of the unobservable block A_z = Nᵀ A22 N
    if O.shape[0] < A22.shape[0]:
        N = null_space(O) if O.shape[0] else np.eye(A22.shape[0])
        Az, Ac = N.T @ A22 @ N, N.T @ A22 @ O.T
        z, W = np.linalg.eig(Az)
        Bl = np.linalg.inv(W)  # rows: left eigenvectors
        for i in range(z.size):
            if z[i].imag < 0:
                continue
            b = Bl[i]
            Mz = np.vstack([A221 - z[i] * np.eye(nr), C21])
            x = np.linalg.lstsq(Mz.T.astype(complex), -(b @ Ac), rcond=None)[0] if nr else np.zeros(q, complex)
            a, eta = x[:nr], x[nr:]
            xi = (a @ O if nr else 0) + b @ N.T
            lam = complex(z[i].real, 0.0) if abs(z[i].imag) <= 1e-12 * max(abs(z[i]), 1) else z[i]
            _append(rows, prows, xi @ T2, xi @ K - eta @ Ya, lam)
    n_dec = len(rows)
    # Step 4: free rows α = p C (A − λI)⁻¹
    for lam in _pairs(poles_cmp, "complement"):
        M = A - lam * np.eye(n)
        if np.linalg.cond(M) > 1e12:
            raise MethodNotApplicable(METHOD, f"pole {lam} is an eigenvalue of A (Alg. 6.5 step 4 needs A - λI "
                                      "invertible); choose other poles_complement", ALTERNATIVES)
        p = rng.standard_normal(m).astype(complex)
        alpha = np.linalg.solve(M.T, (p @ C).T).T
        _append(rows, prows, alpha, p, lam)
    Al, P = np.array(rows).reshape(-1, n), np.array(prows).reshape(-1, m)
    if Al.shape[0] != n:  # pragma: no cover - counts are checked by the caller
        raise NumericsError(f"{METHOD}: {Al.shape[0]} eigen-rows for n = {n}")
    sv = np.linalg.svd(Al, compute_uv=False)
    if n and sv[-1] <= 1e-12 * sv[0]:
        raise MethodNotApplicable(METHOD, f"Alg. 6.5 step 4 fails: rank[α_1; …; α_n] < n (σ_min/σ_max = "
                                  f"{sv[-1] / sv[0]:.1e}); (C, A) may have unobservable modes, or choose other "
                                  "poles", ALTERNATIVES)
    L = np.linalg.solve(Al, P)  # Step 5
    return L, Al, P, n_dec


def _applies(plant) -> str | None:
    return decoupling_exists(plant)


def _assigned_poles(plant, geo, opts: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The eigenvalues of A − LC (Alg. 6.5 Steps 1 and 4): the ``poles`` of the observable d-free block, the
    ``poles_complement`` of the free rows (defaults: distinct real poles) and the fixed invariant zeros; all
    distinct (Lemma 6.2). Returns (residual poles, complement poles, all of them)."""
    from fdi_cli.numerics.parity import time_scale

    A, n = plant.A, plant.n
    zeros, nr, n2 = geo["zeros"], geo["A221"].shape[0], geo["T2"].shape[0]
    alpha = time_scale(A)[0] if n else 1.0
    avoid = np.concatenate([zeros, np.linalg.eigvals(A) if n else [], np.linalg.eigvals(geo["A221"]) if nr else []])
    d_res, d_cmp = default_poles(nr, n - n2, alpha, plant.discrete, avoid)
    pr = opts.get("poles")
    pc = opts.get("poles_complement")
    pr = d_res if pr is None else np.asarray(pr)
    pc = d_cmp if pc is None else np.asarray(pc)
    if pr.size != nr:
        raise option_error(opts, "poles", f"expected {nr} values (the order of the observable d-free block)")
    if pc.size != n - n2:
        raise option_error(opts, "poles_complement", f"expected n - dim S* = {n - n2} values")
    allp = np.concatenate([pr, pc, zeros]).astype(complex)
    if allp.size > 1:
        dd = np.abs(allp[:, None] - allp[None, :]) + np.eye(allp.size)
        if dd.min() <= 1e-8 * max(np.abs(allp).max(), 1.0):
            raise MethodNotApplicable(METHOD, "Alg. 6.5 assumes distinct eigenvalues (diagonalisable A - LC, Lemma "
                                      "6.2): requested poles repeat or coincide with invariant zeros "
                                      f"{np.round(zeros, 6).tolist()}", ALTERNATIVES)
    return pr, pc, allp


def _eigen_checks(plant, cols, geo, gen, L, v, Al, P, n_dec: int, allp) -> dict:
    """The verification of Thms 6.8 / 6.9: the decoupled rows are left-invariant under A − LC and annihilate
    E_d − L F_d, v C lies in their span, [α] L = [p]; and the composition with the plant."""
    from fdi_cli.design.common import pole_error
    from fdi_cli.model.internal import relative_transfer

    A, C, n = plant.A, plant.C, plant.n
    Ed, Fd, zeros = geo["Ed"], geo["Fd"], geo["zeros"]
    Ad = Al[:n_dec]
    AL = A - L @ C
    sc = max(np.linalg.norm(A), np.linalg.norm(L) * np.linalg.norm(C), 1e-300)
    # decoupled rows left-invariant under A - LC and annihilating E_d - L F_d (Thm 6.8)
    Qd = np.linalg.qr(Ad.T)[0].T if n_dec else np.zeros((0, n))
    inv_res = float(np.linalg.norm(Qd @ AL - (Qd @ AL @ Qd.T) @ Qd) / sc) if n_dec else 0.0
    ed_res = float(np.linalg.norm(Qd @ (Ed - L @ Fd)) / max(np.linalg.norm(Ed) + np.linalg.norm(L) *
                                                              np.linalg.norm(Fd), 1e-300)) if n_dec else 0.0
    vc_res = float(np.linalg.norm(v @ C - (v @ C @ Qd.T) @ Qd) / max(np.linalg.norm(v) * np.linalg.norm(C), 1e-300))
    eig_res = float(np.linalg.norm(Al @ L - P) / max(np.linalg.norm(Al) * np.linalg.norm(L), 1e-300))
    return {"dim_S": int(geo["T2"].shape[0]), "residual_order": int(geo["A221"].shape[0]),
            "dfree_outputs": int(geo["Ya"].shape[0]),
            "decoupled_rows": int(n_dec), "subspace_dims_alg_6_6": geo["dims"],
            "invariant_zeros": [[float(z.real), float(z.imag)] for z in zeros],
            "cond_alpha": float(np.linalg.cond(Al)) if n else 1.0,
            "alphaL_minus_p_relative": eig_res, "invariance_residual": inv_res, "TEd_LFd_relative": ed_res,
            "vC_in_span_relative": vc_res,
            "pole_relative_error": pole_error(allp, np.linalg.eigvals(AL)),
            "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
            "known_input_decoupling": relative_transfer(plant, gen, "u"),
            "Rd_relative": relative_transfer(plant, gen, "d", cols),
            "fault_relative_transfer": {f.name: relative_transfer(plant, gen, "f", [f.column])
                                        for f in plant.additive_faults}}


def design_uifdf_eigen(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.5 (Sec. 6.4.1), with Steps 1–3 on the S* of Alg. 6.6 (see module docstring)."""
    from fdi_cli.design.decoupling.uifdf_geometric import geometric_decomposition
    from fdi_cli.numerics.statespace import SS

    cols = decoupled_columns(plant, opts, METHOD, ["fdf", "do"])
    geo = geometric_decomposition(plant, cols, opts.get("rank_tol"))
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, dom = plant.n, TimeDomain.of(plant.discrete, plant.ts)
    Ya, zeros = geo["Ya"], geo["zeros"]
    q, nr, n2 = Ya.shape[0], geo["A221"].shape[0], geo["T2"].shape[0]
    if q == 0:
        raise MethodNotApplicable(METHOD, "no d-free output combination (v C ∈ span S*, v F_d = 0) exists: "
                                  "rank C <= rank E_d (Thm 6.9)", ALTERNATIVES)
    if not dom.is_stable(zeros, zeros=True):
        raise MethodNotApplicable(METHOD, f"(A, E_d, C, F_d) has unstable invariant zeros "
                                  f"{np.round(zeros, 6).tolist()}: they are eigenvalues of A - LC (Alg. 6.5 step 1, "
                                  "Cor. 6.2); use uifdf-geometric form reduced (Alg. 6.8) or uido", ALTERNATIVES)
    pr, pc, allp = _assigned_poles(plant, geo, opts)
    L, Al, P, n_dec = eigenstructure_gain(A, C, geo, pr, pc)
    V2 = opts.get("V2") if opts.get("V2") is not None else np.eye(q)
    if V2.shape[1] != q:
        raise option_error(opts, "V2", f"expected {q} columns (the number of d-free outputs)")
    v = V2 @ Ya
    gen = SS(A - L @ C, np.hstack([B - L @ D, L]), -v @ C, np.hstack([-v @ D, v]), dom.ts)
    checks = _eigen_checks(plant, cols, geo, gen, L, v, Al, P, n_dec, allp)
    inv_res, ed_res, vc_res = checks["invariance_residual"], checks["TEd_LFd_relative"], checks["vC_in_span_relative"]
    if not gen.is_stable():
        raise NumericsError(f"{METHOD}: A - LC is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    if max(inv_res, vc_res) > 1e-8 or ed_res > 1e-6 or checks["Rd_relative"] > 1e-7 or checks["known_input_decoupling"] > 1e-8:
        raise NumericsError(f"{METHOD}: the design does not verify (invariance {inv_res:.1e}, (E_d - LF_d) {ed_res:.1e}"
                            f", vC {vc_res:.1e}, R_d {checks['Rd_relative']:.1e})")
    mats = {"L": L, "v": v, "alpha": Al, "p": P, "T2": geo["T2"], "Ya": Ya, "V2": V2}
    notes = [f"Alg. 6.5: {n_dec} decoupled eigen-rows ({nr} assigned + {zeros.size} invariant zeros) in dim S* = {n2}, "
             f"{n - n2} free rows; cond[α] = {checks['cond_alpha']:.1e}"]
    warns = []
    if zeros.size:
        warns.append(f"invariant zeros {np.round(zeros, 6).tolist()} of (A, E_d, C, F_d) are fixed eigenvalues of "
                     "A - LC (Alg. 6.5 step 1)")
    names = tuple(f"r{i + 1}" for i in range(V2.shape[0]))
    return DesignResult(ResidualGenerator(gen, METHOD, opts, names, mats), checks=checks, notes=notes,
                        warnings=warns)


METHODS = [
    Method(
        name=METHOD,
        invariance=("depends on the state coordinates and the output units: Alg. 6.5 takes its free parameter vectors "
                    "(seeded random) in the given coordinates and V_2 = I on the d-free outputs Y_a y; uifdf-geometric "
                    "gives the same decoupling without that"),
        section="Ding 2008, Sec. 6.4.1, Alg. 6.5 (Lemmas 6.1-6.2, Thms 6.5-6.8, Cor. 6.1); Cor. 6.5 for F_d != 0",
        summary="unknown-input FDF by eigenstructure assignment: left eigenvectors from the Rosenbrock pencil "
                "annihilate E_d, L = [alpha]^-1 [p], v C in their span",
        options=OPTIONS,
        conditions="k_d > 0 and the PUIDP is solvable (Thm 6.2); the invariant zeros of (A, E_d, C, F_d) are stable "
                   "(Cor. 6.2); distinct assigned eigenvalues",
        applies=_applies,
        design=design_uifdf_eigen,
        priority=2,
    ),
]
