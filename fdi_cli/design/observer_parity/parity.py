"""Parity space residual generator (Ding 2008, Sec. 5.6), realised as diagnostic observers
(Thm 5.12, the parity ⇄ observer equivalence of Sec. 5.7) so that it is one discrete state space.

    r(k) = V_s ( y_s(k) − H_{u,s} u_s(k) ),     V_s H_{o,s} = 0

Continuous plants are discretised (ZOH) with the spec's ``ts``. Each parity vector becomes a
dead-beat observer of order s (or one with the given poles), whose residual equals the parity
residual exactly when the poles are zero (Ding 2008, eqs. 5.104–5.105).
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.base import DesignResult, ResidualGenerator
from fdi_cli.design.observer_parity.observer_forms import (
    companion_last_column,
    do_from_parity_vector,
    luenberger_residuals,
)
from fdi_cli.design.registry import WRITING_FREE, Method
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.internal import relative_transfer
from fdi_cli.model.options import option_error
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS, stack_outputs
from fdi_cli.spec.schema import AnyOf, F, Map, Num, Poles, Str, Vector

OPTIONS = Map({
    "order": F(AnyOf(Num(integer=True, minimum=1), Str(enum=["auto", "min"]),
                     expected="a whole number s >= 1, 'auto' (observability index) or 'min' (sigma_min)",
                     doc="parity order s: a number, 'auto' (= sigma_max, every detectable fault seen) or 'min'"),
               default="auto"),
    "vectors": F(AnyOf(Num(integer=True, minimum=1), Str(enum=["all"]),
                       expected="a number of parity vectors or 'all'",
                       doc="how many basis vectors of the parity space to use ('all' by default)"), default="all"),
    "poles": F(Poles("poles of each observer realisation (s values); dead-beat (all 0) if omitted")),
    "selection": F(Str(enum=["auto", "max_vss", "first", "all"],
                       doc="parity-vector choice: auto (one vector seeing every fault), "
                           "max_vss, first, all; given (or index/weights/normalize) → the scaled selection route")),
    "index": F(Num(integer=True, minimum=0, doc="use basis vector k of the parity space (0-based)")),
    "weights": F(Vector("combination weights of the parity-space basis (dim P_s numbers)")),
    "normalize": F(Str(enum=["unit", "max"], doc="parity-vector normalisation: unit 2-norm or largest entry = 1")),
}, exclusive=[("index", "weights"), ("vectors", "selection"), ("vectors", "index"), ("vectors", "weights")])


def parity_order(plant_d, order) -> tuple[int, dict]:
    from fdi_cli.numerics.parity import observability_indices

    smin, smax, rho = observability_indices(plant_d.A, plant_d.C)
    info = {"sigma_min": smin, "sigma_max": smax, "rank_increments": rho}
    if order == "auto":
        s = max(smax, 1)
    elif order == "min":
        s = max(smin, 1)
    else:
        s = int(order)
        if s < smin:
            raise MethodNotApplicable("parity", f"order s = {s} is below the minimum parity order "
                                      f"sigma_min = {smin}: the parity space is empty")
    return s, info


def _companion_g(opts, s: int) -> np.ndarray:
    if opts.get("poles") is None:
        return np.zeros(s)
    if opts["poles"].size != s:
        raise option_error(opts, "poles", f"expected s = {s} values (the parity order), got {opts['poles'].size}")
    return companion_last_column(opts["poles"])


def design_parity(plant, opts: dict) -> DesignResult:
    from fdi_cli.numerics.parity import markov_toeplitz, observability_matrix, parity_space

    if any(opts.get(k) is not None for k in ("selection", "index", "weights", "normalize")):
        # parity-vector selection through the scaled parity/DO driver of
        # observers.py (Alg. 5.1 / Thm 5.12 realisation, dead-beat unless poles are given)
        from fdi_cli.design.observer_parity.observers import parity_observer_design

        o = dict(opts)
        o.setdefault("selection", None)
        o["selection"] = o["selection"] or "all"
        o["normalize"] = o.get("normalize") or "unit"
        if o.get("poles") is None:
            o["deadbeat"] = True
        res = parity_observer_design(plant, o, "parity", decouple=False, sampled=True, order_auto="sigma_max")
        pd = plant.sampled("parity")
        Hu = markov_toeplitz(pd.A, pd.B, pd.C, pd.D, res.checks["order_s"])
        res.generator.matrices["H_us"] = Hu
        res.generator.matrices["vs_Hus"] = res.generator.matrices["parity_vectors"] @ Hu
        return res

    from fdi_cli.design.observer_parity.observers import output_levels

    plant_d = plant.sampled("parity")
    A, B, C, D = plant_d.A, plant_d.B, plant_d.C, plant_d.D
    out = output_levels(plant_d)  # the parity space's metric: coordinate-free, in the outputs' units
    order = opts.get("order", "auto")
    s, info = parity_order(plant_d, order)
    # A numerically rank-deficient but ill-conditioned H_o,s (poles clustered near z = 1) yields
    # near-null vectors that are not parity vectors. Every vector is therefore kept only if its
    # realisation decouples u to the known_input_rtol tolerance; 'auto'/'min' raise s until one survives.
    s_max = s if isinstance(order, int) else max(s, plant_d.n) + 2
    dropped = 0
    while True:
        g = _companion_g(opts, s)
        Vs, rinfo = parity_space(A, C, s, output_scales=out)
        kept, systems, worst = [], [], {"luenberger_TA_GT_LC": 0.0, "output_vC_wT": 0.0}
        for v in Vs:
            obs = do_from_parity_vector(A, B, C, D, v, g)
            sys_v = SS(obs.G, np.hstack([obs.H, obs.L]), -obs.w, np.hstack([-obs.q, obs.v]), plant_d.ts)
            if relative_transfer(plant_d, sys_v, "u") > defaults["known_input_rtol"]:
                dropped += 1
                continue
            for key, val in luenberger_residuals(A, C, obs).items():
                worst[key] = max(worst[key], val)
            kept.append(v)
            systems.append(sys_v)
        if kept or s >= s_max:
            break
        s += 1
    if not kept:
        raise MethodNotApplicable("parity", f"no parity vector of order {s} decouples the known input to "
                                  f"{defaults['known_input_rtol']:g} (H_o,s is numerically rank deficient: "
                                  f"smallest kept singular value {rinfo.kept_min:.2e}); try a larger order "
                                  "or a smaller plant.ts")
    Vs = np.array(kept)
    if opts.get("vectors", "all") != "all":
        k = int(opts["vectors"])
        if k > Vs.shape[0]:
            raise MethodNotApplicable("parity", f"only {Vs.shape[0]} independent parity vectors at order {s}, "
                                      f"{k} requested")
        Vs, systems = Vs[:k], systems[:k]
    Ho = observability_matrix(A, C, s)
    scale = np.linalg.norm(Ho) * np.linalg.norm(Vs, axis=1).max()
    null_res = float(np.linalg.norm(Vs @ Ho) / max(scale, 1e-300))
    if max(worst.values()) > 1e-8:
        raise NumericsError(f"diagnostic-observer realisation does not verify: {worst}")
    gen = stack_outputs(*systems)
    Hu = markov_toeplitz(A, B, C, D, s)
    checks = {"order_s": s, **info, "parity_space_dim": int(Vs.shape[0]), "rank_H_os": rinfo.to_dict(),
              "vs_Hos_relative": null_res, "dropped_near_null_vectors": dropped, **worst}
    names = tuple(f"r{i + 1}" for i in range(Vs.shape[0]))
    matrices = {"parity_vectors": Vs, "H_os": Ho, "H_us": Hu, "g": g}
    return DesignResult(ResidualGenerator(gen, "parity", opts, names, matrices), checks=checks)


def _applies(plant) -> str | None:
    if plant.m == 0:
        return "the plant has no outputs"
    if not plant.can_be_sampled:
        return "a continuous plant needs plant.ts (sampling time) for the parity relation"
    return None


METHODS = [Method(
    name="parity",
    invariance=(f"{WRITING_FREE}: the parity-space basis is orthonormal with each output scaled by 1/sqrt(R_ii) "
                "(R the default measurement weight of fdf)"),
    section="Ding 2008, Sec. 5.6 (realised by Thm 5.12, Sec. 5.7)",
    summary="parity space: residual v_s (y_s − H_u,s u_s) on a window of s+1 samples, dead-beat observer form",
    options=OPTIONS,
    conditions="plant.ts given (continuous plants are discretised); any (C, A)",
    applies=_applies,
    design=design_parity,
    priority=5,
)]
