"""Fault isolation filter: perfect fault isolation with a diagonal fault transfer (Ding 2008,
Sec. 13.3.3, Alg. 13.3 / Thm 13.8, with the companion-column sign corrected; Liu & Si, Thm 13.4–13.5, is the special case F_f = 0; the geometric route Alg. 13.2 is used in
its full-order equivalent form).

For the selected faults f_1 … f_kf (k_f ≤ m):

* ρ_i = 0 if F_i ≠ 0, else ρ_i = min{j : C A^{j−1} e_fi ≠ 0}; F_iso = [F_i | C A^{ρ_i−1} e_fi] (13.21),
  which must have full column rank (Lemma 13.1; square and invertible for k_f = m);
* p_i(s) = Π (s − λ) over ρ_i copies of the requested pole, α_ik = −c_ik (corrected: the book's
  companion column sign is wrong; with α = −c, det(sI − G_i) = p_i); option ``gain: dc`` sets
  μ_i = p_i(0), i.e. unit DC gain of r_i/f_i;
* L = ([e_fi (static) | A^{ρ_i} e_fi − Σ_k α_ik A^k e_fi (dynamic)] − …) F_iso⁺ (13.23–13.24),
  V = diag(μ_i) F_iso⁺ (13.26); for m > k_f the free part Z (I − F_iso F_iso⁺) of L (Thm 13.4) places
  the assignable eigenvalues of the quotient dynamics (pole placement or Riccati); F_iso⁺, the quotient's complement
  and the Riccati weights are taken in the coordinates where the default filter weights of fdf are identities
  (:func:`_normalised_gains`: the R⁻¹-weighted left inverse, unchanged by state coordinates and output units);
* FDF x̂' = A x̂ + B u + L(y − ŷ), r = V(y − ŷ): r_i = μ_i f_i (static) or μ_i/p_i(s) f_i (dynamic).

The remaining eigenvalues of A − LC are the transmission zeros of (A, E_f, C, F_f) (Thm 13.8); if
some lie in the closed RHP the filter is unstable and, with ``postfilter: auto``, it is multiplied
by the scalar R(s) = Π(s − z_k)/Π(s − a_k) whose zeros are those eigenvalues (Example 13.4,
eq. 13.43), realised exactly by the Cayley–Hamilton identity on the unstable modal part (no unstable
filter is ever run). A zero of R at s = 0 makes the residuals blind to constant faults (warned).

Discrete time. Alg. 13.3 is output injection and polynomial algebra in the shift operator, so every
step holds with z for s (the model (13.20) is stated in p = s or z, and by Ding 2008, Remark 3.1, the
results hold for both domains). Only the domain-specific pieces change: p_i(z) needs roots in the open
unit disc, DC is z = 1 (``gain: dc``: μ_i = p_i(1)), "unstable" means |λ| ≥ 1, the frequency grid lies
on the unit circle, and the default poles are the continuous ones mapped by λ = e^{s t_s} (the ZOH pole
map): p_i roots e^{−2 t_s}, and for an unstable zero z_k the post-filter pole is the continuous rule
applied to s_k = ln(z_k)/t_s, mapped back. R(z) = Π(z − z_k)/Π(z − a_k) is realised by the same
Cayley–Hamilton identity; its zero at z = 1 is the one warned about.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.stability import on_boundary, unstable_mask
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Num, Poles, Str

METHOD = "isolation-filter"


def selected_faults(plant, names, method=METHOD):
    add = [f for f in plant.faults if f.additive]
    if not names:
        return add
    out = []
    for nm in names:
        try:
            f = plant.fault(nm)
        except KeyError:
            raise MethodNotApplicable(method, f"unknown fault {nm!r}; declared: {[f.name for f in plant.faults]}") from None
        if not f.additive:
            raise MethodNotApplicable(method, f"fault {nm!r} is multiplicative; isolation filters take additive faults")
        out.append(f)
    return out


def _range_rows(P):
    """Orthonormal rows spanning the range of the symmetric projector P (eigenvalues 0 or 1)."""
    Ps = (P + P.T) / 2
    w, U = np.linalg.eigh(Ps)
    return U[:, w > 0.5].T


def _default_postfilter_poles(zeros, ts):
    """One pole per unstable zero z_k (Example 13.4 style): −max(|Re z_k|, 1) for a real zero, −|z_k| for a
    complex one; in discrete time the same rule on s_k = ln(z_k)/t_s, mapped by
    :meth:`~fdi_cli.numerics.timedomain.TimeDomain.from_continuous_poles`."""
    s = np.asarray(zeros, complex) if ts is None else np.log(np.asarray(zeros, complex)) / ts
    return TimeDomain(ts).from_continuous_poles([-max(abs(x.real), 1.0) if abs(x.imag) < 1e-12 else -abs(x)
                                                 for x in s])


def _scale(A):
    return max(1.0, float(np.max(np.abs(np.linalg.eigvals(A))))) if A.size else 1.0


def detectability_indices(A, C, Ef, Ff, rtol: float = 1e-10):
    """ρ_i and F_iso (Ding 2008, eqs. 13.21; Lemma 13.1), with relative zero tests."""
    n = A.shape[0]
    kf = Ef.shape[1]
    rho, cols = [], []
    scale_c = max(np.linalg.norm(C), 1e-300)
    for i in range(kf):
        Fi = Ff[:, i]
        ref = max(np.linalg.norm(Ef[:, i]) * scale_c, np.linalg.norm(Fi), 1e-300)
        if np.linalg.norm(Fi) > rtol * ref:
            rho.append(0)
            cols.append(Fi)
            continue
        x = Ef[:, i].copy()
        found = None
        for j in range(1, n + 1):
            v = C @ x
            if np.linalg.norm(v) > rtol * scale_c * np.linalg.norm(x) and np.linalg.norm(v) > 0:
                found = j
                cols.append(v)
                break
            x = A @ x
        if found is None:
            rho.append(None)
            cols.append(np.zeros(C.shape[0]))
        else:
            rho.append(found)
    return rho, (np.column_stack(cols) if cols else np.zeros((C.shape[0], 0)))


def prechecks(plant, faults) -> dict:
    """Isolation pre-checks, always reported: rank G_yf = k_f and m ≥ k_f (Thm 13.1/13.2,
    Cor. 13.1), PFIUID (Thm 13.3), ρ_i and F_iso (Lemma 13.1), transmission zeros of (A, E_f, C, F_f)
    with their location, and the route conditions (Cor. 13.2 Liu–Si, Thm 13.8 generalised)."""
    from fdi_cli.numerics.linalg import rank_info
    from fdi_cli.numerics.zeros import normal_rank, transmission_zeros

    A, C = plant.A, plant.C
    cols = [f.column for f in faults]
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    kf, m = len(cols), plant.m
    out = {"faults": [f.name for f in faults], "k_f": kf, "m": m, "m_ge_kf": m >= kf}
    nr = normal_rank((A, Ef, C, Ff))
    out["rank_Gyf"] = nr.rank
    out["pfis_exists"] = bool(nr.rank == kf and m >= kf)
    if plant.kd:
        rd = normal_rank((A, plant.Ed, C, plant.Fd)).rank
        rfd = normal_rank((A, np.hstack([Ef, plant.Ed]), C, np.hstack([Ff, plant.Fd]))).rank
        out["pfiuid"] = {"rank_Gyd": rd, "rank_Gyf_Gyd": rfd, "holds": bool(rfd == kf + rd and nr.rank == kf)}
    rho, Fiso = detectability_indices(A, C, Ef, Ff)
    out["rho"] = rho
    out["F_iso"] = Fiso
    ri = rank_info(Fiso / np.where(np.linalg.norm(Fiso, axis=0) > 0, np.linalg.norm(Fiso, axis=0), 1.0)) if Fiso.size else None
    out["F_iso_rank"] = ri.rank if ri else 0
    out["F_iso_left_invertible"] = bool(ri is not None and ri.rank == kf and None not in rho)
    out["F_iso_invertible"] = bool(out["F_iso_left_invertible"] and kf == m)
    try:
        z = transmission_zeros(A, Ef, C, Ff)
    except (NumericsError, np.linalg.LinAlgError, ValueError) as exc:  # pragma: no cover
        z = np.zeros(0, complex)
        out["zeros_error"] = str(exc)
    z = np.asarray(z, complex)
    names = ("inside", "on the unit circle", "outside") if plant.discrete else ("LHP", "jω-axis", "RHP")
    unstable = unstable_mask(z, plant.discrete, scale=_scale(A), zeros=True)
    boundary = on_boundary(z, plant.discrete, _scale(A))
    loc = [names[0] if not u else names[1] if b else names[2] for u, b in zip(unstable, boundary)]
    out["transmission_zeros"] = [{"value": [float(x.real), float(x.imag)], "location": lc} for x, lc in zip(z, loc)]
    stable_z = all(lc in ("LHP", "inside") for lc in loc)
    out["zeros_stable"] = stable_z
    out["liu_si_cor_13_2"] = {"applies": bool(not np.any(Ff)), "holds": bool(not np.any(Ff) and
                              np.linalg.matrix_rank(C @ Ef) == kf and stable_z)}
    out["thm_13_8"] = {"holds": bool(out["F_iso_left_invertible"] and stable_z),
                       "note": "F_iso left invertible and all transmission zeros stable ⇒ stable PFIs filter"}
    return out


def _poly_from_poles(poles) -> np.ndarray:
    return np.atleast_1d(np.real(np.poly(np.asarray(poles, complex))))  # [1, c_{ρ-1}, ..., c_0]


def isolation_gains(A, C, Ef, Ff, rho, Fiso, pole_sets, mu):
    """L0 and V of Alg. 13.3 (13.23)–(13.26), and T (13.25)."""
    n = A.shape[0]
    kf = Ef.shape[1]
    Fp = np.linalg.pinv(Fiso)
    left, Tcols = [], []
    for i in range(kf):
        e = Ef[:, i]
        if rho[i] == 0:
            left.append(e)
            continue
        c = _poly_from_poles(pole_sets[i])  # s^ρ + c_{ρ−1} s^{ρ−1} + … + c_0
        alpha = -c[::-1][:-1]  # α_k = −c_k, k = 0..ρ−1
        powers = [e]
        for _ in range(rho[i]):
            powers.append(A @ powers[-1])
        M = sum(alpha[k] * powers[k] for k in range(rho[i]))
        left.append(powers[rho[i]] - M)
        Tcols.extend(powers[:rho[i]])
    L0 = np.column_stack(left) @ Fp
    V = np.diag(mu) @ Fp
    T = np.column_stack(Tcols) if Tcols else np.zeros((n, 0))
    return L0, V, T, Fp


def free_gain(A, C, L0, T, Fiso, Fp, poles=None, discrete=False, Q=None):
    """Thm 13.4's free part Z (I − F_iso F_iso⁺) of L for m > k_f: place (or Riccati-stabilise) the
    assignable eigenvalues of the quotient dynamics x mod range T (range T is (A − LC)-invariant), in the coordinates
    ξ = Q₂ᵀ x (Q₂ orthonormal, Q₂ᵀ T = 0) with the embedding J = Q Q₂ (Q₂ᵀ Q Q₂)⁻¹ (the Q⁻¹-orthogonal complement of
    range T) and Riccati weights (Q₂ᵀ Q Q₂, I) — for the plant's default state weight Q (outputs normalised, F_iso⁺
    the pseudo-inverse there) the same free part however the state is written; Q None: Q = I."""
    from fdi_cli.design.observer_parity.fdf import riccati_gain
    from fdi_cli.numerics.linalg import left_null_space, orth

    n, m = A.shape[0], C.shape[0]
    P = np.eye(m) - Fiso @ Fp
    Pb = _range_rows(P)  # rows spanning range(P)
    if Pb.shape[0] == 0:
        return L0, "none (k_f = m)"
    Q1 = orth(T) if T.size else np.zeros((n, 0))
    Q2 = left_null_space(Q1).T if Q1.shape[1] else np.eye(n)
    Qx = np.eye(n) if Q is None else Q
    Qq = Q2.T @ Qx @ Q2
    J = Qx @ Q2 @ np.linalg.inv(Qq) if Q2.shape[1] else Q2
    A2 = Q2.T @ (A - L0 @ C) @ J
    C2 = Pb @ C @ J
    if A2.shape[0] == 0:
        return L0, "none (n = Σρ_i: no free eigenvalues)"
    if poles is not None:
        from fdi_cli.numerics.placement import place_poles

        p = np.asarray(poles, complex)
        if p.size != A2.shape[0]:
            raise MethodNotApplicable(METHOD, f"option free_poles needs {A2.shape[0]} values (n − Σρ_i)")
        try:
            K = place_poles(A2.T, C2.T, p).T
        except ValueError as exc:
            raise MethodNotApplicable(METHOD, f"placing the free eigenvalues failed ({exc}); the transmission zeros "
                                      "are fixed (Thm 13.8)") from None
        how = "placed"
    else:
        try:
            K = riccati_gain(A2, C2, Qq, np.eye(C2.shape[0]), discrete)
            how = "riccati"
        except NumericsError:
            if Q is None:
                return L0, "none (quotient not detectable: unstable transmission zeros)"
            # the default weights can be nearly singular (cond 1e13 measured on a random DT plant), which the
            # solver's verification refuses: the identity weights of the quotient, which depend on the coordinates
            L, how = free_gain(A, C, L0, T, Fiso, Fp, None, discrete)
            return L, how + (" with identity weights (the default weights' equation did not verify; depends on the "
                             "state coordinates)" if how == "riccati" else "")
    return L0 + J @ K @ Pb, how


def _normalised_gains(plant, Ef, Ff, rho, Fiso, pole_sets, mu, free_poles):
    """L, V, T and how the free part was found (:func:`isolation_gains`, :func:`free_gain`), computed on the outputs
    y_w = N y in which the default measurement weight is the identity
    (:func:`fdi_cli.design.observer_parity.fdf.output_normalisation`) and mapped back, with the default state weight Q
    for the free part: F_iso⁺ becomes the left inverse of F_iso weighted by R⁻¹, the complement of range T the
    Q⁻¹-orthogonal one and the free part's Riccati weights (Q, R) restricted to it, so that the same plant in other
    state coordinates or output units gets the same filter (r_i = μ_i f_i does not depend on these choices)."""
    from fdi_cli.design.observer_parity.fdf import default_filter_weights, output_normalisation

    N = output_normalisation(plant)
    Cw = N @ plant.C
    L0, V, T, Fp = isolation_gains(plant.A, Cw, Ef, N @ Ff, rho, N @ Fiso, pole_sets, mu)
    L, how = free_gain(plant.A, Cw, L0, T, N @ Fiso, Fp, free_poles, plant.discrete, default_filter_weights(plant)[0])
    return L @ N, V @ N, T, how


def _require_stable(poles, name, dom: TimeDomain):
    """Requested poles must lie in the stability region: Re s < 0, or |z| < 1 for a discrete plant."""
    if poles is not None and not dom.is_stable(poles):
        where = "|z| < 1 (discrete plant)" if dom.discrete else "Re s < 0"
        raise MethodNotApplicable(METHOD, f"option {name} must be stable, {where}: got "
                                  f"{np.round(np.asarray(poles, complex), 6).tolist()}")


def stabilising_postfilter(gen: SS, zeros, poles) -> SS:
    """R(s)·gen with the scalar R(s) = Π(s − z_k)/Π(s − a_k), the z_k being the unstable eigenvalues
    of gen.A (Ding 2008, eq. 13.43 and Example 13.4), realised without the unstable modes: on the
    unstable modal part (A_u, B_u, C_u), n_R(s)(sI − A_u)⁻¹ = Q(s) is a polynomial by Cayley–Hamilton
    (n_R = char. poly of A_u), so R·C_u(sI − A_u)⁻¹B_u = C_u Q(s) B_u / d_R(s). Pure polynomial algebra:
    identical in z for a discrete gen (unstable = outside the open unit disc)."""
    from scipy.linalg import schur, solve_sylvester

    A, B, C, D = gen.A, gen.B, gen.C, gen.D
    n = A.shape[0]
    zeros = np.asarray(zeros, complex)
    k = zeros.size
    scale = _scale(A)

    def sel(x, y):
        return bool(unstable_mask(complex(x, y), gen.discrete, scale=scale))

    Tm, Z, sdim = schur(A, output="real", sort=sel)
    if sdim != k:
        raise NumericsError(f"post-filter: {sdim} unstable eigenvalues found, {k} zeros requested")
    A11, A12, A22 = Tm[:k, :k], Tm[:k, k:], Tm[k:, k:]
    X = solve_sylvester(A11, -A22, -A12) if n > k else np.zeros((k, 0))
    # block-diagonalising transformation: [I X; 0 I]
    Tb = np.eye(n)
    Tb[:k, k:] = X
    Ti = np.eye(n)
    Ti[:k, k:] = -X
    Bm = Ti @ Z.T @ B
    Cm = C @ Z @ Tb
    Bu, Bs = Bm[:k], Bm[k:]
    Cu, Cs = Cm[:, :k], Cm[:, k:]
    # numerator / denominator of R
    nR = np.real(np.poly(np.linalg.eigvals(A11)))  # monic, degree k (exactly the unstable modes)
    dR = np.real(np.poly(np.asarray(poles, complex)))
    c = nR[::-1]  # c_j coefficient of s^j
    q_ = B.shape[1]
    Apow = [np.eye(k)]
    for _ in range(k):
        Apow.append(Apow[-1] @ A11)
    N = []
    for i in range(k):
        Qi = sum(c[j] * Apow[j - 1 - i] for j in range(i + 1, k + 1))
        N.append(Cu @ Qi @ Bu)
    # block controllable canonical form of N(s)/d_R(s) (strictly proper) and of R(s) I_q (biproper)
    d = dR[::-1]  # d_j, d_k = 1
    Ac = np.zeros((k * q_, k * q_))
    for i in range(k - 1):
        Ac[i * q_:(i + 1) * q_, (i + 1) * q_:(i + 2) * q_] = np.eye(q_)
    for j in range(k):
        Ac[(k - 1) * q_:, j * q_:(j + 1) * q_] = -d[j] * np.eye(q_)
    Bc = np.zeros((k * q_, q_))
    Bc[(k - 1) * q_:] = np.eye(q_)
    Cn = np.hstack(N)
    # R(s) = 1 + (n_R − d_R)(s)/d_R(s): numerator coefficients of s^j, j < k
    diff = (c - d)[:k]
    Cr = np.hstack([diff[j] * np.eye(q_) for j in range(k)])
    # stable part and D go through R(s) on the input side: R(s) I_q then (A_s, B_s, C_s, D)
    # r = C_u Q B_u/d_R · v + [C_s (sI − A_s)^{-1} B_s + D] · (R v);  R v = Cr ξ + v, ξ' = Ac ξ + Bc v
    ns = n - k
    Abig = np.block([[Ac, np.zeros((k * q_, ns))], [Bs @ Cr, A22]])
    Bbig = np.vstack([Bc, Bs])
    Cbig = np.hstack([Cn + D @ Cr, Cs])
    return SS(Abig, Bbig, Cbig, D, gen.ts)


def _frequency_grid(plant, gen: SS, npts: int) -> np.ndarray:
    """ω [rad/s] of a log grid: on the upper unit circle z = e^{jθ}, θ = ω t_s ∈ [1e-3, 0.999 π] (discrete;
    in normalised frequency, since next to z = 1 the shift-operator realisation of modes near z = 1 loses
    ~ eps/θ² relative accuracy), or on the jω axis from 1e-3 × the slowest to 10 × the fastest plant and
    filter pole (continuous)."""
    if gen.discrete:  # each domain's own grid (see above)
        return np.logspace(-3, np.log10(0.999 * np.pi), npts) / gen.ts
    poles = np.abs(np.concatenate([plant.A.diagonal(), gen.poles(), np.linalg.eigvals(plant.A)]))
    hi = max(10.0, 10 * float(np.max(poles))) if poles.size else 10.0
    lo = 1e-3 * max(float(np.min(poles[poles > 0])) if np.any(poles > 0) else 1.0, 1e-3)
    return np.logspace(np.log10(lo), np.log10(hi), npts)


def diagonal_test(plant, gen: SS, faults, npts: int = 200) -> dict:
    """The leakage of the f → r transfer over a frequency grid (the jω axis, or the unit circle for a discrete
    filter): per fault j, its largest off-diagonal gain |R_ij| (i ≠ j) relative to its own diagonal gain |R_jj| —
    over the grid (``ratio``: max off-diagonal / min diagonal) and per frequency (``ratio_per_frequency``) — the
    largest over the faults. Column by column, so that faults in other units (f_j → c_j f_j scales column j) do not
    change it; ``max_off_diagonal`` and ``min_diagonal`` are over all entries."""
    from fdi_cli.model.internal import internal_form

    form = internal_form(plant, gen)
    fs = form.slices["f"].start
    Rf = form.system.columns([fs + f.column for f in faults])
    om = _frequency_grid(plant, gen, npts)
    G = Rf.at_frequencies(om)
    k = len(faults)
    absG = np.abs(G)
    mask = ~np.eye(k, dtype=bool)
    diag_j = np.stack([absG[:, j, j] for j in range(k)], axis=1)  # (points, k)
    off_j = np.where(mask[None], absG, 0.0).max(axis=1) if k > 1 else np.zeros_like(diag_j)  # per column j
    off, diag = float(off_j.max()), float(diag_j.min())
    lo = diag_j.min(axis=0)
    ratio = float(np.max(np.where(lo > 0, off_j.max(axis=0) / np.maximum(lo, 1e-300), np.inf)))
    perw = float(np.max(off_j / np.maximum(diag_j, 1e-300)))
    return {"max_off_diagonal": off, "min_diagonal": diag, "ratio": ratio,
            "ratio_per_frequency": perw, "omega_range": [float(om[0]), float(om[-1])], "points": npts}


def _alg_13_3_prechecks(plant, faults) -> dict:
    """The existence conditions of Alg. 13.3 (m ≥ k_f, rank G_yf = k_f, F_iso left invertible), refused with the
    failed one; returns :func:`prechecks`."""
    pre = prechecks(plant, faults)
    kf, m = pre["k_f"], pre["m"]
    if not pre["m_ge_kf"]:
        raise MethodNotApplicable(METHOD, f"m = {m} < k_f = {kf}: at most m faults can be isolated (Ding 2008, "
                                  "Cor. 13.1); use fault-subsets, dos or gos")
    if not pre["pfis_exists"]:
        raise MethodNotApplicable(METHOD, f"rank G_yf = {pre['rank_Gyf']} < k_f = {kf}: perfect fault isolation does "
                                  "not exist (Ding 2008, Thm 13.1/13.2)")
    if not pre["F_iso_left_invertible"]:
        raise MethodNotApplicable(METHOD, f"F_iso is not left invertible (rank {pre['F_iso_rank']} < k_f = {kf}, "
                                  f"ρ = {pre['rho']}): Alg. 13.3 does not apply (Ding 2008, Lemma 13.1 / Thm 13.8)")
    return pre


def _pole_sets_and_gains(rho, opts: dict, dom: TimeDomain) -> tuple[list, np.ndarray]:
    """The roots of each p_i (ρ_i of option ``poles``, or one repeated; default the image of s = −2) and the
    μ_i (1, or p_i at DC for ``gain: dc``), times option ``mu`` (Alg. 13.3 Step 1)."""
    pole = opts.get("poles")
    base = np.asarray(pole if pole is not None else dom.from_continuous_poles([-2.0]), complex)
    pole_sets = []
    for r in rho:
        if r == 0:
            pole_sets.append(np.zeros(0))
        elif base.size >= r:
            pole_sets.append(base[:r])
        else:
            pole_sets.append(np.full(r, base[0]))
    gain = opts.get("gain", "unit")
    mu = []
    for r, ps in zip(rho, pole_sets):
        if gain == "dc" and r > 0:
            mu.append(float(np.real(np.polyval(_poly_from_poles(ps), dom.dc))))
        else:
            mu.append(1.0)
    return pole_sets, np.asarray(mu) * float(opts.get("mu", 1.0))


def _with_postfilter(gen: SS, unstable, opts: dict, dom: TimeDomain, scale: float, checks: dict, notes: list,
                     warnings: list, p: str) -> SS:
    """The stabilising post-filter R(p) of eq. (13.43) / Example 13.4 for the unstable transmission zeros that are
    eigenvalues of A − LC (option ``postfilter_poles``, default one pole per zero), or the refusal with
    ``postfilter: off``; ``p`` is the domain's variable (s or z) for the note."""
    if opts.get("postfilter", "auto") == "off":
        raise MethodNotApplicable(METHOD, "the isolation filter is unstable: transmission zeros "
                                  f"{np.round(unstable, 6).tolist()} of (A, E_f, C, F_f) are eigenvalues of "
                                  "A − LC (Ding 2008, Thm 13.8); use postfilter: auto")
    pp = opts.get("postfilter_poles")
    pp = _default_postfilter_poles(unstable, dom.ts) if pp is None else np.asarray(pp, complex)
    if pp.size != unstable.size:
        raise option_error(opts, "postfilter_poles", f"expected {unstable.size} values (one per unstable "
                           "transmission zero)")
    gen = stabilising_postfilter(gen, unstable, pp)
    checks["postfilter"] = {"zeros": [[float(z.real), float(z.imag)] for z in unstable],
                            "poles": [[float(z.real), float(z.imag)] for z in pp]}
    zk, ak = (np.round(np.real_if_close(x), 4).tolist() for x in (unstable, pp))
    notes.append(f"stabilising post-filter R({p}) = Π({p} − z_k)/Π({p} − a_k) · I with z_k = {zk}, a_k = {ak} "
                 f"(Ding 2008, eq. 13.43, Example 13.4): r_i = R({p}) t_i({p}) f_i")
    if np.any(np.abs(unstable - dom.dc) < 1e-9 * scale):
        warnings.append(f"the post-filter has a zero at {dom.dc_label}: the residuals do not respond to "
                        "constant faults in steady state (only to their changes)")
    return gen


def _check_diagonal(plant, gen: SS, faults, checks: dict) -> None:
    """Thm 13.8's promise measured on the composition with the plant: f → r diagonal over the frequency grid
    (per frequency when a post-filter is used)."""
    dt = diagonal_test(plant, gen, faults)
    checks["diagonal_test"] = dt
    crit, tol = ((dt["ratio_per_frequency"], defaults["postfilter_diagonal_rtol"]) if "postfilter" in checks
                 else (dt["ratio"], defaults["diagonal_rtol"]))
    dt["criterion"] = {"value": crit, "tol": tol}
    if crit > tol:
        raise NumericsError(f"{METHOD}: f → r is not diagonal (largest off-diagonal gain {dt['max_off_diagonal']:.2e} "
                            f"vs smallest diagonal gain {dt['min_diagonal']:.2e})")


def design_isolation_filter(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 13.3 / Thm 13.8 (generalised fault isolation filter), corrected (α_k = −c_k, +α companion column, F_iso⁺ for the printed inverse), Thm 13.4's free part
    for m > k_f, and the stabilising post-filter of eq. (13.43) / Example 13.4; continuous or discrete
    time (the domain-specific pieces as in the module docstring)."""
    faults = selected_faults(plant, opts.get("faults"))
    if not faults:
        raise MethodNotApplicable(METHOD, "no additive faults to isolate")
    pre = _alg_13_3_prechecks(plant, faults)
    kf = pre["k_f"]
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    cols = [f.column for f in faults]
    Ef, Ff = plant.Ef[:, cols], plant.Ff[:, cols]
    rho, Fiso = pre["rho"], pre["F_iso"]
    dom = TimeDomain.of(plant.discrete, plant.ts)
    for name in ("poles", "free_poles", "postfilter_poles"):
        _require_stable(opts.get(name), name, dom)
    pole_sets, mu = _pole_sets_and_gains(rho, opts, dom)
    L, V, T, free_how = _normalised_gains(plant, Ef, Ff, rho, Fiso, pole_sets, mu, opts.get("free_poles"))
    gen = SS(A - L @ C, np.hstack([B - L @ D, L]), -V @ C, np.hstack([-V @ D, V]), dom.ts)
    lam = np.linalg.eigvals(A - L @ C)
    unstable = lam[unstable_mask(lam, dom.discrete, scale=_scale(A))]
    p = "z" if dom.discrete else "s"
    warnings, notes = [], []
    checks = {"prechecks": pre, "free_gain": free_how, "eig_A_minus_LC": [[float(z.real), float(z.imag)] for z in lam],
              "mu": mu.tolist(), "p_i": [np.real(_poly_from_poles(ps)).tolist() for ps in pole_sets]}
    matrices = {"L": L, "V": V, "F_iso": Fiso, "T": T}
    if unstable.size:
        gen = _with_postfilter(gen, unstable, opts, dom, _scale(A), checks, notes, warnings, p)
    if not gen.is_stable():
        raise NumericsError(f"{METHOD}: the filter is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    _check_diagonal(plant, gen, faults, checks)
    tr = []
    for f, r, ps, u in zip(faults, rho, pole_sets, mu):
        tr.append(f"r_{f.name} = {u:g} f_{f.name}" if r == 0 else
                  f"r_{f.name} = {u:g}/p({p}) f_{f.name}, p({p}) = " + " ".join(f"{c:+.6g}" for c in _poly_from_poles(ps)))
    checks["diagonal_transfer"] = tr
    others = [f.name for f in plant.faults if f.additive and f.name not in pre["faults"]]
    if others:
        warnings.append(f"faults {others} are not part of the isolation filter; they may reach every residual")
    names = tuple(f"r_{f.name}" for f in faults)
    groups = tuple((i,) for i in range(kf))
    sig = {f.name: tuple(int(i == j) for i in range(kf)) for j, f in enumerate(faults)}
    rg = ResidualGenerator(gen, METHOD, opts, names, matrices, groups=groups, signatures=sig)
    return DesignResult(rg, checks=checks, warnings=warnings, notes=notes)


OPTIONS = Map({
    "faults": F(List(Str(), doc="faults to isolate, in order (default: all additive faults); k_f ≤ m")),
    "poles": F(Poles("roots of every p_i(s) (ρ_i values, or one value repeated); default [-2] as in Examples "
                     "13.2–13.3; discrete plants: roots of p_i(z) in the unit disc, default e^{-2 t_s}")),
    "gain": F(Str(enum=["unit", "dc"], doc="μ_i = 1 (book) or μ_i = p_i(0), discrete p_i(1) (unit DC gain of "
                  "r_i/f_i)"), default="unit"),
    "mu": F(Num(exclusive_minimum=0, doc="common scaling of all μ_i"), default=1.0),
    "free_poles": F(Poles("eigenvalues assigned by the free part of L when m > k_f (n − Σρ_i minus the fixed "
                          "zeros); default: Riccati gain with the default filter weights (as fdf)")),
    "postfilter": F(Str(enum=["auto", "off"], doc="stabilising post-filter for unstable transmission zeros "
                        "(Example 13.4); off: refuse unstable filters"), default="auto"),
    "postfilter_poles": F(Poles("poles of the post-filter R(s), one per unstable zero (Example 13.4: [-1, -3]); "
                                "discrete plants: poles of R(z) in the unit disc")),
})


def fault_count_defect(plant, exact: bool = False, source: str = "Cor. 13.1") -> str | None:
    """applies() of the isolation and identification filters: additive faults, k_f ≤ m (Ding 2008, Cor. 13.1;
    ``exact``: k_f = m, e.g. Thm 13.7); the reason names the option that selects fewer faults."""
    kf = sum(1 for f in plant.faults if f.additive)
    if not kf:
        return "no additive faults declared"
    if kf > plant.m or (exact and kf != plant.m):
        rel = "≠" if exact else ">"
        return (f"k_f = {kf} {rel} m = {plant.m} (Ding 2008, {source}); select "
                f"{'m' if exact else 'fewer'} faults with option faults")
    return None


METHODS = [Method(
    name=METHOD,
    invariance=(f"{WRITING_FREE} (rows compared one by one: r_i = mu_i f_i): F_iso^+ is weighted by R^-1, the "
                "free part uses the Q^-1-orthogonal complement of range T and the default filter weights "
                "(identity weights only when that Riccati equation does not verify, stated in the checks)"),
    section="Ding 2008, Sec. 13.3.3 (Alg. 13.3, Thm 13.8; Thm 13.4 for F_f = 0)",
    summary="fault isolation filter: FDF with diagonal f → r (r_i = μ_i f_i or μ_i/p_i(s) f_i, p_i(z) in "
            "discrete time), stabilising post-filter for unstable zeros",
    options=OPTIONS,
    conditions="m ≥ k_f, rank G_yf = k_f, F_iso left invertible; stable if the transmission zeros of "
               "(A, E_f, C, F_f) are stable, LHP or inside the unit disc (else post-filter)",
    applies=fault_count_defect,
    design=design_isolation_filter,
    priority=2,
)]
