"""Residual generators composed with uncertain plants (Ding 2008, Ch. 8): certified and sampled gains.

* :func:`composed_channel` — ``channel`` → r of the generator composed with one plant in the declared loop
  (the internal form, or plant + controller + generator, Sec. 3.6), in error coordinates.
* :func:`generator_hinf_bound` — certified ‖d → r‖ (or u, f) over every plant of the declared uncertainty:
  Lemma 8.2 and its parameter-dependent refinements for polytopes, Lemma 8.1 + BRL for norm-bounded Δ.
* :func:`sampled_gains`, :func:`robustness_table` — the same gains computed independently on sampled plants.
* :func:`stochastic_monte_carlo`, :func:`reference_residual` — Monte Carlo of an FDF on the stochastically
  uncertain plant of Sec. 8.5 ((8.52)–(8.56)) and the reference residual it is compared with.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fdi_cli.analysis.robust import robust_hinf_normbounded
from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic, robust_hinf_polytopic_split
from fdi_cli.errors import NumericsError, TimeLimitError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.lmi import DEFAULT_SOLVERS
from fdi_cli.numerics.statespace import SS


def _channel_cols(form, channel: str):
    return list(range(form.slices[channel].start, form.slices[channel].stop))


def _error_transform(n: int, nl: int) -> np.ndarray:
    """T with T⁻¹ = T: [x_l; z] → [x_l; x − z], x = the first n of the nl loop states."""
    X = np.eye(n, nl)
    return np.block([[np.eye(nl), np.zeros((nl, n))], [X, -np.eye(n)]])


def _error_coordinates(sys: SS, n: int, nl: int | None = None) -> SS:
    """Similarity [x_l; z] → [x_l; x − z] when the generator has the plant's order (observer-based generators:
    z ≈ x, so the difference is the well-conditioned estimation error); x_l is the plant state (open loop, nl = n)
    or [x; x_c] (closed loop). Exact for any generator."""
    nl = n if nl is None else nl
    if sys.n != nl + n:
        return sys
    T = _error_transform(n, nl)
    return SS(T @ sys.A @ T, T @ sys.B, sys.C @ T, sys.D, sys.ts)


def composed_channel(pv, gen_system: SS, channel: str = "d") -> SS:
    """``channel`` → r of the generator composed with the plant ``pv`` in the loop the spec declares: the internal
    form (open loop) or plant + controller + generator (:func:`fdi_cli.model.loop.compose_generator`, Ding 2008,
    Sec. 3.6; channel u is then the reference w), in error coordinates."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.loop import compose_generator, controller_of

    K = controller_of(pv)
    if K is None:
        form = internal_form(pv, gen_system)
        return _error_coordinates(form.system.columns(_channel_cols(form, channel)), pv.n)
    sys, sl = compose_generator(pv, K, gen_system)
    c = sl["ref" if channel == "u" else channel]
    return _error_coordinates(sys.columns(list(range(c.start, c.stop))), pv.n, sys.n - gen_system.n)


def generator_hinf_bound(plant, unc, gen_system: SS, channel: str = "d", solvers=DEFAULT_SOLVERS, stop=None,
                         deadline=None) -> dict:
    """Certified sup over the declared uncertainty of ‖``channel`` → r‖ (channel u, d or f) of
    the generator composed with the plant (the internal form, :func:`fdi_cli.model.internal.internal_form`).

    Polytopic / parametric: Lemma 8.2 on the vertex internal forms; when that common-P bound exceeds the vertex
    gains (by more than the ``certificate_split_rtol`` default, relative), the piecewise parameter-dependent bound (:func:`robust_hinf_polytopic_split`, ended by ``stop()``, and not
    begun when ``stop()`` is already true and the common-P bound exists) if smaller. Norm-bounded: Lemma 8.1 + BRL on the LFT with Bp = [E; B_gy F], Dp = D_gy F, Cz = bound·[G 0],
    Dzw = bound·(H | J | 0). ``deadline``: the wall-clock cap of the LMI solves (:func:`fdi_cli.numerics.lmi.solve`;
    a cut common-P bound raises TimeLimitError, a cut split keeps the common-P bound).
    """
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.loop import compose_generator, controller_of, normbounded_loop
    from fdi_cli.model.uncertainty import NormBounded, as_polytope

    poly = as_polytope(unc, plant)
    if poly is not None:
        systems = [composed_channel(pv, gen_system, channel) for pv in poly.vertex_plants(plant)]
        try:
            out = robust_hinf_polytopic(systems, solvers=solvers, deadline=deadline)
            out["lemma"] = "Lemma 8.2 (common P over the vertices)"
        except TimeLimitError:
            raise
        except NumericsError:
            out = None
        spent = out is not None and stop is not None and stop()  # a valid common-P bound, the budget spent
        loose = out is None or out["gamma_lmi"] > out["vertex_gamma_lower"] * (1 + defaults["certificate_split_rtol"])
        if loose and not spent:
            try:
                pd = robust_hinf_polytopic_split(systems, solvers=solvers, stop=stop, common=out, deadline=deadline)
            except NumericsError:
                if out is None:
                    raise
            else:
                if out is None or pd["gamma"] < out["gamma"]:
                    out = {**pd, "lemma": f"extended BRL, parameter-dependent P on {len(pd['pieces'])} "
                           "piece(s) of the polytope (constant uncertain parameters)"}
        out["worst_vertex"] = int(np.argmax(out["vertex_gains"]))
        return out
    if isinstance(unc, NormBounded):
        if gen_system.discrete != plant.discrete:
            raise NumericsError("norm-bounded uncertainty: the generator and the plant must share the time domain")
        K = controller_of(plant)
        if K is None:
            form = internal_form(plant, gen_system)
            sys = form.system.columns(_channel_cols(form, channel))
            ku = plant.ku
            Bgy, Dgy = gen_system.B[:, ku:], gen_system.D[:, ku:]
            Bp = np.vstack([unc.E, Bgy @ unc.F])
            Cz = np.hstack([unc.Gs, np.zeros((unc.p, gen_system.n))])
            Dp = Dgy @ unc.F
            Dzw = {"u": unc.Hs, "d": unc.Js, "f": np.zeros((unc.p, plant.kf))}[channel]
            nl = plant.n
        else:  # the loop with φ = Δ z as an extra input (E, F appended to E_d, F_d): its columns are Bp, Dp
            nbl = normbounded_loop(plant, unc.E, unc.F, unc.Gs, unc.Hs, unc.Js, K)
            if np.max(np.abs(nbl["Dzphi"]), initial=0.0) > 0:
                raise NumericsError("norm-bounded uncertainty in closed loop with a direct path z → φ "
                                    "(H · controller feedthrough · F ≠ 0): Lemma 8.1 does not apply")
            pe = replace(plant, Ed=np.hstack([unc.E, plant.Ed]), Fd=np.hstack([unc.F, plant.Fd]))
            full, sl = compose_generator(pe, K, gen_system)
            phi = list(range(sl["d"].start, sl["d"].start + unc.q))
            c = sl["ref" if channel == "u" else channel]
            sys = full.columns(list(range(c.start + (unc.q if channel == "d" else 0), c.stop)))
            Bp, Dp = full.B[:, phi], full.D[:, phi]
            nl = full.n - gen_system.n
            Cz = np.hstack([nbl["Gz"], np.zeros((unc.p, gen_system.n))])
            kr = sl["ref"].stop
            Dzw = {"u": nbl["Hz"][:, :kr], "d": nbl["Hz"][:, kr:kr + plant.kd], "f": nbl["Hz"][:, kr + plant.kd:]}[channel]
        if gen_system.n == plant.n:
            T = _error_transform(plant.n, nl)
            sys = _error_coordinates(sys, plant.n, nl)
            Bp, Cz = T @ Bp, Cz @ T
        out = robust_hinf_normbounded(sys, Bp, Dp, Cz, Dzw, solvers=solvers, deadline=deadline)
        out["lemma"] = "Lemma 8.1 + BRL"
        return out
    raise NumericsError(f"robust H∞ bound: uncertainty kind {getattr(unc, 'kind', unc)!r} has no H∞ certificate "
                        "(stochastic uncertainty: use the mean-square bounds of Thms 8.2–8.3)")


def sampled_gains(plant, unc, gen_system: SS, count: int = 200, seed: int = 0, channel: str = "d") -> dict:
    """H∞ norm of ``channel`` → r of the generator composed with ``count`` sampled plants (all polytope
    vertices first), computed independently of any LMI; also the stability of each composition."""
    from fdi_cli.numerics.norms import hinf_norm

    rng = np.random.default_rng(seed)
    gains, stable = [], []
    for pv in unc.sample(plant, count, rng):
        s = composed_channel(pv, gen_system, channel)
        ok = s.is_stable()
        stable.append(ok)
        gains.append(hinf_norm(s) if ok else np.inf)
    return {"gains": np.asarray(gains), "stable": np.asarray(stable), "max": float(np.max(gains))}


def robustness_table(plant, unc, generators: dict, count: int = 50, seed: int = 1) -> list[dict]:
    """Nominal and sampled worst-case ‖R_d‖∞ and H−(R_f) of each generator composed with the plant and with
    ``count`` plants sampled from ``unc`` (vertices first) — the before/after comparison
    (reference model vs robust design). Pure function; ``generators``: name → SS [u; y] → r.
    Each row: generator, nominal_Rd, worst_Rd, nominal_Hminus, worst_Hminus, unstable (sampled compositions
    that are unstable; their gains are ∞ and they are left out of the H− minimum), Rd_gains (all samples)."""
    from fdi_cli.model.internal import internal_form
    from fdi_cli.numerics.norms import hinf_norm, hminus_index

    def indices(pv, gen):
        form = internal_form(pv, gen)
        if not form.system.is_stable():
            return np.inf, np.nan
        rd = hinf_norm(form.block("d")) if plant.kd else np.nan
        hm = hminus_index(form.block("f")) if plant.kf else np.nan
        return rd, hm

    plants = list(unc.sample(plant, count, np.random.default_rng(seed)))
    rows = []
    for name, gen in generators.items():
        rd0, hm0 = indices(plant, gen)
        vals = np.array([indices(pv, gen) for pv in plants])
        stable = np.isfinite(vals[:, 0])
        rows.append({"generator": name, "nominal_Rd": float(rd0), "worst_Rd": float(np.max(vals[:, 0])),
                     "nominal_Hminus": float(hm0),
                     "worst_Hminus": float(np.nanmin(vals[stable, 1])) if plant.kf and stable.any() else float("nan"),
                     "unstable": int(np.sum(~stable)), "Rd_gains": vals[:, 0].tolist()})
    return rows


def stochastic_monte_carlo(plant, unc, L, V, u, d, f, runs: int = 2000, seed: int = 0, dist: str = "normal") -> dict:
    """Monte Carlo of the FDF (L, V) on the stochastically uncertain plant (Ding 2008 (8.52)–(8.56)),
    x(0) = x̂(0) = 0, inputs u (N×k_u), d (N×k_d), f (N×k_f) common to all runs. Returns the sample mean
    ``r_mean`` (N×k_r) and the sample variance ``r_var`` = E‖r − r̄‖² (N,)."""
    rng = np.random.default_rng(seed)
    A, B, C, D, Ed, Fd, Ef, Ff = plant.A, plant.B, plant.C, plant.D, plant.Ed, plant.Fd, plant.Ef, plant.Ff
    N, n = u.shape[0], plant.n
    x = np.zeros((runs, n))
    xh = np.zeros((runs, n))
    R = np.zeros((N, runs, V.shape[0]))
    s = np.asarray(unc.stds)
    for k in range(N):
        if dist == "uniform":
            pk = rng.uniform(-1, 1, (runs, unc.count)) * math.sqrt(3.0) * s
        else:
            pk = rng.standard_normal((runs, unc.count)) * s
        def pert(key, base, pk=pk):
            out = np.broadcast_to(base, (runs,) + base.shape).copy()
            for i, t in enumerate(unc.terms):
                if np.any(t[key]):
                    out += pk[:, i, None, None] * t[key][None]
            return out
        Ak, Bk, Ck, Dk, Ek, Fk = (pert(kk, M) for kk, M in (("A", A), ("B", B), ("C", C), ("D", D), ("Ed", Ed),
                                                              ("Fd", Fd)))
        y = (np.einsum("rij,rj->ri", Ck, x) + np.einsum("rij,j->ri", Dk, u[k]) + np.einsum("rij,j->ri", Fk, d[k])
             + Ff @ f[k])
        res = y - xh @ C.T - u[k] @ D.T
        R[k] = res @ V.T
        x = (np.einsum("rij,rj->ri", Ak, x) + np.einsum("rij,j->ri", Bk, u[k]) + np.einsum("rij,j->ri", Ek, d[k])
             + Ef @ f[k])
        xh = xh @ A.T + u[k] @ B.T + res @ L.T
    mean = R.mean(axis=1)
    var = ((R - mean[:, None, :]) ** 2).sum(axis=2).mean(axis=1)
    return {"r_mean": mean, "r_var": var}


def reference_residual(plant, Lopt, Vopt, d, f) -> np.ndarray:
    """r_ref(k) of the nominal reference FDF (A − L_opt C, ...) driven by d, f from x_ref(0) = 0."""
    A_ref = plant.A - Lopt @ plant.C
    Ed, Ef = plant.Ed - Lopt @ plant.Fd, plant.Ef - Lopt @ plant.Ff
    x = np.zeros(plant.n)
    out = []
    for k in range(d.shape[0]):
        out.append(Vopt @ (plant.C @ x + plant.Fd @ d[k] + plant.Ff @ f[k]))
        x = A_ref @ x + Ed @ d[k] + Ef @ f[k]
    return np.array(out)


__all__ = ["composed_channel", "generator_hinf_bound", "reference_residual", "robustness_table", "sampled_gains",
           "stochastic_monte_carlo"]
