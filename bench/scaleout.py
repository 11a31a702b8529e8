"""Scale-out of the chunked Monte Carlo (fdi_cli/simulate/chunked.py): local vs a Dask LocalCluster.

On the three-tank benchmark design (specs/benchmarks/three_tank.yaml, its threshold), measured in the same run:

* throughput in run-samples/s (runs × samples per run / wall time) of the fault-free and scenario Monte Carlo,
  in this process and on a LocalCluster of 1 and 2 single-threaded workers, for several chunk sizes, with the
  ratio to the local run of the same chunk size;
* the overhead per Dask task (a trivial task mapped many times), and the chunk size from which a 1-worker
  cluster costs at most 10 % more than the local run (the chunk size where Dask stops costing more than it gains
  with 2 workers is where the 2-worker ratio exceeds 1);
* a large fault-free Monte Carlo (default 10⁶ runs, no scenarios) chunk by chunk: its peak RSS
  (resource.getrusage, this process and the workers) and its FAR, local and on the cluster (they must agree
  exactly).

    .venv/bin/python -u bench/scaleout.py [RUNS_LARGE] [RUNS_THROUGHPUT]   (default 1000000 2048; 0 skips a part)
"""

from __future__ import annotations

import os
import resource
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np


def _task(runs: int, scenarios: bool):
    from fdi_cli.evaluation.functions import prepare_options
    from fdi_cli.pipeline import assess, design_one
    from fdi_cli.simulate.chunked import MonteCarloTask
    from fdi_cli.simulate.montecarlo import SimulationSetup, window_samples
    from fdi_cli.spec import load_spec

    spec = load_spec("three_tank")
    d = design_one(spec, spec.designs[0])
    series = assess(spec, d, runs=64)[2]["threshold"]
    p, ev = spec.plant, spec.evaluation
    setup = SimulationSetup(p, spec.controller, d.result.generator.system, spec.simulation, runs,
                            int(spec.simulation["seed"]), p.ts)
    return MonteCarloTask(setup, ev["function"], window_samples(ev.get("window"), p.ts),
                          prepare_options(ev["function"], ev.get("options") or {}, d.form, p), np.asarray(series),
                          list(spec.simulation["scenarios"]) if scenarios else [])


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _noop(i):
    return i


def _throughput(runs: int, local, clusters) -> None:
    """The throughput table (run-samples/s by chunk size and executor) and the overhead per task."""
    from fdi_cli.simulate.chunked import monte_carlo

    task = _task(runs, scenarios=True)
    N = task.setup.t.size
    print(f"three_tank: {runs} runs x {N} samples, {len(task.scenarios)} scenarios (fault-free + each scenario)")
    for ex in clusters.values():
        monte_carlo(task, 64 * 8, ex)  # warm-up: imports and the task on every worker
    ntasks = 200
    _, t_noop = _timed(lambda: clusters[2].map(_noop, range(ntasks)))
    print(f"Dask overhead per task (trivial task x {ntasks}, 2 workers): {1e3 * t_noop / ntasks:.2f} ms")
    print(f"{'chunk':>6} {'tasks':>5} {'local run-samples/s':>20} {'1 worker':>10} {'ratio':>6} "
          f"{'2 workers':>10} {'ratio':>6}")
    ref = None
    for chunk in (128, 512, runs):
        res_l, t_l = _timed(lambda: monte_carlo(task, chunk, local))
        rates = []
        for ex in clusters.values():
            res_d, t_d = _timed(lambda: monte_carlo(task, chunk, ex))
            assert res_d["far"] == res_l["far"] and res_d["scenarios"] == res_l["scenarios"]
            rates.append((runs * N / t_d, t_l / t_d))
        ref = ref or res_l
        assert res_l["far"] == ref["far"] and res_l["scenarios"] == ref["scenarios"]  # any chunk size
        print(f"{chunk:>6} {res_l['chunks']:>5} {runs * N / t_l:>20.3g} {rates[0][0]:>10.3g} {rates[0][1]:>6.2f} "
              f"{rates[1][0]:>10.3g} {rates[1][1]:>6.2f}")
    print("statistics identical for every chunk size and executor: yes")


def _large(runs: int, local, cluster) -> None:
    """A fault-free Monte Carlo of ``runs`` runs in chunks: time, FAR and peak RSS, local and on ``cluster``."""
    from fdi_cli.simulate.chunked import default_chunk, monte_carlo

    big = _task(runs, scenarios=False)
    N = big.setup.t.size
    chunk = default_chunk(big.setup)
    res_l, t_l = _timed(lambda: monte_carlo(big, chunk, local))
    rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{runs} fault-free runs, local, chunks of {chunk}: {t_l:.1f} s ({runs * N / t_l:.3g} run-samples/s), "
          f"FAR {res_l['far']['far']:.6g} ({res_l['far']['false_alarm_runs']} runs), peak RSS of this process "
          f"{rss_self:.0f} MB (the residuals of all runs at once: {runs * N * 8 / 2**20:.0f} MB per channel)")
    res_d, t_d = _timed(lambda: monte_carlo(big, chunk, cluster))
    rss = max(cluster.client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss).values()) / 1024
    print(f"{runs} fault-free runs, 2 workers: {t_d:.1f} s (ratio to local {t_l / t_d:.2f}), FAR "
          f"{res_d['far']['far']:.6g}, peak RSS per worker {rss:.0f} MB; identical to local: {res_d['far'] == res_l['far']}")


def main(runs_large: int = 1_000_000, runs: int = 2048) -> int:
    """``runs`` = 0 skips the throughput table, ``runs_large`` = 0 the large Monte Carlo."""
    from fdi_cli.executor import DaskExecutor, LocalExecutor

    local = LocalExecutor()
    clusters = {w: DaskExecutor(workers=w) for w in (1, 2)}
    try:
        if runs:
            _throughput(runs, local, clusters)
        if runs_large:
            _large(runs_large, local, clusters[2])
    finally:
        for ex in clusters.values():
            ex.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:])))
