"""More fault isolation schemes of Ding 2008, Ch. 13 (Ch. 12–14 digest C13.4 and C13.9).

Methods
-------
* ``isolation-parity`` — the algebraic (parity-space) approach of Sec. 13.4 (Thm 13.9, Alg. 13.4):
  a bank of k_f minimum-order residual generators, generator i built from a parity vector v^i with
  v^i [H_o,s_i  H^i_f,s_i] = 0 and v^i H̄^i_f,s_i ≠ 0 (the parity condition v H_o,s = 0 that the
  printed algorithm omits is imposed, digest C13.9 / §5 lines 14191, 14205), i.e. r^i is decoupled
  from every selected fault except f_i (and from d, when possible) and sensitive to f_i. The
  smallest order s_i is taken (Alg. 6.15 in spirit: on a balanced, time-scaled copy of the plant),
  and each vector is realised recursively as a diagnostic observer (Step 2b/3, Thm 5.12 mapping
  L^i = −[v_0; …; v_{s−1}] − g v_s) with the stable companion poles of option ``poles``.
  Signature table: I (plus whatever unselected faults do, measured).
* ``isolation-freq`` — the frequency-domain approach of Sec. 13.2 (Alg. 13.1, with Alg. 6.3): row
  Gaussian elimination of M̂_u G_yf = N̂_f (FDF with gain L) with transfer-function arithmetic, then
  back substitution *without division* (digest C13.4 pitfall: row_j ← t̂_ii row_j − t_ji row_i, so
  R stays in RH∞), giving R(p) with R N̂_f = diag(t_i). The transfer functions are kept as state-space
  SISO systems (products = series, sums = parallel) and reduced by ``minreal`` after every operation
  (Remark 13.2); rows are rescaled by constants to keep the numbers O(1). r = R(p)(y − ŷ).

Both return a bank (``groups``: one residual per fault, ``signatures`` measured from the composition
with the plant and checked against the declared identity structure, decoupled faults ≤ 1e-8
relative, via :func:`fdi_cli.design.isolation_banks._finish`). Both need m ≥ k_f (Cor. 13.1) and
rank G_yf = k_f (Thm 13.1); with more faults than outputs (every benchmark) select k_f ≤ m faults
with option ``faults`` — the others stay in the signature table as measured.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.design.isolation_banks import (
    _finish,
    _Scaled,
    additive_plant,
    decoupled_residual,
    without_disturbances,
)
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.numerics.statespace import SS
from fdi_cli.spec.schema import F, List, Map, Num, Poles, Str

PARITY = "isolation-parity"
FREQ = "isolation-freq"
#: tolerance of the minreal after every transfer-function operation (Remark 13.2)
MINREAL_TOL = 1e-12
#: intermediate results are kept exact (non-minimal) up to this order, then reduced
REDUCE_ABOVE = 10**9  # i.e. exact arithmetic; one minreal per row at the end


def _select(plant, names, method):
    """The faults to isolate, with the PFIs existence checks Cor. 13.1 (m ≥ k_f) and Thm 13.1."""
    from fdi_cli.design.isolation_filter import selected_faults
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
            E = np.hstack([work.Ed, work.Ef[:, others]]) if use_d else work.Ef[:, others]
            Fm = np.hstack([work.Fd, work.Ff[:, others]]) if use_d else work.Ff[:, others]
            targets = [(f.name, work.Ef[:, [f.column]], work.Ff[:, [f.column]])]
            ps = None
            if poles is not None:
                sc = _Scaled(work, [(E, Fm)] + [(e, ff) for _, e, ff in targets])
                ps = np.asarray(poles, complex) / (1.0 if work.discrete else sc.alpha)
            try:
                out = _decoupled(work, E, Fm, targets, method, ps, int(opts.get("seed", 0)) + i, max_order)
            except MethodNotApplicable as exc:
                raise MethodNotApplicable(method, f"residual for {f.name}: {exc.condition}") from None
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

class _Tf:
    """A SISO transfer function kept as a state-space system (A, b, c, d) in the plant's domain."""

    def __init__(self, A, b, c, d, ts):
        self.A, self.b, self.c, self.d, self.ts = (np.atleast_2d(np.asarray(A, float)).reshape(len(A), len(A)),
                                                   np.asarray(b, float).reshape(-1, 1),
                                                   np.asarray(c, float).reshape(1, -1), float(d), ts)

    @classmethod
    def zero(cls, ts):
        return cls(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 0.0, ts)

    @property
    def n(self):
        return self.A.shape[0]

    def is_structurally_zero(self):
        return self.d == 0.0 and (self.n == 0 or not np.any(self.b) or not np.any(self.c))

    def at(self, pts):
        if self.n == 0:
            return np.full(len(pts), self.d, complex)
        eye = np.eye(self.n)
        return np.array([(self.c @ np.linalg.solve(p * eye - self.A, self.b))[0, 0] + self.d for p in pts])

    def __mul__(self, o):
        if self.is_structurally_zero() or o.is_structurally_zero():
            return _Tf.zero(self.ts)
        n1, n2 = self.n, o.n
        A = np.block([[self.A, np.zeros((n1, n2))], [o.b @ self.c, o.A]])
        b = np.vstack([self.b, o.b * self.d])
        c = np.hstack([o.d * self.c, o.c])
        return _Tf(A, b, c, o.d * self.d, self.ts)._maybe_reduced()

    def __sub__(self, o):
        if o.is_structurally_zero():
            return self
        if self.is_structurally_zero():
            return o.scaled(-1.0)
        from scipy.linalg import block_diag

        A = block_diag(self.A, o.A) if self.n + o.n else np.zeros((0, 0))
        return _Tf(A, np.vstack([self.b, o.b]), np.hstack([self.c, -o.c]), self.d - o.d, self.ts)._maybe_reduced()

    def scaled(self, k):
        return _Tf(self.A, self.b, self.c * k, self.d * k, self.ts)

    def _maybe_reduced(self):
        return self.reduced() if self.n > REDUCE_ABOVE else self

    def reduced(self):
        from fdi_cli.numerics.zeros import minimal_realisation

        if self.n == 0:
            return self
        A, b, c, d = minimal_realisation(self.A, self.b, self.c, np.array([[self.d]]), tol=MINREAL_TOL)
        return _Tf(A, b, c, float(np.asarray(d).ravel()[0]), self.ts)


def _test_points(A, discrete, k=6, seed=0):
    rng = np.random.default_rng(seed)
    if discrete:
        return np.exp(1j * rng.uniform(0.1, 3.0, k)) * rng.uniform(0.9, 1.1, k)
    ev = np.abs(np.linalg.eigvals(A)) if A.size else np.array([1.0])
    sc = float(np.median(ev[ev > 0])) if np.any(ev > 0) else 1.0
    return sc * rng.uniform(0.2, 5, k) * np.exp(1j * rng.uniform(0.2, 1.4, k))


def _row_scale(row_g, row_r, pts):
    mags = [np.max(np.abs(t.at(pts))) for t in row_g + row_r if not t.is_structurally_zero()]
    k = max(mags) if mags else 1.0
    if k <= 0:
        return row_g, row_r
    return [t.scaled(1.0 / k) for t in row_g], [t.scaled(1.0 / k) for t in row_r]


def tf_elimination(G, ts, pts, rtol=1e-12):
    """Alg. 6.3 / Alg. 13.1 on the k_f columns of the m×k_f matrix G of _Tf entries.

    Returns (R, T, pivots): R (k_f × m, _Tf entries) with R·G = diag(T) (division-free back substitution,
    digest C13.4). Raises MethodNotApplicable when a column has no non-zero pivot (rank G < k_f)."""
    m, k = len(G), len(G[0])
    Gm = [list(r) for r in G]
    Rm = [[_Tf(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(i == j), ts) for j in range(m)]
          for i in range(m)]
    vals = lambda t: np.abs(t.at(pts)) if not t.is_structurally_zero() else np.zeros(len(pts))  # noqa: E731
    for i in range(k):
        cand = [(float(np.max(vals(Gm[j][i]))), j) for j in range(i, m)]
        big = max(c for c, _ in cand)
        if big <= 0.0:
            raise MethodNotApplicable(FREQ, f"column {i + 1} has no non-zero pivot: rank M̂_u G_yf < k_f "
                                      "(Ding 2008, Thm 13.1)")
        p = max(cand)[1]
        Gm[i], Gm[p] = Gm[p], Gm[i]
        Rm[i], Rm[p] = Rm[p], Rm[i]
        gii = Gm[i][i]
        for j in range(i + 1, m):
            gji = Gm[j][i]
            if gji.is_structurally_zero() or float(np.max(vals(gji))) <= rtol * big:
                Gm[j][i] = _Tf.zero(ts)
                continue
            Gm[j] = [gii * Gm[j][c] - gji * Gm[i][c] if c != i else _Tf.zero(ts) for c in range(k)]
            Rm[j] = [gii * Rm[j][c] - gji * Rm[i][c] for c in range(m)]
            Gm[j], Rm[j] = _row_scale(Gm[j], Rm[j], pts)
    # back substitution without division: row_j ← t̂_ii row_j − t_ji row_i (j < i)
    for i in range(k - 1, 0, -1):
        tii = Gm[i][i]
        for j in range(i):
            tji = Gm[j][i]
            if tji.is_structurally_zero():
                continue
            Gm[j] = [tii * Gm[j][c] - tji * Gm[i][c] if c != i else _Tf.zero(ts) for c in range(k)]
            Rm[j] = [tii * Rm[j][c] - tji * Rm[i][c] for c in range(m)]
            Gm[j], Rm[j] = _row_scale(Gm[j], Rm[j], pts)
    return Rm[:k], [Gm[i][i] for i in range(k)]


def _row_system(row, ts):
    """1×m _Tf entries → SS (block-diagonal state), minimal."""
    from scipy.linalg import block_diag

    from fdi_cli.numerics.zeros import minimal_realisation

    m = len(row)
    As = [t.A for t in row if t.n]
    A = block_diag(*As) if As else np.zeros((0, 0))
    n = A.shape[0]
    B = np.zeros((n, m))
    C = np.zeros((1, n))
    D = np.array([[t.d for t in row]])
    k = 0
    for j, t in enumerate(row):
        if t.n:
            B[k:k + t.n, j] = t.b[:, 0]
            C[0, k:k + t.n] = t.c[0]
            k += t.n
    if n:
        A, B, C, D = minimal_realisation(A, B, C, D, tol=MINREAL_TOL)
    return SS(A, B, C, D, ts)


def design_isolation_freq(plant, opts: dict) -> DesignResult:
    """Ding 2008, Sec. 13.2, Alg. 13.1 (with Alg. 6.3): R(p) from Gaussian elimination of M̂_u G_yf with
    transfer-function arithmetic, R M̂_u G_yf = diag(t_i); division-free back substitution (digest C13.4)."""
    from fdi_cli.design.isolation_filter import diagonal_test

    method = FREQ
    pa = additive_plant(plant)
    fs, rk = _select(pa, opts.get("faults"), method)
    A, B, C, D = pa.A, pa.B, pa.C, pa.D
    n, m = pa.n, pa.m
    cols = [f.column for f in fs]
    Ef, Ff = pa.Ef[:, cols], pa.Ff[:, cols]
    ts = pa.ts if pa.discrete else None
    from fdi_cli.design.fdf import placed_or_riccati_gain

    L, how = placed_or_riccati_gain(A, C, opts.get("poles"), pa.discrete, method,
                                    "the LCF M̂_u needs (C, A) detectable (Ding 2008, Sec. 13.2)")
    Ao = A - L @ C
    fdf = SS(Ao, np.hstack([B - L @ D, L]), -C, np.hstack([-D, np.eye(m)]), ts)
    if not fdf.is_stable():
        raise NumericsError(f"{method}: A − LC is not stable")
    # N̂_f entries ḡ_ij = F_ij + c_i (pI − A + LC)^{-1} (e_j − L f_j), each reduced to a minimal SISO system
    Bf = Ef - L @ Ff
    G = [[_Tf(Ao, Bf[:, j], C[i], Ff[i, j], ts).reduced() for j in range(len(fs))] for i in range(m)]
    pts = _test_points(Ao, pa.discrete, seed=int(opts.get("seed", 0)))
    R, T = tf_elimination(G, ts, pts)
    rows = [_row_system(r, ts) for r in R]
    from fdi_cli.numerics.statespace import series

    systems = [series(fdf, r) for r in rows]
    for i, s in enumerate(systems):
        if not s.is_stable():
            raise NumericsError(f"{method}: residual {i + 1} is not stable (poles {np.round(s.poles(), 6).tolist()})")
    names = [f"r_{f.name}" for f in fs]
    groups = [(i,) for i in range(len(fs))]
    dec = {i: ([g.column for g in fs if g.name != f.name], []) for i, f in enumerate(fs)}
    orders = [r.n for r in rows]
    checks = {"scheme": "frequency-domain PFIs (Alg. 13.1)", "fdf_gain": how, "rank_Gyf": rk,
              "postfilter_orders": orders,
              "diagonal_orders": [t.n for t in T]}
    notes = [f"R(p) of order {sum(orders)} (k_f rows of orders {orders}) on the FDF residual y − ŷ of order {n}: "
             "the filter order exceeds n (Ding 2008, Remark 13.2)",
             "back substitution without division (row_j ← t̂_ii row_j − t_ji row_i) keeps R ∈ RH∞; the diagonal "
             "entries t_i are products of the pivots (digest C13.4)"]
    warnings = []
    dc = [abs(t.at(np.array([1.0 if pa.discrete else 0.0]))[0]) for t in T]
    scale_t = [float(np.max(np.abs(t.at(pts)))) for t in T]
    blind = [f.name for f, d0, s0 in zip(fs, dc, scale_t) if d0 <= 1e-9 * max(s0, 1e-300)]
    if blind:
        warnings.append(f"t_i has a zero at {'z = 1' if pa.discrete else 's = 0'} for {blind}: constant faults are "
                        "not seen in steady state")
    res = _finish(plant, pa, systems, groups, names, method, opts, {"L": L}, checks, notes, warnings, dec)
    _check_identity(res, fs, method)
    dt = diagonal_test(pa, res.generator.system, fs)
    res.checks["diagonal_test"] = dt
    if dt["ratio_per_frequency"] > 1e-6:
        raise NumericsError(f"{method}: R N̂_f is not diagonal (off/diagonal ratio {dt['ratio_per_frequency']:.1e})")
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
    "poles": F(Poles("eigenvalues of A − LC of the FDF behind M̂_u (n values); default: identity-weight Riccati "
                     "gain")),
    "seed": F(Num(integer=True, minimum=0, doc="seed of the test points of the zero tests"), default=0),
})


def _applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    if not any(f.additive for f in plant.faults):
        return "no additive faults declared"
    return None


def _freq_applies(plant) -> str | None:
    return _applies(plant)


METHODS = [
    Method(PARITY, "Ding 2008, Sec. 13.4 (Thm 13.9, Alg. 13.4)",
           "bank of minimum-order parity residual generators, r_i decoupled from the other selected faults "
           "(and d) and sensitive to f_i; signature table I", PARITY_OPTIONS,
           "k_f ≤ m selected faults with rank G_yf = k_f (Cor. 13.1, Thm 13.1); per fault a parity vector "
           "v [H_o,s H^i_f,s] = 0 with v H̄^i_f,s ≠ 0", _applies, design_isolation_parity, priority=1),
    Method(FREQ, "Ding 2008, Sec. 13.2 (Alg. 13.1, Alg. 6.3)",
           "frequency-domain PFIs: Gaussian elimination of M̂_u G_yf with transfer-function arithmetic, "
           "R M̂_u G_yf = diag(t_i)", FREQ_OPTIONS,
           "k_f ≤ m selected faults with rank G_yf = k_f (Thm 13.1); (C, A) detectable", _freq_applies,
           design_isolation_freq, priority=1),
]
