"""Geometric approach to perfect fault isolation: Ding 2008, Sec. 13.3.2, Theorem 13.7 and Algorithm 13.2,
corrected (index ē_i in Step 2, T_o^{-1} in Step 4, the companion-column sign of Alg. 13.3) — implemented in its **full-order equivalent** form.

Model (13.9): ẋ = A x + B u + E_f f, y = C x + D u (F_f = 0), k_f = m faults.

* Step 1 (Alg. 6.6, dual Wonham recursion, reused from :mod:`fdi_cli.design.decoupling.uifdf_geometric`): the supremal
  f-decoupled row space T₂ (T₂ E_f = 0, T₂ A = A₂₂ T₂ + K C) and L_o = T₂ᵀ K, so that S_f = ker T₂ ⊇ Im E_f
  is (A − L_o C)-invariant and (A − L_o C, E_f) is maximally uncontrollable. T_o^{-1} = [W₁ W₂] with W₁ a
  basis of S_f and W₂ a complement inside ker C (it exists iff C S_f = R^m, i.e. F_iso invertible), so
  T_o (A − L_o C) T_o^{-1} = [Ā₁ Ā₃; 0 Ā₂], T_o E_f = [Ē_f; 0], C T_o^{-1} = [C̄ 0] (V_o = I). eig(Ā₂)
  are the transmission zeros of (A, E_f, C).
* Steps 2–3 on (Ā₁, Ē_f, C̄): ρ_i, F̄_iso = [C̄ Ā₁^{ρ_i−1} ē_i], L₁ = ([Ā₁^{ρ_i} ē_i] − M) F̄_iso^{-1},
  V₁ = diag(μ_i) F̄_iso^{-1}, M = [Σ_k α_ki Ā₁^k ē_i], α_k = −c_k of p_i(s) = Π(s − λ) (corrected sign;
  :func:`fdi_cli.design.isolation.filter.isolation_gains` on the subsystem).
* Step 4, full order: x̂' = A x̂ + B u + L (y − C x̂ − D u), r = V₁ (y − C x̂ − D u) with
  L = L_o + T_o^{-1} [L₁; 0] V_o = L_o + W₁ L₁. In T_o-coordinates the error is ē₁' = (Ā₁ − L₁C̄) ē₁ + Ā₃ ē₂
  + Ē_f f, ē₂' = Ā₂ ē₂, so r_i = μ_i / p_i(p) f_i once the ē₂ transient (the zeros' modes) has died out.

Why not the printed reduced-order filter (order Σρ_i, Remark 13.5): its error equation treats x̄₂ = [0 I] T_o x
as autonomous, but x̄₂ is the plant's own state, driven by u and y, and enters through Ā₃ — the reduced
filter does not decouple u. A correct generator of order Σρ_i < n cannot exist either: with k_f = m,
R_y = diag(t_i) G_yf^{-1} is unique for given t_i, and the n − Σρ_i transmission zeros of (A, E_f, C) are
among its poles, so its McMillan degree is n. When n = Σρ_i (no zeros), reduced and full order coincide.

Theorem 13.7: k_f = m, F_iso invertible (Lemma 13.1) and every transmission zero of (A, E_f, C) in the open
LHP (inside the unit disc, discrete time); each violation exits 3 naming the condition.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import unstable_mask
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Num, Poles, Str

METHOD = "isolation-geometric"


def geometric_decomposition(A, C, Ef, method: str = METHOD) -> dict:
    """Alg. 13.2 Step 1 (Ding 2008, Sec. 13.3.2; Alg. 6.6): L_o, W₁, W₂ and the blocks Ā₁, Ā₂, Ē_f, C̄."""
    from fdi_cli.design.decoupling.uifdf_geometric import decoupled_subsystem, supremal_decoupled_rows
    from fdi_cli.numerics.linalg import null_space

    n, m = A.shape[0], C.shape[0]
    k = Ef.shape[1]
    Fz = np.zeros((m, k))
    T2, dims = supremal_decoupled_rows(A, C, Ef, Fz)
    A22, K, _, _ = decoupled_subsystem(A, C, Ef, Fz, T2)
    Lo = T2.T @ K
    n2 = T2.shape[0]
    W1 = null_space(T2) if n2 else np.eye(n)
    # complement of S_f inside ker C: the n2 directions of ker C farthest from S_f
    Nc = null_space(C / max(np.linalg.norm(C, 2), 1e-300))
    P = Nc - W1 @ (W1.T @ Nc)
    _, sv, Vh = np.linalg.svd(P, full_matrices=False)
    if n2 and (sv.size < n2 or sv[n2 - 1] <= 1e-9):
        raise MethodNotApplicable(method, f"C S_f ≠ R^m (dim S_f = {n - n2}, ker C misses a complement): F_iso is "
                                  "not invertible (Ding 2008, Thm 13.7 / Lemma 13.1)")
    W2 = Nc @ Vh[:n2].T
    Ti = np.hstack([W1, W2])
    To = np.linalg.inv(Ti)
    Ab = To @ (A - Lo @ C) @ Ti
    Eb = To @ Ef
    n1 = n - n2
    an = max(np.linalg.norm(A, 2), 1e-300)
    defect = max(np.linalg.norm(Ab[n1:, :n1]) / (an * np.linalg.cond(Ti)) if n2 else 0.0,
                 np.linalg.norm(Eb[n1:]) / max(np.linalg.norm(Eb), 1e-300) if n2 else 0.0,
                 np.linalg.norm(C @ W2) / max(np.linalg.norm(C), 1e-300) if n2 else 0.0)
    if defect > defaults["equation_rtol"]:  # the block structure of Step 1 (lower-left block of T_o(A − L_oC)T_o^{-1}, T_o E_f, C W₂)
        raise NumericsError(f"{method}: Alg. 6.6 subspace does not verify (relative defect {defect:.1e})")
    return {"Lo": Lo, "W1": W1, "W2": W2, "A1": Ab[:n1, :n1], "A2": Ab[n1:, n1:], "E1": Eb[:n1], "C1": C @ W1,
            "dims": dims}


def _unstable(z, discrete, scale):
    z = np.asarray(z, complex)
    return list(z[unstable_mask(z, discrete, scale=scale, zeros=True)])


def design_isolation_geometric(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 13.2 / Thm 13.7 (geometric approach, Sec. 13.3.2), corrected, in
    its full-order equivalent (see the module docstring)."""
    from fdi_cli.design.isolation.banks import additive_plant, measured_signatures
    from fdi_cli.design.isolation.filter import (
        _poly_from_poles,
        detectability_indices,
        diagonal_test,
        isolation_gains,
        selected_faults,
    )

    pa = additive_plant(plant)
    faults = selected_faults(pa, opts.get("faults"), METHOD)
    if not faults:
        raise MethodNotApplicable(METHOD, "no additive faults to isolate")
    kf, m, n = len(faults), pa.m, pa.n
    cols = [f.column for f in faults]
    A, B, C, D = pa.A, pa.B, pa.C, pa.D
    Ef, Ff = pa.Ef[:, cols], pa.Ff[:, cols]
    why = _direct_faults(faults, Ff)
    if why is not None:
        raise MethodNotApplicable(METHOD, why)
    if kf != m:
        raise MethodNotApplicable(METHOD, f"k_f = {kf} ≠ m = {m}: Thm 13.7 needs as many faults as outputs (Ding 2008, "
                                  "Sec. 13.3.2); select m faults with option 'faults' or use isolation-filter")
    rho, Fiso = detectability_indices(A, C, Ef, Ff)
    if None in rho or np.linalg.matrix_rank(Fiso / np.linalg.norm(Fiso, axis=0)[None, :]) < kf:
        raise MethodNotApplicable(METHOD, f"F_iso is not invertible (ρ = {rho}): the f → r transfer cannot be "
                                  "diagonalised (Ding 2008, Lemma 13.1 / Thm 13.7)")
    geo = geometric_decomposition(A, C, Ef)
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A))))) if n else 1.0
    zeros = np.linalg.eigvals(geo["A2"]) if geo["A2"].size else np.zeros(0, complex)
    bad = _unstable(zeros, pa.discrete, scale)
    if bad:
        raise MethodNotApplicable(METHOD, f"transmission zeros {np.round(np.asarray(bad), 6).tolist()} of (A, E_f, C) "
                                  "are not stable: they are eigenvalues of A − LC (Ding 2008, Thm 13.7); use "
                                  "isolation-filter with its post-filter (Example 13.4)")
    rho1, Fiso1 = detectability_indices(geo["A1"], geo["C1"], geo["E1"], np.zeros((m, kf)))
    if rho1 != rho:
        raise NumericsError(f"{METHOD}: the indices on (Ā₁, Ē_f, C̄) {rho1} differ from those of the plant {rho}")
    pole = opts.get("poles")
    dom = TimeDomain.of(pa.discrete, pa.ts)
    base = np.asarray(pole if pole is not None else dom.from_continuous_poles([-2.0]), complex)
    pole_sets = [base[:r] if base.size >= r else np.full(r, base[0]) for r in rho]
    mu = np.full(kf, float(opts.get("mu", 1.0)))
    L1, V, _, _ = isolation_gains(geo["A1"], geo["C1"], geo["E1"], np.zeros((m, kf)), rho1, Fiso1, pole_sets, mu)
    L = geo["Lo"] + geo["W1"] @ L1
    gen = SS(A - L @ C, np.hstack([B - L @ D, L]), -V @ C, np.hstack([-V @ D, V]), dom.ts)
    if not gen.is_stable():
        raise NumericsError(f"{METHOD}: A − LC is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    dt = diagonal_test(pa, gen, faults)
    dt["criterion"] = {"value": dt["ratio_per_frequency"], "tol": defaults["diagonal_rtol"]}
    if dt["ratio_per_frequency"] > defaults["diagonal_rtol"]:
        raise NumericsError(f"{METHOD}: f → r is not diagonal to {defaults['diagonal_rtol']:g} (largest off-diagonal / smallest "
                            f"diagonal gain at one frequency {dt['ratio_per_frequency']:.1e})")
    rows = [gen.rows([i]) for i in range(kf)]
    sig, rel = measured_signatures(pa, rows)
    want = {f.name: tuple(int(i == j) for i in range(kf)) for j, f in enumerate(faults)}
    wrong = [f"{k}: measured {sig[k]}" for k, v in want.items() if sig[k] != v]
    if wrong:
        raise NumericsError(f"{METHOD}: measured signatures differ from the identity: " + "; ".join(wrong))
    lam = np.linalg.eigvals(A - L @ C)
    checks = {"scheme": "geometric PFIs (Alg. 13.2, full-order equivalent)", "rho": rho, "F_iso": Fiso,
              "alg_6_6_dims": geo["dims"], "dim_S_f": int(geo["A1"].shape[0]),
              "transmission_zeros": [[float(z.real), float(z.imag)] for z in zeros],
              "eig_A_minus_LC": [[float(z.real), float(z.imag)] for z in lam], "diagonal_test": dt,
              "relative_fault_transfer": rel,
              "diagonal_transfer": [f"r_{f.name} = {u:g}/p(p) f_{f.name}, p = " + " ".join(
                  f"{c:+.6g}" for c in _poly_from_poles(ps)) for f, u, ps in zip(faults, mu, pole_sets)]}
    notes = [f"full-order FDF with L = L_o + T_o^-1 [L_1; 0] (order n = {n}); dim S_f = {geo['A1'].shape[0]} = Σρ_i, "
             f"the {zeros.size} transmission zeros of (A, E_f, C) are the remaining eigenvalues of A − LC "
             "(Ding 2008, Thm 13.7; full order because the reduced-order filter of Alg. 13.2 as printed does not decouple u)"]
    warnings = []
    others = [f.name for f in pa.faults if f.name not in want]
    if others:
        warnings.append(f"faults {others} are not part of the isolation filter; they may reach every residual")
    names = tuple(f"r_{f.name}" for f in faults)
    matrices = {"L": L, "V": V, "L_o": geo["Lo"], "L_1": L1, "W_1": geo["W1"], "W_2": geo["W2"]}
    rg = ResidualGenerator(gen, METHOD, opts, names, matrices, groups=tuple((i,) for i in range(kf)), signatures=sig)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


OPTIONS = Map({
    "faults": F(List(Str(), doc="the m faults to isolate, in order (default: all additive faults); k_f = m")),
    "poles": F(Poles("roots of every p_i(s) (ρ_i values, or one value repeated); default [-2] (e^{-2 ts} in "
                     "discrete time)")),
    "mu": F(Num(exclusive_minimum=0, doc="gain μ_i of every r_i = μ_i/p_i f_i"), default=1.0),
})


def _direct_faults(faults, Ff) -> str | None:
    """Alg. 13.2 is for model (13.9), y = C x: None, or the faults that act on y directly."""
    bad = [f.name for f, c in zip(faults, np.asarray(Ff).T) if np.any(c)]
    if bad:
        return (f"faults {bad} act on y directly (F_f ≠ 0): Alg. 13.2 is for model (13.9), y = C x (Ding 2008, "
                "Sec. 13.3.1–13.3.2); use isolation-filter (Alg. 13.3)")
    return None


def _applies(plant) -> str | None:
    from fdi_cli.design.isolation.filter import fault_count_defect

    return fault_count_defect(plant, exact=True, source="Thm 13.7")


def _needs(plant, opts: dict) -> str | None:
    """The selected faults (option ``faults``) must not act on y directly (checked before designing)."""
    from fdi_cli.design.isolation.banks import additive_plant
    from fdi_cli.design.isolation.filter import selected_faults

    pa = additive_plant(plant)
    try:
        faults = selected_faults(pa, opts.get("faults"), METHOD)
    except MethodNotApplicable as exc:
        return exc.condition
    return _direct_faults(faults, pa.Ff[:, [f.column for f in faults]])


METHODS = [Method(
    name=METHOD,
    section="Ding 2008, Sec. 13.3.2 (Alg. 13.2, Thm 13.7; Alg. 6.6)",
    summary="geometric fault isolation filter: Alg. 6.6 output injection L_o, Liu–Si gains on the f-controllable "
            "part; full-order FDF with r_i = μ_i/p_i(s) f_i",
    options=OPTIONS,
    conditions="F_f = 0, k_f = m, F_iso invertible, transmission zeros of (A, E_f, C) stable (Thm 13.7)",
    applies=_applies,
    design=design_isolation_geometric,
    needs=_needs,
)]
