"""Several designs at the same norm-based FAR: which of them detect which test faults (Ding 2008, Sec. 12.2.4,
Thms 12.4–12.6), by simulating the residual energy of every generator composed with the plant."""

from __future__ import annotations

import math

import numpy as np

from fdi_cli.design.base import DesignResult
from fdi_cli.design.integrated.far_fdr import default_delta_d
from fdi_cli.design.integrated.monte_carlo import l2_energy, sim_grid, stable_residual
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.statespace import SS

DEFAULT_COMPARE = ("integrated", "unified", "h2h2", "hinf-to-hminus", "uido")


def _design_entry(plant, entry):
    """(label, SS generator | None, reason | None, section) for a method entry: a registered name,
    (label, name, options), or (label, SS) / (label, DesignResult) for a generator built elsewhere."""
    from fdi_cli.design.registry import get_method
    from fdi_cli.errors import FdiError
    from fdi_cli.model.options import validate_options

    if isinstance(entry, str):
        label, name, options = entry, entry, {}
    elif len(entry) == 2 and isinstance(entry[1], (SS, DesignResult)):
        obj = entry[1]
        sys = obj if isinstance(obj, SS) else obj.generator.system
        return entry[0], sys, None, "given"
    elif len(entry) == 3:
        label, name, options = entry
    else:
        raise ValueError(f"compare_at_far: method entry {entry!r} is not a name, (label, name, options) or (label, SS)")  # programming error: Python API argument (the spec schema checks it)
    try:
        m = get_method(name)
    except KeyError:
        return label, None, f"unknown method {name!r}", ""
    reason = m.applies(plant)
    if reason:
        return label, None, reason, m.section
    try:
        opts = validate_options(m.options, dict(options or {}), f"compare.{label}", None)
        res = m.design(plant, opts)
    except FdiError as exc:
        return label, None, str(exc), m.section
    return label, res.generator.system, None, m.section


def _fault_profiles(plant, test_faults, t: np.ndarray, edt: float) -> dict:
    """label -> (N, k_f) fault signal on the grid t (zero after the signal window)."""
    from fdi_cli.simulate.signals import fault_signal

    kf, N = plant.kf, t.size
    T = t[-1] + (t[1] - t[0] if N > 1 else 1.0)

    def pulse(vec):
        vec = np.asarray(vec, float).reshape(kf)
        sig = np.outer(np.ones(N), vec)
        nrm = math.sqrt(float((sig ** 2).sum()) * edt)
        return sig / max(nrm, 1e-300)

    out = {}
    if test_faults is None:
        for f in plant.additive_faults:
            v = np.zeros(kf)
            v[f.column] = 1.0
            out[f.name] = pulse(v)
        return out
    for label, spec in dict(test_faults).items():
        if isinstance(spec, str):
            f = plant.fault(spec)
            v = np.zeros(kf)
            v[f.column] = 1.0
            out[label] = pulse(v)
        elif isinstance(spec, dict):
            if "fault" in spec:
                v = np.zeros(kf)
                v[plant.fault(spec["fault"]).column] = 1.0
            else:
                v = np.asarray(spec["vector"], float).reshape(kf)
            scen = {"start": spec.get("start", 0.0), "shape": spec.get("shape", "step"),
                    "magnitude": spec.get("magnitude", 1.0), "frequency": spec.get("frequency"),
                    "duration": spec.get("duration"), "slope": spec.get("slope")}
            prof = fault_signal(scen, t)
            if spec.get("duration") is not None and scen["shape"] != "pulse":
                prof = np.where(t < scen["start"] + spec["duration"], prof, 0.0)
            out[label] = prof[:, None] * v[None, :]
        else:
            arr = np.asarray(spec, float)
            if arr.ndim == 1:
                out[label] = pulse(arr)
            else:
                if arr.shape[1] != kf or arr.shape[0] > N:
                    raise ValueError(f"test fault {label!r}: expected (≤ {N}, {kf}) samples, got {arr.shape}")  # programming error: Python API argument (the spec schema checks it)
                sig = np.zeros((N, kf))
                sig[:arr.shape[0]] = arr
                out[label] = sig
    del T
    return out


def compare_at_far(plant, far: float, methods=DEFAULT_COMPARE, test_faults=None, delta_d: float | None = None,
                   duration: float | None = None, ts: float | None = None, settle: float | None = None) -> dict:
    """Design each applicable method and set its threshold at the same norm-based FAR, then report
    for every test fault whether it is detected (Ding 2008, Sec. 12.2.4, Thms 12.4–12.6).

    For each generator: γ = ‖R_d‖∞ of the composition generator ∘ plant, J_th = (1 − FAR) γ δ_d
    (12.19), and per test fault f (d = 0) the residual energy ‖r_f‖₂ (simulated until it has decayed,
    so it is the L2 norm on [0, ∞)). A fault is ``detected`` if ‖r_f‖₂ > J_th (detected in the absence
    of d — the membership test of the SDF (12.17) with d = 0) and ``detected_for_all_d`` if
    ‖r_f‖₂ − γ δ_d > J_th (the conservative test: detected whatever the admissible
    d). ``margin`` = ‖r_f‖₂ / J_th. Both tests are monotone in ‖r_f‖₂/γ, which the unified solution
    maximises for every fault signal (‖Q Ḡ_f f‖₂ ≤ ‖Q Ḡ_d‖∞ ‖G_do⁻¹ Ḡ_f f‖₂), so its SDF contains the
    others' (Thm 12.6).

    ``methods``: registered names (default options), (label, name, options) or (label, SS | DesignResult)
    for generators built elsewhere ([u; y] → r). ``test_faults``: None (one unit-energy pulse per
    declared additive fault), or a dict label → fault name | k_f vector (unit-energy pulse in that
    direction) | dict(fault or vector, shape, magnitude, start, duration, frequency [Hz], as
    :func:`fdi_cli.simulate.signals.fault_signal`) | (N, k_f) samples on the grid. Returns a
    JSON-serialisable dict.
    """
    from fdi_cli.model.internal import internal_form, relative_transfer
    from fdi_cli.numerics.norms import hinf_norm
    from fdi_cli.simulate.lti import simulate

    if not 0.0 <= far <= 1.0:
        raise ValueError(f"far must be in [0, 1], got {far}")  # programming error: Python API argument (the spec schema checks it)
    delta_d = float(delta_d) if delta_d is not None else default_delta_d(plant)
    designs, info = [], {}
    for entry in methods:
        label, sysg, reason, section = _design_entry(plant, entry)
        if sysg is None:
            info[label] = {"applies": False, "reason": reason, "section": section}
            continue
        form = internal_form(plant, sysg)
        try:
            Rd = stable_residual(form.block("d")) if plant.kd else None
            Rf = stable_residual(form.block("f"))
        except NumericsError as exc:
            info[label] = {"applies": False, "reason": f"unstable residual: {exc}", "section": section}
            continue
        decoupled = Rd is None or relative_transfer(plant, sysg, "d") <= defaults["decoupling_rtol"]
        gamma = 0.0 if decoupled else hinf_norm(Rd)  # exact decoupling: γ is rounding noise, take 0
        jth = (1.0 - far) * gamma * delta_d
        info[label] = {"applies": True, "reason": None, "section": section, "gamma": float(gamma),
                       "threshold_l2": float(jth), "order": int(sysg.n), "decoupled_from_d": bool(decoupled),
                       "known_input_decoupling": float(relative_transfer(plant, sysg, "u")) if plant.ku else 0.0}
        floor = 1e-7 * float(hinf_norm(Rf)) if Rf.n_inputs else 0.0
        designs.append((label, Rf, gamma, jth, floor))
    out = {"far": float(far), "delta_d": delta_d, "methods": info, "faults": {}, "detected_by": {},
           "basis": "J = ‖r‖₂; J_th = (1 − FAR) ‖R_d‖∞ δ_d (Ding 2008, (12.19)); detected: ‖r_f‖₂ > J_th (d = 0); "
                    "detected_for_all_d: ‖r_f‖₂ − γ δ_d > J_th"}
    if not designs:
        return out
    tsg, n_sig, n_tot = sim_grid([d[1] for d in designs], duration, ts, settle)
    edt = plant.time_domain.sample_duration(tsg)
    t = np.arange(n_sig) * tsg
    profiles = _fault_profiles(plant, test_faults, t, edt)
    out.update({"ts": tsg, "signal_duration": n_sig * tsg, "run_duration": n_tot * tsg})
    sims = {label: Rf.c2d(tsg) for label, Rf, _, _, _ in designs}
    for flabel, sig in profiles.items():
        U = np.zeros((1, n_tot, plant.kf))
        U[0, :n_sig] = sig
        fen = float(l2_energy(U, edt)[0])
        res = {}
        for label, _, gamma, jth, floor in designs:
            rf = float(l2_energy(simulate(sims[label], U), edt)[0])
            seen = rf > floor * fen  # not a numerical cancellation (decoupled fault)
            res[label] = {"residual_l2": rf, "gain": rf / fen if fen > 0 else None,
                          "margin": rf / jth if jth > 0 else None,
                          "detected": bool(seen and rf > jth),
                          "detected_for_all_d": bool(seen and rf - gamma * delta_d > jth),
                          "normalised_residual": rf / gamma if gamma > 0 else None}
        out["faults"][flabel] = {"fault_l2": fen, "results": res}
        out["detected_by"][flabel] = [lab for lab, v in res.items() if v["detected"]]
    return out
