"""Benchmark: nonlinear Monte Carlo simulation (vectorised RK4 over runs) vs the linear vectorised simulator.

Prints the cost per run-sample of both and their ratio for the three-tank (open loop, Ding 2008, Sec. 3.7.3)
and the inverted pendulum (closed loop, Sec. 3.7.2), for several numbers of runs, and the per-evaluation cost
of the compiled right-hand side (all runs at once).

    .venv/bin/python bench/nonlinear.py [--runs 1,50,200,1000] [--duration-scale 1.0]
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np

from fdi_cli.model.linearise import NonlinearPlant
from fdi_cli.pipeline import design_one
from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs
from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs
from fdi_cli.spec import load_spec


def bench(name: str, runs_list, scale: float) -> None:
    spec = load_spec(name)
    gen = design_one(spec, spec.designs[0]).result.generator.system
    sim = dict(spec.simulation, duration=spec.simulation["duration"] * scale)
    model = NonlinearPlant(spec.nonlinear, spec.plant)
    print(f"\n{name}: {'closed' if spec.controller is not None else 'open'} loop, ts = {spec.plant.ts}, "
          f"duration = {sim['duration']:g} s")
    print(f"{'runs':>6} {'N':>6} {'substeps':>8} {'linear [us/run-sample]':>24} {'nonlinear [us/run-sample]':>26} "
          f"{'ratio':>8}")
    for runs in runs_list:
        setup = SimulationSetup(spec.plant, spec.controller, gen, sim, runs, 1, spec.plant.ts)
        N = setup.t.size
        t0 = time.perf_counter()
        fault_free_runs(setup, 1)
        t_lin = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, nasm, _ = nonlinear_fault_free_runs(setup, 1, model)
        t_nl = time.perf_counter() - t0
        per = 1e6 / (runs * N)
        print(f"{runs:>6} {N:>6} {nasm.substeps:>8} {t_lin * per:>24.3f} {t_nl * per:>26.3f} {t_nl / t_lin:>8.1f}")
    for runs in (1, 200, 1000):
        x = np.tile(model.x0, (runs, 1)) * 1.01 + 0.01
        u = np.tile(model.u0, (runs, 1))
        d = np.zeros((runs, spec.plant.kd))
        reps = 500
        dt = timeit.timeit(lambda x=x, u=u, d=d: model.evaluate(x, u, 0.0, {}, d), number=reps) / reps
        print(f"  RHS + outputs, {runs:>5} runs: {dt * 1e6:8.1f} us per evaluation ({dt * 1e9 / runs:8.1f} ns per run)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", default="1,50,200,1000")
    ap.add_argument("--duration-scale", type=float, default=1.0)
    a = ap.parse_args()
    runs = [int(r) for r in a.runs.split(",")]
    for name in ("three_tank", "inverted_pendulum"):
        bench(name, runs, a.duration_scale)


if __name__ == "__main__":
    main()
