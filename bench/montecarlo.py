"""Vectorised Monte Carlo simulator vs a per-run python-control loop (three-tank benchmark).

The installation (plant + fdf residual generator of specs/benchmarks/three_tank.yaml, discretised
by ZOH at the spec's ts) is simulated for RUNS runs with the same random exogenous inputs
(known input, bounded disturbances, process and measurement noise) by

* fdi_cli.simulate.lti.simulate  (all runs in one numpy recursion), and
* control.forced_response        (one call per run),

the outputs are compared (max relative difference, target <= 1e-9), and the speed ratio is printed
(target >= 50x). Finally the whole pipeline.assess (threshold + fault-free runs + all scenarios) is
timed at RUNS runs.

    .venv/bin/python bench/montecarlo.py [RUNS]
"""

from __future__ import annotations

import os
import sys
import time

# the setting of the CLI (fdi_cli/cli.py), for both contenders: single-threaded BLAS
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np


def main(runs: int = 1000) -> int:
    import control

    from fdi_cli.pipeline import assess, design_one
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.montecarlo import SimulationSetup, _exogenous, _run
    from fdi_cli.spec import load_spec

    spec = load_spec("three_tank")
    outcome = design_one(spec, spec.designs[0])
    gen = outcome.result.generator.system
    plant = spec.plant
    asm = assemble(plant, spec.controller, gen)
    sysd = asm.system
    setup = SimulationSetup(plant, spec.controller, gen, spec.simulation, runs, 1, plant.ts)
    rng = np.random.default_rng([1, 1])
    exo = _exogenous(setup, asm, runs, rng)
    x0 = np.zeros(sysd.n)
    N = exo.common.shape[0]

    # the pipeline's path: known input once, random inputs (d, w, v columns) for all runs, r outputs
    t0 = time.perf_counter()
    Y_vec = _run(sysd, exo, x0, asm, setup.t).r
    t_vec = time.perf_counter() - t0

    # baseline: one control.forced_response per run on the full installation, same signals
    cols = exo.common_cols + exo.random_cols
    ro = asm.outputs["r"]
    full = sysd.columns(cols).rows(list(range(ro.start, ro.stop)))
    csys = control.ss(full.A, full.B, full.C, full.D, full.ts)
    T = np.arange(N) * sysd.ts
    Y_loop = np.empty_like(Y_vec)
    t0 = time.perf_counter()
    for i in range(runs):
        U = np.hstack([exo.common, exo.random[i]])
        Y_loop[i] = np.asarray(control.forced_response(csys, T, U.T, X0=x0).outputs).reshape(full.n_outputs, N).T
    t_loop = time.perf_counter() - t0

    scale = np.abs(Y_loop).max(axis=(0, 1))
    scale[scale == 0] = 1.0
    rel = float((np.abs(Y_vec - Y_loop) / scale).max())
    ratio = t_loop / t_vec

    t0 = time.perf_counter()
    threshold, assessment, _ = assess(spec, outcome, runs=runs, seed=1)
    t_assess = time.perf_counter() - t0

    print(f"three_tank installation: n = {sysd.n}, nonzero exogenous inputs = {len(cols)} of {sysd.n_inputs}, "
          f"residual outputs = {full.n_outputs}, samples = {N}, runs = {runs}")
    print(f"{'what':<44} {'seconds':>9}")
    print("-" * 54)
    print(f"{'vectorised fdi_cli.simulate.lti.simulate':<44} {t_vec:>9.3f}")
    print(f"{'per-run control.forced_response loop':<44} {t_loop:>9.3f}")
    print(f"{'pipeline.assess (threshold + FAR + scenarios)':<44} {t_assess:>9.3f}")
    print("-" * 54)
    print(f"speed ratio loop / vectorised: {ratio:.1f}x (target >= 50x) {'ok' if ratio >= 50 else 'BELOW TARGET'}")
    print(f"max relative difference: {rel:.2e} (target <= 1e-9) {'ok' if rel <= 1e-9 else 'MISMATCH'}")
    print(f"assess: threshold {threshold['value']:.6g} ({threshold['method']}), FAR {assessment['far']:.4g}, "
          f"{len(assessment['scenarios'])} scenarios")
    return 0 if rel <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000))
