"""More fault isolation schemes of Ding 2008, Ch. 13.

Methods
-------
* ``isolation-parity`` — the algebraic (parity-space) approach of Sec. 13.4 (Thm 13.9, Alg. 13.4):
  a bank of k_f minimum-order residual generators, generator i built from a parity vector v^i with
  v^i [H_o,s_i  H^i_f,s_i] = 0 and v^i H̄^i_f,s_i ≠ 0 (the parity condition v H_o,s = 0 that the
  printed algorithm omits is imposed; a pure sensor fault f_j among the decoupled ones forces the
  weights of y_j to zero, so y_j is left out of the parity space and the vector has exact zeros
  there rather than rounding noise, :func:`sensor_outputs`), i.e. r^i is decoupled
  from every selected fault except f_i (and from d, when possible) and sensitive to f_i. The
  smallest order s_i is taken (Alg. 6.15 in spirit: on a balanced, time-scaled copy of the plant),
  and each vector is realised recursively as a diagnostic observer (Step 2b/3, Thm 5.12 mapping
  L^i = −[v_0; …; v_{s−1}] − g v_s) with the stable companion poles of option ``poles``.
  Signature table: I (plus whatever unselected faults do, measured).
* ``isolation-freq`` — the frequency-domain approach of Sec. 13.2 (Alg. 13.1, with Alg. 6.3): R(p)
  with R M̂_u G_yf = diag(t_i) on the FDF residual (gain L), r = R(p)(y − ŷ). Alg. 6.3's row interchanges
  give k_f pivot rows Π; the division-free Gauss–Jordan elimination on S = Π N̂_f ends at
  the adjugate of S times one scalar factor per row, which is removed: R = φ adj(S) Π, computed exactly
  from values on the unit circle (see :func:`freq_postfilter`). The book's transfer-function arithmetic
  with a minreal after every step (Remark 13.2) is not used: its realisations grow to hundreds of states
  for n ≤ 6, k_f = 3, and the minreal then removes modes that are not exactly cancelled.
  A pure sensor fault f_j (F_f e = e_j) is decoupled by the cancellation R_i M̂_u e_j = 0 inside the
  generator; it is verified on the factors, relative to |R_i| |M̂_u e_j| (:func:`sensor_cancellation`:
  the composed check sees only R_y e_j and reads its rounding against a 1e-6 floor), and then y_j is
  disconnected from residual i (zero B and D columns: that transfer is exactly zero, the others unchanged).

Both return a bank (``groups``: one residual per fault, ``signatures`` measured from the composition
with the plant and checked against the declared identity structure, decoupled faults ≤ 1e-8
relative, via :func:`fdi_cli.design.isolation.banks._finish`). Both need m ≥ k_f (Cor. 13.1) and
rank G_yf = k_f (Thm 13.1); with more faults than outputs (every benchmark) select k_f ≤ m faults
with option ``faults`` — the others stay in the signature table as measured.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.design.common import outputs_and_additive_faults
from fdi_cli.design.isolation.banks import (
    _finish,
    _Scaled,
    additive_plant,
    decoupled_residual,
    without_disturbances,
)
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import expect_count
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, List, Map, Num, Poles, Str

PARITY = "isolation-parity"
FREQ = "isolation-freq"


def _select(plant, names, method):
    """The faults to isolate, with the PFIs existence checks Cor. 13.1 (m ≥ k_f) and Thm 13.1."""
    from fdi_cli.design.isolation.filter import selected_faults
    from fdi_cli.numerics.zeros import normal_rank

    fs = selected_faults(plant, names, method)
    if not fs:
        raise MethodNotApplicable(method, "no additive faults declared")
    kf, m = len(fs), plant.m
    if kf > m:
        raise MethodNotApplicable(method, f"k_f = {kf} > m = {m}: at most m faults can be isolated perfectly "
                                  "(Ding 2008, Cor. 13.1); select ≤ m faults with option 'faults' or use "
                                  "fault-subsets")
    cols = [f.column for f in fs]
    rk = normal_rank((plant.A, plant.Ef[:, cols], plant.C, plant.Ff[:, cols])).rank
    if rk < kf:
        raise MethodNotApplicable(method, f"rank G_yf = {rk} < k_f = {kf} for faults {[f.name for f in fs]}: "
                                  "not structurally isolable (Ding 2008, Thm 13.1 / 13.2)")
    return fs, rk


# ---- Sec. 13.4, Alg. 13.4 ---------------------------------------------------------------------------

def design_isolation_parity(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.4, Thm 13.9 and Alg. 13.4: bank of minimum-order parity residual generators,
    r^i decoupled from f_j (j ≠ i) and sensitive to f_i, realised as diagnostic observers (Thm 5.12)."""
    method = PARITY
    pa = additive_plant(plant)
    fs, rk = _select(pa, opts.get("faults"), method)
    dd = opts.get("decouple_disturbances", "auto")
    max_order = opts.get("max_order")
    max_order = int(max_order) if max_order is not None else None
    poles = opts.get("poles")
    notes, warnings = [], []

    def bank(work, use_d):
        systems, orders, dims, dec = [], [], [], {}
        for i, f in enumerate(fs):
            others = [g.column for g in fs if g.name != f.name]
            drop = sensor_outputs(work, others)
            sub = without_outputs(work, drop)
            rest = [c for c in others if c not in drop.values()]
            E = np.hstack([sub.Ed, sub.Ef[:, rest]]) if use_d else sub.Ef[:, rest]
            Fm = np.hstack([sub.Fd, sub.Ff[:, rest]]) if use_d else sub.Ff[:, rest]
            targets = [(f.name, sub.Ef[:, [f.column]], sub.Ff[:, [f.column]])]
            ps = None
            if poles is not None:
                sc = _Scaled(sub, [(E, Fm)] + [(e, ff) for _, e, ff in targets])
                ps = np.asarray(poles, complex) / sc.alpha  # α = 1 in discrete time (no time scaling)
            try:
                out = _decoupled(sub, E, Fm, targets, method, ps, int(opts.get("seed", 0)) + i, max_order)
            except MethodNotApplicable as exc:
                raise MethodNotApplicable(method, f"residual for {f.name}: {exc.condition}") from None
            out["system"] = with_unused_outputs(out["system"], sorted(drop), work.m, work.ku)
            if not out["visible"].get(f.name):
                raise MethodNotApplicable(method, f"no parity vector decoupled from {[g.name for g in fs if g is not f]}"
                                          + (" and d" if use_d else "") + f" sees {f.name} up to order "
                                          f"{max_order if max_order is not None else work.n + 1} (Ding 2008, Thm 13.9: "
                                          "rank[H_o,s H^i_f,s H̄^i_f,s] > rank[H_o,s H^i_f,s] for some s)")
            systems.append(out["system"])
            orders.append(out["order"])
            dims.append(out["parity_dim"])
            dec[i] = (others, list(range(work.kd)) if use_d else [])
        return systems, orders, dims, dec

    work = pa if (pa.kd and dd != "no") else without_disturbances(pa)
    use_d = work.kd > 0
    try:
        systems, orders, dims, dec = bank(work, use_d)
    except MethodNotApplicable as exc:
        if not (use_d and dd == "auto"):
            raise
        notes.append(f"d cannot be decoupled together with the other faults ({exc.condition}); the residuals are "
                     "decoupled from faults only (PFIUID needs rank[G_yf G_yd] = k_f + rank G_yd, Thm 13.3)")
        work, use_d = without_disturbances(pa), False
        systems, orders, dims, dec = bank(work, False)
    names = [f"r_{f.name}" for f in fs]
    groups = [(i,) for i in range(len(fs))]
    matrices = {}
    for i, s in enumerate(systems):
        matrices[f"G_{i + 1}"] = s.A
        matrices[f"L_{i + 1}"] = s.B
    checks = {"scheme": "parity-space bank (Alg. 13.4)", "orders": orders, "parity_space_dims": dims,
              "rank_Gyf": rk, "disturbances_decoupled": use_d,
              "observer_eigenvalues": {names[i]: [[float(z.real), float(z.imag)] for z in s.poles()]
                                       for i, s in enumerate(systems)}}
    notes.append("residual r_i = v^i (y_s − H_u,s u_s) realised as a diagnostic observer "
                 "ż = G z + H u + L y, r = v y − w z − v D u (Thm 13.9, Alg. 13.4 Steps 2b–3; Thm 5.12)")
    if not use_d and pa.kd:
        warnings.append("the disturbances are not decoupled: they reach every residual (thresholds must cover them)")
    res = _finish(plant, pa, systems, groups, names, method, opts, matrices, checks, notes, warnings, dec)
    _check_identity(res, fs, method)
    return res


def sensor_outputs(plant, cols) -> dict:
    """The outputs of the pure sensor faults among the fault columns ``cols``: {output index j: column}
    for every column with E_f e = 0 and F_f e = e_j (Ding 2008, Sec. 13.5.1: a sensor fault f_j enters
    through y_j alone)."""
    from fdi_cli.design.isolation.banks import _pure_sensor_rows

    rows = {c: _pure_sensor_rows(plant, [c]) for c in cols}
    return {r[0]: c for c, r in rows.items() if r is not None}


def without_outputs(plant, rows):
    """The plant without the outputs ``rows`` (C, D, F_d, F_f rows, names and R_v)."""
    keep = [i for i in range(plant.m) if i not in set(rows)]
    rv = None if plant.Rv is None else np.asarray(plant.Rv)[np.ix_(keep, keep)]
    return replace(plant, C=plant.C[keep], D=plant.D[keep], Fd=plant.Fd[keep], Ff=plant.Ff[keep], Rv=rv,
                   outputs=tuple(plant.outputs[i] for i in keep) if plant.outputs else plant.outputs)


def with_unused_outputs(system: SS, rows, m: int, ku: int) -> SS:
    """A generator [u; y_kept] → r extended to [u; y] → r with exactly zero columns for the outputs ``rows``
    (sorted) that it does not read."""
    keep = [i for i in range(m) if i not in set(rows)]
    idx = list(range(ku)) + [ku + i for i in keep]
    B, D = np.zeros((system.n, ku + m)), np.zeros((system.n_outputs, ku + m))
    B[:, idx], D[:, idx] = system.B, system.D
    return SS(system.A, B, system.C, D, system.ts)


def _decoupled(work, E, Fm, targets, method, poles_scaled, seed, max_order):
    if poles_scaled is not None:
        # Example 13.5 convention: an order-s generator uses the last s of the given poles
        k = poles_scaled.size
        first = decoupled_residual(work, E, Fm, targets, method, seed=seed, max_order=max_order)
        s = first["order"]
        if s > k:
            raise MethodNotApplicable(method, f"option poles has {k} values; the order-{s} generator needs {s}")
        if s == 0:
            return first
        return decoupled_residual(work, E, Fm, targets, method, poles_scaled=poles_scaled[k - s:], seed=seed,
                                  max_order=max_order)
    return decoupled_residual(work, E, Fm, targets, method, seed=seed, max_order=max_order)


def _check_identity(res, fs, method):
    """The selected faults' measured signature must be the declared identity (fault i fires group i only)."""
    sig = res.generator.signatures
    bad = []
    for i, f in enumerate(fs):
        want = tuple(int(j == i) for j in range(len(fs)))
        if sig[f.name] != want:
            bad.append(f"{f.name}: declared {want}, measured {sig[f.name]}")
    if bad:
        raise NumericsError(f"{method}: measured signatures differ from the declared ones: " + "; ".join(bad))
    res.checks["declared_signatures"] = {f.name: [int(j == i) for j in range(len(fs))] for i, f in enumerate(fs)}


# ---- Sec. 13.2, Alg. 13.1 -----------------------------------------------------------------------------

def _rms_scales(Sv):
    """Row (output) and column (fault) RMS magnitudes of N̂_f over the sample points (1 where zero)."""
    rn = np.sqrt(np.mean(np.abs(Sv) ** 2, axis=(0, 2)))
    cn = np.sqrt(np.mean(np.abs(Sv) ** 2, axis=(0, 1)))
    return np.where(rn > 0, rn, 1.0), np.where(cn > 0, cn, 1.0)


def _pivot_rows(Sn, k):
    """The k_f rows of N̂_f that Alg. 6.3's row interchanges keep as pivot rows: the k_f-subset whose
    k_f×k_f block of the equilibrated N̂_f (values Sn on the sample points) is best conditioned
    (geometric mean of σ_min/σ_max over the points)."""
    import itertools

    best, score = None, -np.inf
    for rows in itertools.combinations(range(Sn.shape[1]), k):
        sv = np.linalg.svd(Sn[:, list(rows), :], compute_uv=False)
        sc = float(np.mean(np.log(np.maximum(sv[:, -1] / np.maximum(sv[:, 0], 1e-300), 1e-300))))
        if sc > score:
            best, score = list(rows), sc
    return best


def _rosenbrock_cofactors(p, Ao, Bf, C, Ff):
    """Q(p) = a(p) adj(S(p)) for S = F_f + C (pI − Ao)^{-1} B_f (k × k), a = det(pI − Ao), entrywise:
    Q_ij = (−1)^{i+j} det of the Rosenbrock matrix [pI − Ao, −B_f; C, F_f] (Thm 13.2) without its output
    row n + j and fault column n + i. Polynomials of degree ≤ n, each computed by its own LU (relative
    accuracy per entry; no pole–zero cancellation)."""
    n, k = Bf.shape
    M = np.zeros((p.size, n + k, n + k), complex)
    M[:, :n, :n] = p[:, None, None] * np.eye(n) - Ao
    M[:, :n, n:] = -Bf
    M[:, n:, :n] = C
    M[:, n:, n:] = Ff
    Q = np.empty((p.size, k, k), complex)
    for i in range(k):
        cc = [c for c in range(n + k) if c != n + i]
        for j in range(k):
            rr = [r for r in range(n + k) if r != n + j]
            Q[:, i, j] = (-1) ** (i + j) * np.linalg.det(M[:, rr][:, :, cc])
    return Q


def _cayley_points(n, discrete, beta):
    """K ≥ 4(n + 1) points z_q on the unit circle (half-step offset, z ≠ −1) and the matching points
    p_q of the plant's domain: p = z (discrete) or the Cayley image p = β(z − 1)/(z + 1) on the jω-axis."""
    K = max(32, 4 * (n + 1))
    z = np.exp(2j * np.pi * (np.arange(K) + 0.5) / K)
    # the FIR variable is z itself in discrete time, the Cayley image of s in continuous time (a different map)
    return z, (z if discrete else beta * (z - 1) / (z + 1))


def _fir_row(h, discrete, beta, ts):
    """SS realisation of R_i(z) = h_0 + Σ_{k=1..δ} h_k z^{-k} (rows h_k): observable shift form; for
    continuous time mapped back through z = (β + s)/(β − s) (inverse Cayley / bilinear map)."""
    d = h.shape[0] - 1
    N = np.eye(d, k=1)
    Bd, Cd, Dd = h[1:], np.eye(1, d), h[:1]
    if discrete or d == 0:  # the shift form is the filter; in continuous time it is mapped back (inverse Cayley)
        return SS(N, Bd, Cd, Dd, ts)
    Ji = np.linalg.inv(np.eye(d) + N)  # (I + A_d)^{-1}: unit upper triangular, entries ±1
    rt = np.sqrt(2.0 * beta)
    return SS(beta * Ji @ (N - np.eye(d)), rt * Ji @ Bd, rt * Cd @ Ji, Dd - Cd @ Ji @ Bd, None)


def freq_postfilter(Ao, Bf, C, Ff, discrete: bool, ts):
    """Alg. 13.1 (Ding 2008, Sec. 13.2, with Alg. 6.3) for N̂_f = M̂_u G_yf = F_f + C (pI − Ao)^{-1} B_f
    (m × k_f): R(p) with R N̂_f = diag(t_i).

    Alg. 6.3's row interchanges pick k_f pivot rows Π (S = Π N̂_f square, det S ≢ 0). The division-free
    Gauss–Jordan elimination of S ends at W S = diag(t_i) with W = diag(t_i / det S) adj(S): every row is the
    adjugate row times a scalar factor (the product of the earlier pivots, which the book's division-free
    back substitution accumulates and which makes the order grow, Remark 13.2). Removing
    it, R_i = φ_i adj(S)_i Π, t_i = φ_i det S. adj(S) = Q(p)/a(p), a = det(pI − Ao), Q the Rosenbrock
    cofactors (:func:`_rosenbrock_cofactors`, degree δ_i ≤ n in row i); the free scalar unit
    φ_i = a/d_i ∈ RH∞ with d_i = (p + β)^δ_i (continuous) or z^δ_i (discrete) makes R_i = Q_i/d_i an FIR
    filter of degree δ_i in the Cayley variable z, whose coefficients are the exact DFT of Q_i/d_i on the
    unit circle. δ_i is the smallest degree whose DFT tail vanishes (≤ the fir_tail_rtol tolerance for every entry): a
    smaller one leaves R_i improper, i.e. with a pole at z = −1. No transfer-function products are formed
    and no minreal is needed. N̂_f is equilibrated first (balanced state, outputs and faults scaled to unit
    RMS: R = D_c adj(D_r S D_c) D_r is a valid R as well); t_i is scaled to unit peak gain on the points.

    Returns (rows: list of SS [r0 → r_i], pivot rows, β, DFT tails)."""
    from fdi_cli.numerics.balancing import system_balance

    n = Ao.shape[0]
    m, k = Ff.shape
    Ao, Bf, C, _ = system_balance(Ao, Bf, C)
    # β: the geometric mean of |λ(Ao)|, so that the Cayley points resolve the FDF's time scale
    lam = np.abs(np.linalg.eigvals(Ao))
    # β, the Cayley map and d_i = (p + β)^δ_i are the continuous-time construction; discrete time uses z itself
    beta = 1.0 if discrete or n == 0 else float(np.exp(np.mean(np.log(np.maximum(lam, 1e-300)))))
    z, p = _cayley_points(n, discrete, beta)
    Sv = SS(Ao, Bf, C, Ff, ts).freqresp(p)  # (K, m, k)
    rs, cs = _rms_scales(Sv)
    rows = _pivot_rows(Sv / rs[None, :, None] / cs[None, None, :], k)
    if k == 1:  # adj of a 1×1 block is 1: R = Π (the pivot row), t = its entry
        return [SS(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((1, 0)), np.eye(m)[rows], ts)], rows, beta, [0.0]
    Dr = 1.0 / rs[rows]
    Q = _rosenbrock_cofactors(p, Ao, Bf / cs[None, :], C[rows] * Dr[:, None], Ff[rows] * Dr[:, None] / cs[None, :])
    Q = Q * Dr[None, None, :]  # R = D_c adj(D_r S D_c) D_r; the row factor D_c is absorbed by the t_i scaling
    d1 = p + (0.0 if discrete else beta)
    zk = z[:, None] ** np.arange(z.size)[None, :]
    out, tails = [], []
    for i in range(k):
        for deg in range(n + 1):
            vals = Q[:, i, :] / d1[:, None] ** deg
            h = np.einsum("qj,qk->kj", vals, zk) / z.size  # R(z) = Σ h_k z^{-k}  ⇒  h_k = mean_q R(z_q) z_q^k
            sc = np.maximum(np.max(np.abs(h), axis=0), 1e-300)
            tail = float(np.max(np.maximum(np.max(np.abs(h[deg + 1:]), axis=0), np.max(np.abs(h.imag), axis=0)) / sc))
            if tail <= defaults["fir_tail_rtol"]:
                break
        else:
            raise NumericsError(f"{FREQ}: φ adj(S) is no degree-≤{n} FIR in the Cayley variable (relative DFT tail "
                                f"{tail:.1e} > {defaults['fir_tail_rtol']:g}): A − LC or N̂_f too badly conditioned")
        t_peak = float(np.max(np.abs(np.einsum("qj,qj->q", vals, Sv[:, rows, i]))))
        hm = np.zeros((deg + 1, m))
        hm[:, rows] = h.real[:deg + 1] / t_peak
        out.append(_fir_row(hm, discrete, beta, ts))
        tails.append(tail)
    return out, rows, beta, tails


def sensor_cancellation(plant, Ao, L, row: SS, outputs: dict, method: str) -> dict:
    """Verify R_i M̂_u e_j = 0 for the pure sensor faults f_j (on outputs y_j) that residual i decouples.

    Such a fault enters the generator directly (G_yf e = e_j), so the cancellation that decouples it is not a
    product with the plant but the product of the post-filter R_i with the FDF's transfer M̂_u e_j inside the
    generator. :func:`~fdi_cli.model.internal.relative_transfer` of the composed generator sees only the
    product R_y e_j and falls back to its floor 10⁻⁶ ‖R_y‖‖G‖, i.e. it reads rounding noise of 10⁻¹⁴ relative
    as 10⁻⁸. Here the same measure is applied to the factors: R_i composed with the plant seen through the FDF
    (error coordinates e = x − x̂: ė = (A − LC) e + (E_f − L F_f) f, r₀ = C e + F_f f), i.e. relative to the
    uncancelled terms |R_i| |M̂_u e_j|.

    Parameters
    ----------
    plant : Plant
        The plant with its additive faults.
    Ao, L : ndarray
        A − LC and the FDF gain L.
    row : SS
        The post-filter R_i, r₀ (m) → r_i.
    outputs : dict
        {output index j: fault column} of the sensor faults to check (:func:`sensor_outputs`).
    method : str
        The method name for the error.

    Returns
    -------
    dict
        {fault name: relative transfer}.

    Raises
    ------
    NumericsError
        If a relative transfer exceeds the decoupling_rtol default.
    """
    from fdi_cli.model.internal import relative_transfer

    if not outputs:
        return {}
    n, ku = plant.n, plant.ku
    seen = replace(plant, A=Ao, B=np.zeros((n, ku)), D=np.zeros((plant.m, ku)), Ed=plant.Ed - L @ plant.Fd,
                   Ef=plant.Ef - L @ plant.Ff)
    filt = SS(row.A, np.hstack([np.zeros((row.n, ku)), row.B]), row.C, np.hstack([np.zeros((1, ku)), row.D]),
              row.ts)
    names = {f.column: f.name for f in plant.additive_faults}
    out = {names[c]: relative_transfer(seen, filt, "f", [c]) for c in outputs.values()}
    worst = max(out.values())
    if worst > defaults["decoupling_rtol"]:
        raise NumericsError(f"{method}: a sensor fault is not cancelled by R_i M̂_u (relative transfer {worst:.2e} > "
                            f"{defaults['decoupling_rtol']:g})")
    return out


def without_inputs(system: SS, cols) -> SS:
    """The system with the input columns ``cols`` disconnected (zero B and D columns): their transfer becomes
    exactly zero, the other columns' transfers are unchanged."""
    B, D = system.B.copy(), system.D.copy()
    B[:, list(cols)], D[:, list(cols)] = 0.0, 0.0
    return SS(system.A, B, system.C, D, system.ts)


def design_isolation_freq(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.2, Alg. 13.1 (with Alg. 6.3): R(p) with R M̂_u G_yf = diag(t_i), computed as the
    division-free Gauss–Jordan result on the pivot rows with its scalar row factors removed (R = φ adj(S) Π,
    see :func:`freq_postfilter`)."""
    from fdi_cli.design.isolation.filter import diagonal_test
    from fdi_cli.design.observer_parity.fdf import default_filter_weights, placed_or_riccati_gain
    from fdi_cli.numerics.statespace import series

    method = FREQ
    pa = additive_plant(plant)
    fs, rk = _select(pa, opts.get("faults"), method)
    A, B, C, D = pa.A, pa.B, pa.C, pa.D
    n, m = pa.n, pa.m
    cols = [f.column for f in fs]
    Ef, Ff = pa.Ef[:, cols], pa.Ff[:, cols]
    dom = TimeDomain.of(pa.discrete, pa.ts)
    ts = dom.ts
    expect_count(opts, "poles", n, "the observer order n")
    L, how = placed_or_riccati_gain(A, C, opts.get("poles"), pa.discrete, method, default_filter_weights(pa),
                                    "the LCF M̂_u needs (C, A) detectable (Ding 2008, Sec. 13.2)")
    Ao = A - L @ C
    fdf = SS(Ao, np.hstack([B - L @ D, L]), -C, np.hstack([-D, np.eye(m)]), ts)
    if not fdf.is_stable():
        raise NumericsError(f"{method}: A − LC is not stable")
    # N̂_f = M̂_u G_yf = F_f + C (pI − A + LC)^{-1} (E_f − L F_f)
    Nf = SS(Ao, Ef - L @ Ff, C, Ff, ts)
    rows, piv, beta, tails = freq_postfilter(Ao, Ef - L @ Ff, C, Ff, pa.discrete, ts)
    systems, sensor_dec = [], {}
    for i, r in enumerate(rows):
        drop = sensor_outputs(pa, [g.column for g in fs if g.name != fs[i].name])
        sensor_dec[f"r_{fs[i].name}"] = sensor_cancellation(pa, Ao, L, r, drop, method)
        systems.append(without_inputs(series(fdf, r), [pa.ku + j for j in drop]))
    names = [f"r_{f.name}" for f in fs]
    groups = [(i,) for i in range(len(fs))]
    dec = {i: ([g.column for g in fs if g.name != f.name], []) for i, f in enumerate(fs)}
    orders = [r.n for r in rows]
    piv_names = [pa.outputs[i] for i in piv] if pa.outputs else piv
    checks = {"scheme": "frequency-domain PFIs (Alg. 13.1)", "fdf_gain": how, "rank_Gyf": rk,
              "pivot_outputs": piv_names, "postfilter_orders": orders, "dft_tail_relative": tails,
              "sensor_fault_cancellation_relative": sensor_dec}
    if len(fs) > 1:  # φ_i's denominator differs per domain (freq_postfilter)
        den = "z^δ_i" if pa.discrete else f"(p + β)^δ_i, β = {beta:.6g}"
        checks["postfilter_denominator"] = den
        notes = [f"R_i = φ_i adj(S)_i Π on the pivot outputs {piv_names} (S = Π M̂_u G_yf, φ_i = det(pI − A + LC)/"
                 f"{den}): the division-free Gauss–Jordan result of Alg. 13.1 with its scalar row factors removed; "
                 "t_i = c_i φ_i det S, c_i scaling t_i to unit peak gain",
                 f"R(p) rows of orders δ_i = {orders} on the FDF residual y − ŷ of order {n} (Ding 2008, Remark "
                 "13.2: the residual generator's order exceeds n)"]
    else:
        notes = [f"one fault: R selects the output {piv_names[0]} of the FDF residual (t = its entry of M̂_u G_yf)"]
    warnings = []
    p0 = np.array([dom.dc])
    t0 = [abs((r.freqresp(p0)[0] @ Nf.freqresp(p0)[0])[0, i]) for i, r in enumerate(rows)]
    blind = [f.name for f, v in zip(fs, t0) if v <= 1e-9]
    if blind:
        warnings.append(f"t_i has a zero at {dom.dc_label} for {blind}: constant faults are "
                        "not seen in steady state")
    res = _finish(plant, pa, systems, groups, names, method, opts, {"L": L}, checks, notes, warnings, dec)
    res.checks["decoupling_relative_max"] = max([res.checks["decoupling_relative_max"]]
                                                + [v for d in sensor_dec.values() for v in d.values()])
    _check_identity(res, fs, method)
    dt = diagonal_test(pa, res.generator.system, fs)
    res.checks["diagonal_test"] = dt
    dt["criterion"] = {"value": dt["ratio_per_frequency"], "tol": defaults["diagonal_rtol"]}
    if dt["ratio_per_frequency"] > defaults["diagonal_rtol"]:
        raise NumericsError(f"{method}: R M̂_u G_yf is not diagonal to {defaults['diagonal_rtol']:g}: largest off-diagonal gain / "
                            f"smallest diagonal gain at one frequency {dt['ratio_per_frequency']:.1e} on the grid "
                            f"{dt['omega_range']} (conditioning of the FDF and of the isolation"
                            + (f"; t_i vanishes at {dom.dc_label} for {blind}" if blind else "")
                            + "); try other FDF poles (option poles)")
    return res


# ---- registry -------------------------------------------------------------------------------------

_FAULTS = F(List(Str(), doc="faults to isolate (k_f ≤ m; default: all additive faults)"))

PARITY_OPTIONS = Map({
    "faults": _FAULTS,
    "decouple_disturbances": F(Str(enum=["auto", "yes", "no"],
                                   doc="decouple d too (auto: when the bank still exists, Thm 13.3)"),
                               default="auto"),
    "max_order": F(Num(integer=True, minimum=0, doc="largest parity order s_i searched (default n + 1)")),
    "poles": F(Poles("poles of the companion matrices G_i: an order-s_i generator uses the last s_i values "
                     "(Example 13.5: [-10, -20, -30, -40] gives (−30, −40) for s = 2); default: spread in "
                     "[−α, −1.5α], α the plant's time scale")),
    "seed": F(Num(integer=True, minimum=0, doc="seed of the parity-vector combinations"), default=0),
})

FREQ_OPTIONS = Map({
    "faults": _FAULTS,
    "poles": F(Poles("eigenvalues of A − LC of the FDF behind M̂_u (n values); default: Riccati gain "
                     "with the default filter weights (as fdf)")),
})


def _freq_applies(plant) -> str | None:
    return outputs_and_additive_faults(plant)


def _selection_needs(method: str):
    """needs(plant, options) of the two PFI banks: the checks of :func:`_select` (Cor. 13.1, Thm 13.1) on the
    faults option ``faults`` selects (all additive faults by default), before any design step."""
    def needs(plant, opts: dict) -> str | None:
        try:
            _select(additive_plant(plant), opts.get("faults"), method)
        except MethodNotApplicable as exc:
            return exc.condition
        return None

    return needs


METHODS = [
    Method(PARITY, "Ding 2008, Sec. 13.4 (Thm 13.9, Alg. 13.4)",
           "bank of minimum-order parity residual generators, r_i decoupled from the other selected faults "
           "(and d) and sensitive to f_i; signature table I", PARITY_OPTIONS,
           "k_f ≤ m selected faults with rank G_yf = k_f (Cor. 13.1, Thm 13.1); per fault a parity vector "
           "v [H_o,s H^i_f,s] = 0 with v H̄^i_f,s ≠ 0", outputs_and_additive_faults, design_isolation_parity, priority=1,
           needs=_selection_needs(PARITY)),
    Method(FREQ, "Ding 2008, Sec. 13.2 (Alg. 13.1, Alg. 6.3)",
           "frequency-domain PFIs: Gaussian elimination of M̂_u G_yf with transfer-function arithmetic, "
           "R M̂_u G_yf = diag(t_i)", FREQ_OPTIONS,
           "k_f ≤ m selected faults with rank G_yf = k_f (Thm 13.1); (C, A) detectable", _freq_applies,
           design_isolation_freq, priority=1, needs=_selection_needs(FREQ)),
]
