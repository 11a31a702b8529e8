"""Perfect unknown-input decoupling by the frequency-domain approach (Ding 2008, Sec. 6.3, Alg. 6.3).

Method ``ui-freq``
------------------
Residual r = R(p) (M̂_u(p) y − N̂_u(p) u) = R(p) M̂_u (y − G_yu u) (Thm 5.3 parameterisation, 6.2–6.3) with a
post-filter R ∈ RH∞ such that R Ḡ_d = 0, Ḡ_d = M̂_u G_yd = N̂_d = (A − LC, E_d − LF_d, C, F_d). The LCF
part is the FDF x̂' = (A − LC)x̂ + (B − LD)u + Ly, r₀ = y − Cx̂ − Du (= M̂_u y − N̂_u u, Lemma 3.1), with L
from ``poles`` (place_poles), ``L``, or the filter-Riccati gain. What is realised for R(p), in state space
(a state-space realisation of R·[M̂_u, −N̂_u] rather than transfer-function arithmetic):

* ``post_filter: elimination`` — Alg. 6.3 literally, for k_d = 1 (fraction-free elimination over RH∞):
  pivot row i₀ = the entry ḡ_{i₀} of Ḡ_d of largest size on test points (the row swap T_{k_i}), then for every
  j ≠ i₀ with ḡ_j ≢ 0: row_j ← ḡ_{i₀} e_j − ḡ_j e_{i₀} (T_ij(p)); rows with ḡ_j ≡ 0 stay e_j. R = these m − 1
  rows ([0 I_{m−k_d}] T(p)), so R Ḡ_d = ḡ_{i₀}ḡ_j − ḡ_jḡ_{i₀} = 0. Each ḡ is a SISO block of N̂_d; the
  realisation uses one copy of (A − LC, E_d − LF_d) per eliminated row plus one shared copy (order
  n(1 + #eliminated rows)). R is stable and proper because every factor is in RH∞.
* ``post_filter: annihilator`` (default; any k_d) — a minimal-order stable left annihilator of N̂_d:
  the left null space of the Rosenbrock pencil [A − LC − pI, E_d − LF_d; C, F_d] realised by the
  supremal d-decoupled subspace of Alg. 6.6 applied to N̂_d (reused from :mod:`fdi_cli.design.decoupling.uifdf_geometric`,
  invariant zeros dropped as in Alg. 6.8):
  z' = (A₂₂₁ − L₂₂₁C̄₂₁) z + K_t r₀, r = V (Y_a r₀ − C̄₂₁ z). Its poles are ``poles_filter`` (or a
  filter-Riccati gain). This replaces the polynomial/rational elimination of Alg. 6.3 (whose degree grows
  quickly with k_d) by the same object (a left annihilator in RH∞) of minimal
  dimension.

The generator has order n + order(R). scipy is imported inside functions only.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.common import DECOUPLE_FIELD, decoupled_columns, decoupling_exists
from fdi_cli.design.registry import Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import expect_count, option_error
from fdi_cli.numerics.defaults import resolve
from fdi_cli.numerics.timedomain import TimeDomain
from fdi_cli.spec.schema import F, Map, Matrix, Num, Poles, Str

METHOD = "ui-freq"
ALTERNATIVES = ["uido", "uifdf-geometric", "uifdf-eigen"]

OPTIONS = Map({
    "post_filter": F(Str(enum=["annihilator", "elimination"],
                         doc="annihilator: minimal stable left annihilator of M_u G_yd (any k_d); elimination: "
                             "the fraction-free elimination of Alg. 6.3 (k_d = 1)"), default="annihilator"),
    "poles": F(Poles("poles of the LCF/FDF A - LC (n values); default: filter-Riccati gain")),
    "L": F(Matrix("the LCF/FDF gain L (n x m), used as given")),
    "poles_filter": F(Poles("post_filter annihilator: poles of R(p) (as many as its order, reported as "
                            "filter_order); default: filter-Riccati gain")),
    "V": F(Matrix("post_filter annihilator: output combination V (rows x d-free outputs); default: "
                  "(Y_a R Y_a^T)^(-1/2), R the default filter weight of the outputs (as fdf)")),
    "rank_tol": F(Num(exclusive_minimum=0, maximum=1e-2, doc="relative rank tolerance (default: the rank_rtol tolerance, 1e-9)")),
    **DECOUPLE_FIELD,
}, exclusive=[("poles", "L")])


def _lcf_gain(plant, opts):
    from fdi_cli.design.observer_parity.fdf import observer_gain

    try:
        return observer_gain(plant, {"L": opts.get("L"), "poles": opts.get("poles")})
    except MethodNotApplicable as exc:
        raise MethodNotApplicable(METHOD, f"LCF gain: {exc.condition}", ALTERNATIVES) from None


def _sample_points(plant, AL, k=6):
    rng = np.random.default_rng(1)
    # generic test points of each domain's variable (z near the unit circle, s in a sector) for the identity
    # R Ḡ_d = 0: a choice per domain, not a frequency grid
    if plant.discrete:
        return np.exp(1j * rng.uniform(0.05, np.pi - 0.05, k)) * rng.uniform(0.8, 1.2, k)
    mags = np.abs(np.concatenate([np.linalg.eigvals(AL), [1.0]]))
    sc = float(np.median(mags[mags > 0]))
    return sc * rng.uniform(0.1, 10, k) * np.exp(1j * rng.uniform(0.1, np.pi / 2, k))


def elimination_filter(AL, Eb, C, Fd, pts, ts):
    """Alg. 6.3 for k_d = 1 (see module docstring). Returns (R: SS r₀ → r, pivot row, eliminated rows)."""
    from fdi_cli.numerics.statespace import SS

    n, m = AL.shape[0], C.shape[0]
    G = SS(AL, Eb, C, Fd, ts).freqresp(pts)[:, :, 0]  # (k, m)
    size = np.abs(G).max(axis=0)
    i0 = int(np.argmax(size))
    tiny = 1e-12 * size[i0]
    others = [j for j in range(m) if j != i0]
    elim = [j for j in others if size[j] > tiny]
    ne = len(elim)
    # states: shared w (ḡ_j applied to r0_{i0}), one x_j per eliminated row (ḡ_{i0} applied to r0_j)
    nx = n * (1 + ne)
    Ar = np.kron(np.eye(1 + ne), AL)
    Br = np.zeros((nx, m))
    Br[:n, i0] = Eb[:, 0]
    for k, j in enumerate(elim):
        Br[n * (k + 1):n * (k + 2), j] = Eb[:, 0]
    Cr = np.zeros((m - 1, nx))
    Dr = np.zeros((m - 1, m))
    for r, j in enumerate(others):
        if j in elim:
            k = elim.index(j)
            Cr[r, n * (k + 1):n * (k + 2)] = C[i0]
            Dr[r, j] = Fd[i0, 0]
            Cr[r, :n] = -C[j]
            Dr[r, i0] = -Fd[j, 0]
        else:
            Dr[r, j] = 1.0
    return SS(Ar, Br, Cr, Dr, ts), i0, elim


def annihilator_filter(plant, cols, L, opts, dom: TimeDomain, rtol):
    """Minimal stable left annihilator of N̂_d = (A − LC, E_d − LF_d, C, F_d) (see module docstring).

    S* of Alg. 6.6 is invariant under output injection: from T₂[A E_d] = A₂₂T₂[I 0] + K[C F_d] follows
    T₂[A − LC, E_d − LF_d] = A₂₂T₂[I 0] + (K − T₂L)[C F_d], so the decomposition is computed once on the
    (better scaled) plant data and shifted by K ← K − T₂L."""
    from fdi_cli.design.decoupling.uifdf_geometric import (
        block_weights,
        geometric_decomposition,
        output_injection,
        output_whitening,
    )
    from fdi_cli.numerics.statespace import SS

    geo = geometric_decomposition(plant, cols, rtol)
    T2, dims, Ya, O = geo["T2"], geo["dims"], geo["Ya"], geo["O"]
    K = geo["K"] - T2 @ L
    zeros = geo["zeros"]
    q = Ya.shape[0]
    if q == 0:
        raise MethodNotApplicable(METHOD, "M_u G_yd has no left annihilator: no d-free output combination "
                                  "(rank C <= rank E_d, Thm 6.9 / Thm 6.1)", ALTERNATIVES)
    A221, C21, K21 = geo["A221"], geo["C21"], O @ K
    expect_count(opts, "poles_filter", A221.shape[0], "the order of the post-filter block")
    L221, how, perr = output_injection(A221, C21, opts.get("poles_filter"), dom, METHOD, "post-filter block",
                                       block_weights(plant, geo["T21"], geo["K21"], Ya))
    Kt = K21 + L221 @ Ya
    V = opts.get("V") if opts.get("V") is not None else output_whitening(plant, Ya)
    if V.shape[1] != q:
        raise option_error(opts, "V", f"expected {q} columns (the number of d-free outputs)")
    info = {"subspace_dims_alg_6_6": dims, "dfree_outputs": int(q), "filter_gain": how,
            "invariant_zeros": [[float(z.real), float(z.imag)] for z in zeros]}
    if perr is not None:
        info["pole_relative_error_filter"] = perr
    R = SS(A221 - L221 @ C21, Kt, -V @ C21, V @ Ya, dom.ts)
    return R, info, {"T2": T2, "Ya": Ya, "A221": A221, "C21": C21, "L221": L221, "V": V}


def design_ui_freq(plant, opts: dict) -> DesignResult:
    """Ding 2008, Alg. 6.3 (Sec. 6.3): r = R(p)(M̂_u y − N̂_u u) with R M̂_u G_yd = 0."""
    from fdi_cli.design.common import pole_error
    from fdi_cli.model.internal import relative_transfer
    from fdi_cli.numerics.statespace import SS, series

    cols = decoupled_columns(plant, opts, METHOD, ["fdf", "do"])
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m = plant.n, plant.m
    dom = TimeDomain.of(plant.discrete, plant.ts)
    ts = dom.ts
    L, how = _lcf_gain(plant, opts)
    AL = A - L @ C
    if not dom.is_stable(np.linalg.eigvals(AL)):
        raise MethodNotApplicable(METHOD, "A - LC is not stable: M_u, N_u are not in RH-infinity (Lemma 3.1)",
                                  ALTERNATIVES)
    Ed, Fd = plant.Ed[:, cols], plant.Fd[:, cols]
    Eb = Ed - L @ Fd
    kind = opts.get("post_filter", "annihilator")
    checks = {"post_filter": kind, "lcf_gain": how}
    mats = {"L": L}
    if kind == "elimination":
        if len(cols) != 1:
            raise MethodNotApplicable(METHOD, f"post_filter elimination is implemented for k_d = 1 (Alg. 6.3 with one "
                                      f"column), got k_d = {len(cols)}; use post_filter annihilator", ALTERNATIVES)
        R, i0, elim = elimination_filter(AL, Eb, C, Fd, _sample_points(plant, AL), ts)
        checks.update({"pivot_row": int(i0), "eliminated_rows": [int(j) for j in elim]})
    else:
        R, info, extra = annihilator_filter(plant, cols, L, opts, dom, resolve("rank_rtol", opts.get("rank_tol")))
        checks.update(info)
        mats.update(extra)
    if R.n_outputs == 0:
        raise MethodNotApplicable(METHOD, "the post-filter has no rows (m - rank G_yd = 0, Thm 6.1)", ALTERNATIVES)
    lcf = SS(AL, np.hstack([B - L @ D, L]), -C, np.hstack([-D, np.eye(m)]), ts)  # [u; y] → M_u y − N_u u
    gen = series(lcf, R)
    pts = _sample_points(plant, AL)
    RG = R.freqresp(pts)
    Gd = SS(AL, Eb, C, Fd, ts).freqresp(pts)
    num = max(np.linalg.norm(RG[i] @ Gd[i]) for i in range(len(pts)))
    den = max(max(np.linalg.norm(np.abs(RG[i]) @ np.abs(Gd[i])) for i in range(len(pts))), 1e-300)
    checks.update({"filter_order": int(R.n), "residuals": int(R.n_outputs), "R_Gd_relative": float(num / den),
                   "filter_stable": bool(R.is_stable()),
                   "generator_eigenvalues": [[float(z.real), float(z.imag)] for z in gen.poles()],
                   "known_input_decoupling": relative_transfer(plant, gen, "u"),
                   "Rd_relative": relative_transfer(plant, gen, "d", cols),
                   "fault_relative_transfer": {f.name: relative_transfer(plant, gen, "f", [f.column])
                                               for f in plant.additive_faults}})
    if opts.get("poles") is not None:
        checks["pole_relative_error"] = pole_error(opts["poles"], np.linalg.eigvals(AL))
    if not gen.is_stable():
        raise NumericsError(f"{METHOD}: the generator is not stable (poles {np.round(gen.poles(), 6).tolist()})")
    if checks["R_Gd_relative"] > 1e-8 or checks["Rd_relative"] > 1e-7 or checks["known_input_decoupling"] > 1e-8:
        raise NumericsError(f"{METHOD}: the design does not verify (R M_u G_yd {checks['R_Gd_relative']:.1e}, R_d "
                            f"{checks['Rd_relative']:.1e}, R_u {checks['known_input_decoupling']:.1e})")
    mats.update({"R_A": R.A, "R_B": R.B, "R_C": R.C, "R_D": R.D})
    names = tuple(f"r{i + 1}" for i in range(R.n_outputs))
    notes = [f"post-filter R(p) ({kind}) of order {R.n} with {R.n_outputs} rows on the LCF residual "
             f"M_u y - N_u u (FDF order {n})"]
    return DesignResult(ResidualGenerator(gen, METHOD, opts, names, mats), checks=checks, notes=notes)


METHODS = [
    Method(
        name=METHOD,
        section="Ding 2008, Sec. 6.3, Alg. 6.3 (post-filter R(p) with R M_u G_yd = 0 on the LCF residual, Thm 5.3)",
        summary="frequency-domain PUIDP: stable post-filter R(p) annihilating M_u G_yd (Alg. 6.3 elimination for "
                "k_d = 1, or a minimal state-space left annihilator), realised on an FDF",
        options=OPTIONS,
        conditions="k_d > 0 and the PUIDP is solvable (rank[G_yf G_yd] > rank G_yd, Thm 6.1 / 6.2); elimination "
                   "needs k_d = 1",
        applies=decoupling_exists,
        design=design_ui_freq,
        priority=1,
    ),
]
