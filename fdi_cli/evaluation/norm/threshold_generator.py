"""Norm-based thresholds J_th,RMS,2, J_th,peak,peak, J_th,peak,2 (nominal, norm-bounded, polytopic) and the
threshold generator J_th(t) = J_th,d + γ_u·‖u‖ (Ding 2008, Secs. 9.4–9.8, Algs 9.1–9.6, eqs. 9.71–9.73).

For the fault-free residual r = r_u + Σ_g r_g (linear in the inputs for every admissible Δ(t), so the
parts may be bounded separately), each part gets the gain that matches the evaluation function and the
bound of its input:

* RMS evaluation (eq. 9.33/9.38): ‖r_g‖_RMS,T ≤ γ_L2 δ_g,2/√T (l2 group); ≤ γ_pp δ_g,∞ (peak group);
  u: γ_L2,u ‖u‖₂/√T.
* peak evaluation: l2 group γ1 δ_g,2 + γ2 δ_g,∞ (eq. 9.32/9.65; γ2 > 0 only with a feedthrough);
  peak group γ_pp δ_g,∞ (9.31/9.52); u: γ_pp,u ‖u‖_∞ (type peakpeak) or γ1,u ‖u‖₂ + γ2,u ‖u(t)‖ (peak2).

Gains: nominal plant — exact norms (H∞, generalised H2, L1 of the impulse response); norm-bounded
or polytopic uncertainty — the LMIs of :mod:`fdi_cli.evaluation.norm.lmi_gains` (Thms 9.1–9.12). The known
input enters only through R_u, which vanishes for the nominal plant (the generator decouples u), so
the threshold generator matters with uncertainty.

u-measures (``u_measure``): ``growing`` (default, rigorous: ‖u‖ over [0, t], the residual window
depends on all past u), ``window`` (the book's Sec. 9.8 choice: the evaluation window for the 2-norm,
the instantaneous ‖u(t)‖ for the peak; not a guaranteed bound for dynamic systems), ``window_max``
(sup of ‖u‖ over the window for the peak part; 2-norm as ``window``), ``forgetting`` (the book's
recursive ‖u‖²_{j+1} = α‖u‖²_j + ‖u_{j+1}‖², with ``forgetting: α``).
"""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.errors import NumericsError
from fdi_cli.evaluation.registry import ThresholdMethod
from fdi_cli.spec.schema import Bool, F, Map, Num, Str

TYPES = ("auto", "rms2", "peakpeak", "peak2")


def _uncertainty(ctx) -> dict | None:
    u = getattr(ctx, "uncertainty", None)
    if u is None:
        u = (getattr(ctx.plant, "meta", None) or {}).get("uncertainty")
    return u


# ---- u measures ------------------------------------------------------------------------------------

def u_measures(u: np.ndarray, nw: int, dt: float, how: str = "growing", forgetting: float | None = None) -> dict:
    """Online signal measures of the known input (Sec. 9.8): ``l2`` (‖u‖₂ over the chosen horizon),
    ``peak`` (for the peak-to-peak part) and ``inst`` (‖u(t)‖, for the feedthrough part), each (N,).

    Recursive forms: a running sum (growing), a sliding sum (window), exponential forgetting.
    ``dt`` is ts for continuous plants (∫‖u‖² = Σ‖u_k‖² ts for held samples, current sample included:
    conservative), 1 for discrete ones.
    """
    u = np.asarray(u, float).reshape(u.shape[0], -1)
    sq = (u ** 2).sum(axis=1)
    inst = np.sqrt(sq)
    if how == "growing":
        l2 = np.sqrt(np.cumsum(sq) * dt)
        peak = np.maximum.accumulate(inst) if inst.size else inst
    elif how in ("window", "window_max"):
        c = np.cumsum(sq)
        s = c.copy()
        if nw < c.size:
            s[nw:] -= c[:-nw]
        l2 = np.sqrt(np.maximum(s, 0.0) * dt)
        if how == "window":
            peak = inst
        else:
            from numpy.lib.stride_tricks import sliding_window_view

            pad = np.concatenate([np.zeros(nw - 1), inst])
            peak = sliding_window_view(pad, nw).max(axis=1)
    elif how == "forgetting":
        a = float(forgetting if forgetting is not None else 1.0)
        acc, out = 0.0, np.empty_like(sq)
        for k, v in enumerate(sq):
            acc = a * acc + v
            out[k] = acc
        l2 = np.sqrt(out * dt)
        peak = inst
    else:
        raise ValueError(f"unknown u_measure {how!r}")  # programming error: the option schema enumerates them
    return {"l2": l2, "peak": peak, "inst": inst}


# ---- gains --------------------------------------------------------------------------------------------

def _kind_for(function: str, typ: str, bound_kind: str) -> str:
    if function in ("rms", "average"):
        return "l2" if bound_kind == "l2" else "peak"
    if function in ("peak",):
        if bound_kind == "peak":
            return "peak"
        return "peak" if typ == "peakpeak" else "peak2"
    raise NumericsError(f"norm-based threshold for evaluation function {function!r} is not defined "
                        "(use rms, average or peak)")


def channel_gain(ctx, cols: list[int], kind: str, unc: dict | None, opts: dict) -> dict:
    """Gain of the input columns ``cols`` (of the internal form) for ``kind`` ∈ {l2, peak, peak2}."""
    from fdi_cli.evaluation.norm import lmi_gains as U
    from fdi_cli.evaluation.norm.lft import nominal_lft, polytopic_vertices, sampled_lft, uncertainty_lft

    form, plant, gen = ctx.form, ctx.plant, ctx.generator
    book2 = bool(opts.get("book_gamma2"))
    # energy evaluation of a continuous system at the samples (the simulation and an on-line
    # implementation see r(t_k) for held inputs): the gain must bound Σ‖r(t_k)‖² ts, which the continuous
    # L2 gain does not (see uncertain.sampled_lft); peaks at the samples are ≤ the continuous peaks.
    ts = _sampling_period(ctx)
    sampled = kind == "l2" and ts is not None and opts.get("energy", "sampled") == "sampled"
    if unc is None or unc.get("kind") not in ("norm_bounded", "polytopic"):
        sys = form.system.columns(cols)
        if opts.get("lmi"):
            lft = nominal_lft(sys)
            out = _lft_gain(lft, kind, book2)
            return _with_sampled(out, sampled_lft(lft, ts), book2) if sampled else out
        out = _nominal_gain(sys, kind)
        return _with_sampled(out, sampled_lft(nominal_lft(sys), ts), book2, exact=True) if sampled else out
    s_u, s_d = form.slices["u"], form.slices["d"]
    if unc["kind"] == "norm_bounded":
        lft = uncertainty_lft(plant, gen, unc, "ud")
        # columns of the lft: u then d, same order as the internal form's u, d blocks
        loc = [c - s_u.start if s_u.start <= c < s_u.stop else (s_u.stop - s_u.start) + c - s_d.start for c in cols]
        out = _lft_gain(lft.columns(loc), kind, book2)
        if sampled:
            out = _with_sampled(out, sampled_lft(lft.columns(loc), ts), book2)
        return out
    verts = polytopic_vertices(plant, gen, unc, "ud")
    loc = [c - s_u.start if s_u.start <= c < s_u.stop else (s_u.stop - s_u.start) + c - s_d.start for c in cols]
    vs = [v.columns(loc) for v in verts]
    if kind == "l2":
        out = U.l2_gain_polytopic(vs)
        if sampled:
            out["warning"] = ("continuous polytope: the gain bounds ∫‖r‖² but not the sampled energy Σ‖r(t_k)‖² ts "
                              "(the ZOH image of a polytope is not a polytope); not covered")
        return out
    if kind == "peak":
        return U.peak_gain_polytopic(vs)
    return U.peak2_gains_polytopic(vs, book_gamma2=book2)


def _sampling_period(ctx) -> float | None:
    """ts when a continuous plant and generator are evaluated at samples, else None."""
    plant, gen = ctx.plant, ctx.generator
    if plant.discrete or getattr(gen, "discrete", False) or not plant.ts:
        return None
    return float(plant.ts)


def _with_sampled(out: dict, lft_s, book2: bool, exact: bool = False) -> dict:
    """γ = max(continuous γ, sampled-data γ of the ZOH LFT) for an energy (RMS) evaluation at the samples."""
    from fdi_cli.evaluation.norm import lmi_gains as U
    from fdi_cli.numerics.norms import _is_zero_system, hinf_norm, stable_part

    out = dict(out)
    gc = float(out["gamma"])
    out["gamma_continuous"] = gc
    if lft_s is None:
        out["gamma_sampled"] = None
        out["warning"] = ("uncertainty in A or C (G ≠ 0): the sampled-data energy Σ‖r(t_k)‖² ts has no exact "
                          "discrete LFT and is not covered by the continuous L2 gain")
        return out
    if exact and not lft_s.q:
        sys = lft_s.nominal()
        gs = 0.0 if _is_zero_system(sys) else hinf_norm(stable_part(sys, "sampled-data L2 gain"))
    else:
        gs = float(U.l2_gain_lmi(lft_s)["gamma"])
    out["gamma_sampled"] = gs
    if gs > gc:
        out["gamma"] = gs
        out["note"] = (out.get("note") or "") + (" ; " if out.get("note") else "") + \
            f"sampled-data gain (ZOH, Thm 9.2 form) {gs:.6g} > continuous {gc:.6g}: used"
    return out


def _lft_gain(lft, kind, book2):
    from fdi_cli.evaluation.norm import lmi_gains as U

    if kind == "l2":
        return U.l2_gain_lmi(lft)
    if kind == "peak":
        return U.peak_gain_lmi(lft)
    return U.peak2_gains_lmi(lft, book_gamma2=book2)


def _nominal_gain(sys, kind) -> dict:
    from fdi_cli.evaluation.norm.gain_checks import generalised_h2_dt_strict
    from fdi_cli.evaluation.norm.nominal import peak_gain_bound
    from fdi_cli.numerics.norms import _is_zero_system, generalised_h2_norm, hinf_norm, stable_part
    from fdi_cli.numerics.statespace import SS

    if _is_zero_system(sys):
        return {"gamma": 0.0, "gamma1": 0.0, "gamma2": 0.0, "lmi": None, "note": "zero transfer"}
    if kind == "l2":
        return {"gamma": hinf_norm(sys), "lmi": None, "note": "H∞ norm (exact)"}
    if kind == "peak":
        return {"gamma": peak_gain_bound(sys), "lmi": None, "note": "∫‖h‖₂ + ‖D‖₂ ≥ peak-to-peak gain"}
    st = stable_part(sys, "generalised H2 norm")
    D = st.D
    strict = SS(st.A, st.B, st.C, np.zeros_like(D), st.ts)
    g1 = generalised_h2_norm(strict) if not st.discrete else (generalised_h2_dt_strict(strict) if st.n else 0.0)
    return {"gamma1": g1, "gamma2": float(np.linalg.norm(D, 2)) if D.size else 0.0, "lmi": None,
            "note": "generalised H2 norm of the strictly proper part (Gramian) and ‖D‖₂"}


# ---- the threshold ------------------------------------------------------------------------------------

#: the keys of a gain result that are reported with each part of the threshold
_GAIN_KEYS = ("gamma", "gamma1", "gamma2", "lambda", "lmi", "note", "gamma_continuous", "gamma_sampled", "warning")
_THRESHOLD_NAMES = {"l2": "J_th,RMS,2", "peak": "J_th,peak,peak", "peak2": "J_th,peak,2"}


def compute(ctx, adaptive: bool) -> dict:
    """The norm-based threshold (``adaptive`` False, Secs. 9.4–9.7) or threshold generator (True, Sec. 9.8).

    Parameters
    ----------
    ctx : ThresholdContext
        The plant, generator, internal form, evaluation function and window, options and known input.
    adaptive : bool
        Threshold generator J_th(t) = J_th,d + γ_u·‖u‖(t) instead of a constant threshold.

    Returns
    -------
    dict
        ``value`` (float, or the (N,) series of the generator), ``parts`` (one per disturbance group),
        ``known_input``, ``constant_part``, ``uncertainty``, ``threshold_kind``, ``formula``, ``bound``, ``basis``.

    Raises
    ------
    NumericsError
        When the evaluation function has no norm bound, a disturbance has no bound, or an LMI fails.
    """
    opts = ctx.options
    unc = None if opts.get("uncertainty") == "nominal" else _uncertainty(ctx)
    typ = opts.get("type") or "auto"
    fn = ctx.function
    if fn not in ("rms", "average", "peak"):
        raise NumericsError(f"norm-based threshold: evaluation function {fn!r} has no norm bound (use rms, average, peak)")
    if typ == "rms2" and fn == "peak":
        raise NumericsError("type rms2 bounds the RMS evaluation; the evaluation function is peak")
    parts, const = _disturbance_parts(ctx, fn, typ, unc)
    N = ctx.t.size if ctx.t is not None else 1
    var, u_part = _known_input_part(ctx, fn, typ, unc, N, adaptive)
    series = np.full(N, const) + var
    return _summary(ctx, parts, u_part, const, series, unc, adaptive)


def _disturbance_parts(ctx, fn: str, typ: str, unc: dict | None) -> tuple[list[dict], float]:
    """One part per disturbance group (its gain × its bound, eqs. 9.31–9.33, 9.52, 9.65) and their sum."""
    plant, opts, T = ctx.plant, ctx.options, ctx.window_measure
    d0 = ctx.form.slices["d"].start
    parts, const = [], 0.0
    for g in plant.disturbances:
        if g.bound is None:
            raise NumericsError(f"disturbance {g.name} has no bound: a norm-based threshold needs one")
        kind = _kind_for(fn, typ, g.bound_kind)
        gg = channel_gain(ctx, [d0 + c for c in g.cols], kind, unc, opts)
        if kind == "l2":
            c = gg["gamma"] * g.bound / math.sqrt(T)
            formula = f"{gg['gamma']:.6g}·{g.bound:g}/√{T:g}"
        elif kind == "peak":
            c = gg["gamma"] * g.bound
            formula = f"{gg['gamma']:.6g}·{g.bound:g}"
        else:
            dinf = _delta_inf(g, opts, plant, gg)
            c = gg["gamma1"] * g.bound + gg["gamma2"] * dinf
            formula = f"{gg['gamma1']:.6g}·{g.bound:g} + {gg['gamma2']:.6g}·{dinf:g}"
        parts.append({"disturbance": g.name, "bound_kind": g.bound_kind, "bound": g.bound, "kind": kind,
                      **{k: v for k, v in gg.items() if k in _GAIN_KEYS},
                      "contribution": c, "formula": formula})
        const += c
    return parts, const


def _known_input_part(ctx, fn: str, typ: str, unc: dict | None, N: int, adaptive: bool):
    """The term of the known input u (Sec. 9.8): (its (N,) series or 0.0, its report entry or None). Only an
    uncertain plant has one: the generator decouples u from the nominal plant (R_u = 0)."""
    plant, opts, T = ctx.plant, ctx.options, ctx.window_measure
    ku = plant.ku
    if not ku:
        return 0.0, None
    if unc is None:
        return 0.0, {"note": "nominal plant: the generator decouples u (R_u = 0), no u term"}
    s_u = ctx.form.slices["u"]
    ukind = "l2" if fn in ("rms", "average") else ("peak" if typ == "peakpeak" else "peak2")
    gu = channel_gain(ctx, list(range(s_u.start, s_u.stop)), ukind, unc, opts)
    u = ctx.plant_input if ctx.plant_input is not None else np.zeros((N, ku))
    if u.shape[1] != ku:
        raise NumericsError("threshold generator: the known input has "
                            f"{u.shape[1]} channels but the plant {ku} inputs (closed loop: the plant input u "
                            "is needed, not the reference)")
    how = opts.get("u_measure") or "growing"
    dt = 1.0 if plant.discrete else float(plant.ts or 1.0)
    um = u_measures(u, ctx.nw, dt, how, opts.get("forgetting"))
    if not adaptive:  # constant threshold: the bounds δ_u are the run's maxima (or given)
        for key, opt in (("l2", "delta_u_2"), ("peak", "delta_u_inf"), ("inst", "delta_u_inf")):
            um[key] = np.full(N, float(opts[opt]) if opts.get(opt) is not None else float(um[key].max(initial=0)))
    if ukind == "l2":
        var = gu["gamma"] * um["l2"] / math.sqrt(T)
        uformula = f"{gu['gamma']:.6g}·‖u‖₂/√{T:g}"
    elif ukind == "peak":
        var = gu["gamma"] * um["peak"]
        uformula = f"{gu['gamma']:.6g}·‖u‖_peak"
    else:
        var = gu["gamma1"] * um["l2"] + gu["gamma2"] * um["inst"]
        uformula = f"{gu['gamma1']:.6g}·‖u‖₂ + {gu['gamma2']:.6g}·‖u(t)‖"
    u_part = {"kind": ukind, **{k: v for k, v in gu.items() if k in _GAIN_KEYS and k != "note"},
              "u_measure": how, "formula": uformula}
    return var, u_part


def _summary(ctx, parts: list[dict], u_part: dict | None, const: float, series: np.ndarray, unc: dict | None,
             adaptive: bool) -> dict:
    """The threshold's result: its value, parts, the formula, what it bounds and its basis in the book."""
    kinds = sorted({p["kind"] for p in parts} | ({u_part["kind"]} if u_part and "kind" in u_part else set()))
    label = " + ".join(_THRESHOLD_NAMES[k] for k in kinds) or "0"
    unc_txt = "nominal plant" if unc is None else f"{unc['kind'].replace('_', '-')} uncertainty"
    formula = " + ".join([p["formula"] for p in parts] + ([u_part["formula"]] if u_part and "formula" in u_part else []))
    out = {"value": series if (adaptive and u_part and "formula" in u_part) else float(series.max()),
           "parts": parts, "known_input": u_part, "constant_part": const, "uncertainty": unc_txt,
           "threshold_kind": label, "formula": f"J_th{'(t)' if adaptive else ''} = {formula or '0'}",
           "bound": "sup of J over every disturbance within its bound" + ("" if unc is None else
                                                                          " and every admissible uncertainty"),
           "basis": f"{label} for the {unc_txt} (Ding 2008, Secs. 9.4–9.7, Algs 9.1–9.6"
                    + (", threshold generator Sec. 9.8" if adaptive else "") + "): a bound on the fault-free "
                    "evaluation for all disturbances within their bounds"
                    + ("" if unc is None else " and all admissible uncertainty")}
    if ctx.plant.Qw is not None or ctx.plant.Rv is not None:
        out["warning"] = "noise is declared but a norm-based threshold does not cover it"
    return out


def _delta_inf(g, opts, plant, gg) -> float:
    if gg.get("gamma2", 0.0) == 0.0:
        return 0.0
    if opts.get("delta_d_inf") is not None:
        return float(opts["delta_d_inf"])
    if plant.discrete or plant.ts is None:
        return float(g.bound)  # ‖d(k)‖ ≤ ‖d‖₂ for sequences
    raise NumericsError(f"J_th,peak,2: disturbance {g.name} reaches r through a feedthrough, so its peak bound "
                        "δ_d,∞ is needed (threshold option delta_d_inf), or use evaluation.function: rms")


OPTIONS = Map({
    "type": F(Str("rms2 (Alg 9.1/9.2), peakpeak (9.3/9.4), peak2 (9.5/9.6); auto: from the evaluation function "
                  "and the bound kinds", enum=list(TYPES)), default="auto"),
    "uncertainty": F(Str("use the declared uncertainty (auto) or the nominal plant", enum=["auto", "nominal"]),
                     default="auto"),
    "u_measure": F(Str("online u-measure (Sec. 9.8): growing (default, rigorous: ‖u‖ over [0, t]); window, window_max, forgetting: book convention (not a rigorous bound: r remembers u from before the window)",
                       enum=["growing", "window", "window_max", "forgetting"]), default="growing"),
    "forgetting": F(Num("forgetting factor α of the recursive ‖u‖² (u_measure: forgetting)", exclusive_minimum=0.0,
                        maximum=1.0)),
    "delta_u_2": F(Num("constant threshold: bound on ‖u‖₂ (default: the simulated input's)", minimum=0.0)),
    "delta_u_inf": F(Num("constant threshold: bound on ‖u‖_peak (default: the simulated input's)", minimum=0.0)),
    "delta_d_inf": F(Num("peak bound of the l2-bounded disturbances for the γ2 feedthrough term", minimum=0.0)),
    "book_gamma2": F(Bool("use the book's squared γ2 of (9.57)/(9.66) linearly (default: its square root)"),
                     default=False),
    "lmi": F(Bool("nominal plant: compute the gains by the LMIs instead of the exact norms"), default=False),
    "energy": F(Str("RMS evaluation of a continuous plant at the samples: sampled (rigorous: γ bounds Σ‖r(t_k)‖² ts "
                    "for held inputs) or continuous (the book's ∫‖r‖² dt gain; not a bound for the sampled "
                    "evaluation)", enum=["sampled", "continuous"]), default="sampled"),
})

THRESHOLDS = [
    ThresholdMethod("norm-lmi", "Ding 2008, Secs. 9.4–9.7, Algs 9.1–9.6",
                    "constant J_th,RMS,2 / J_th,peak,peak / J_th,peak,2 for the nominal plant or norm-bounded / "
                    "polytopic uncertainty (LMIs re-verified), u treated as bounded",
                    OPTIONS, lambda ctx: compute(ctx, adaptive=False), far_per=()),
    ThresholdMethod("generator", "Ding 2008, Sec. 9.8, eqs. 9.71–9.73",
                    "threshold generator J_th(t) = J_th,d + γ_u·‖u‖(t) from the online measure of the known input",
                    OPTIONS, lambda ctx: compute(ctx, adaptive=True), far_per=()),
]
