"""Benchmark: threshold computation time per method on the five benchmarks, and the cost per sample of
the recursive (on-line) evaluation for 10⁴ parallel runs (Ding 2008, Ch. 9–11 methods of fdi_cli.evaluation).

    .venv/bin/python bench/thresholds.py
"""

from __future__ import annotations

import time

import numpy as np

BENCHES = ["dc_motor", "ehsa", "inverted_pendulum", "three_tank", "vehicle_lateral"]
METHODS = ["norm", "norm-lmi", "generator", "chi2", "randomized", "simulation"]


def threshold_times():
    from fdi_cli import pipeline
    from fdi_cli.evaluation.functions import prepare_options
    from fdi_cli.evaluation.registry import ThresholdContext, get_threshold
    from fdi_cli.model.options import validate_options
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, window_samples
    from fdi_cli.spec import load_spec

    rows = []
    for b in BENCHES:
        spec = load_spec(b)
        spec.plant.meta["uncertainty"] = spec.uncertainty
        try:
            d = pipeline.design_one(spec, spec.designs[0])
        except Exception as exc:  # noqa: BLE001
            rows.append((b, "design", None, f"{type(exc).__name__}: {exc}"[:80]))
            continue
        plant, sim = spec.plant, spec.simulation
        gen = d.result.generator.system
        nw = window_samples(spec.evaluation.get("window"), plant.ts)
        for m in METHODS:
            fn = "chi2" if m == "chi2" else spec.evaluation["function"]
            try:
                opts = prepare_options(fn, {}, d.form, plant) if m == "chi2" else {}
            except Exception:  # noqa: BLE001 — no noise declared: chi2 n/a (reported below)
                opts = {}
            setup = SimulationSetup(plant, spec.controller, gen, sim, 50, 1, plant.ts)
            base, _, exo = fault_free_runs(setup, 1)

            def J_of(r, fn=fn, opts=opts):
                from fdi_cli.evaluation.functions import evaluate

                return evaluate(r, fn, nw, opts)

            meth = get_threshold(m)
            o = validate_options(meth.options, {"samples": 2000} if m == "randomized" else {}, "evaluation.threshold", None)
            ctx = ThresholdContext(plant=plant, form=d.form, generator=gen, function=fn, nw=nw,
                                   window_measure=nw if plant.discrete else nw * plant.ts, options=o,
                                   far=None if m in ("norm", "norm-lmi", "generator") else (0.05 if m == "randomized" else 0.01), evaluate=J_of,
                                   fault_free=lambda c, s: fault_free_runs(SimulationSetup(plant, spec.controller, gen,
                                                                                            sim, c, 1, plant.ts), s)[0],
                                   known_input=exo.common, t=base.t, default_runs=200, seed=1)
            t0 = time.perf_counter()
            try:
                out = meth.compute(ctx)
                v = np.asarray(out["value"])
                rows.append((b, m, time.perf_counter() - t0, f"J_th max = {float(v.max()):.4g}"))
            except Exception as exc:  # noqa: BLE001
                rows.append((b, m, time.perf_counter() - t0, f"n/a ({type(exc).__name__}: {str(exc)[:70]})"))
    return rows


def online_cost(runs: int = 10_000, steps: int = 200, nr: int = 3, nw: int = 50):
    from fdi_cli.evaluation.functions import OnlineEvaluator

    rng = np.random.default_rng(0)
    r = rng.standard_normal((steps, runs, nr))
    out = []
    for fn, opts in [("rms", {}), ("average", {}), ("chi2", {"weight": np.eye(nr)}), ("rms", {"forgetting": 0.98}),
                     ("peak", {}), ("trend", {})]:
        ev = OnlineEvaluator(fn, nw, opts, nr, runs)
        t0 = time.perf_counter()
        for k in range(steps):
            ev.step(r[k])
        dt = (time.perf_counter() - t0) / steps
        out.append((fn + (" (forgetting)" if "forgetting" in opts else ""), dt))
    return out


if __name__ == "__main__":
    print("threshold computation time per method (s)")
    for b, m, dt, note in threshold_times():
        print(f"  {b:18s} {m:11s} {'' if dt is None else f'{dt:8.3f}'}  {note}")
    print("recursive evaluation, 10^4 parallel runs, n_r = 3, window 50: time per sample")
    for fn, dt in online_cost():
        print(f"  {fn:20s} {dt * 1e3:8.3f} ms/sample  ({dt / 1e4 * 1e9:.1f} ns per run-sample)")
