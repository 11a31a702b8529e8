"""Chunked Monte Carlo (fdi_cli/simulate/chunked.py): FAR, FDR and delays bit-identical to one in-process pass over
all runs, for any chunk size and on a Dask LocalCluster of 1, 2 and 4 workers (one cluster of 2 on the reduced budget of
``make test``, see tests/budget.py), on every bundled benchmark."""

from __future__ import annotations

import numpy as np
import pytest
from budget import SLOW

from fdi_cli.evaluation.functions import evaluate, prepare_options
from fdi_cli.pipeline import design_one
from fdi_cli.simulate.chunked import MonteCarloTask, chunk_spans, default_chunk, monte_carlo
from fdi_cli.simulate.montecarlo import (
    RUN_BLOCK,
    SimulationSetup,
    alarms,
    detection_statistics,
    far_statistics,
    fault_free_runs,
    run_block_rng,
    scenario_runs,
    window_samples,
)
from fdi_cli.simulate.reduction import merge_top, threshold_order_statistic, top_needed
from fdi_cli.spec import load_spec

# the whole module on one pytest-xdist worker: the benchmark cases (module fixture) and the shared Dask cluster
pytestmark = pytest.mark.xdist_group("dask-local-cluster")

RUNS = 2 * RUN_BLOCK + 5  # two whole blocks and a short last one
SEED = 11


def _task(name: str) -> MonteCarloTask:
    spec = load_spec(name)
    d = design_one(spec, spec.designs[0])
    p, ev = spec.plant, spec.evaluation
    setup = SimulationSetup(p, spec.controller, d.result.generator.system, spec.simulation, RUNS, SEED, p.ts)
    opts = prepare_options(ev["function"], ev.get("options") or {}, d.form, p)
    nw = window_samples(ev.get("window"), p.ts)
    base = fault_free_runs(setup, 1)[0]
    # a threshold with some false alarms: the 0.9 quantile of the run maxima (any fixed number would do)
    th = float(np.quantile(evaluate(base.r, ev["function"], nw, opts).max(axis=1), 0.9))
    return MonteCarloTask(setup, ev["function"], nw, opts, np.asarray(th), list(spec.simulation["scenarios"]),
                          top=top_needed(RUNS, 0.05))


def _reference(task: MonteCarloTask) -> dict:
    """One pass over all runs in this process, the pipeline's way (fault_free_runs, scenario_runs, full arrays)."""
    setup = task.setup
    base, asm, exo = fault_free_runs(setup, 1)
    J0 = evaluate(base.r, task.function, task.nw, task.ev_options)
    out = {"far": far_statistics(alarms(J0, task.threshold)), "scenarios": {}, "run_max": J0.max(axis=1)}
    for sc in task.scenarios:
        J = evaluate(scenario_runs(setup, sc, base, asm, exo).r, task.function, task.nw, task.ev_options)
        out["scenarios"][sc["name"]] = detection_statistics(alarms(J, task.threshold), setup.t, sc["start"])
    return out


@pytest.fixture(scope="module", params=["three_tank", "dc_motor", "ehsa", "inverted_pendulum", "vehicle_lateral"])
def case(request):
    task = _task(request.param)
    return task, _reference(task)


def _same(got: dict, ref: dict, task) -> None:
    from fdi_cli.evaluation.norm.nominal import quantile_threshold

    # exact equality of every number (==, no tolerance); the chunks also count diverged runs (none here)
    assert got["far"] == {**ref["far"], "diverged_runs": 0}
    assert got["scenarios"] == {k: {**v, "diverged_runs": 0} for k, v in ref["scenarios"].items()}
    assert threshold_order_statistic(got["top"], RUNS, 0.05) == quantile_threshold(ref["run_max"], 0.05)["value"]


@pytest.mark.parametrize("chunk", [RUN_BLOCK, 2 * RUN_BLOCK, None])
def test_chunk_size_does_not_change_the_statistics(case, chunk):
    task, ref = case
    got = monte_carlo(task, chunk)
    assert got["chunks"] == len(chunk_spans(RUNS, chunk or default_chunk(task.setup)))
    _same(got, ref, task)
    assert 0 < got["far"]["far"] < 1  # the comparison covers false alarms and detections, not only zeros


@pytest.mark.slow  # LocalClusters of 1, 2 and 4 workers × 3 chunk sizes at budget 1, shared by the benchmarks
def test_statistics_are_bit_identical_on_a_local_dask_cluster(case, local_cluster):
    task, ref = case
    full = SLOW >= 1  # on the reduced budget: one cluster of 2 workers, the smallest and the default chunk
    for workers in (1, 2, 4) if full else (2,):
        ex = local_cluster(workers)  # started once for the session (tests/conftest.py)
        for chunk in (RUN_BLOCK, 2 * RUN_BLOCK, None) if full else (RUN_BLOCK, None):
            _same(monte_carlo(task, chunk, ex), ref, task)


@pytest.mark.parametrize("chunk", [1, 40, None])
def test_chunks_of_sampled_plants_give_the_statistics_of_one_call(chunk):
    """Runs on plants sampled from the three-tank uncertainty, chunked by run groups (one plant each), against one
    sampled_plant_runs call over all plants evaluated as the pipeline's assessment under uncertainty does."""
    from fdi_cli.model.uncertainty import get_uncertainty
    from fdi_cli.simulate.uncertain import sampled_plant_runs

    task = _task("three_tank")
    plants = 5
    unc = get_uncertainty(task.setup.plant)
    task.uncertain = {"uncertainty": unc, "plants": plants, "stream": 9}
    with np.errstate(all="ignore"):
        runs = sampled_plant_runs(task.setup, unc, plants, 9, task.scenarios)
        J = evaluate(runs.r, task.function, task.nw, task.ev_options)
    J = np.where(np.isfinite(J), J, np.inf)
    got = monte_carlo(task, chunk)
    assert got["chunks"] == {1: plants, 40: 3, None: 1}[chunk]  # 40 runs ≈ 1.5 groups of 26.6 → 2 groups a chunk
    ref_far = far_statistics(alarms(J, task.threshold))
    assert {k: got["far"][k] for k in ref_far} == ref_far
    for sc in task.scenarios:
        with np.errstate(all="ignore"):
            Jf = evaluate(runs.extra["scenario_r"][sc["name"]], task.function, task.nw, task.ev_options)
        ref = detection_statistics(alarms(np.where(np.isfinite(Jf), Jf, np.inf), task.threshold), task.setup.t,
                                   sc["start"])
        assert {k: got["scenarios"][sc["name"]][k] for k in ref} == ref


def test_run_block_streams_are_seed_sequence_children():
    child = np.random.SeedSequence([SEED, 1]).spawn(3)[2]
    assert run_block_rng(SEED, 1, 2).random() == np.random.default_rng(child).random()


def test_streaming_order_statistic_equals_the_full_sort():
    load_spec("dc_motor")  # the threshold registry is complete once a spec has loaded
    from fdi_cli.evaluation.norm.nominal import quantile_threshold

    x = np.random.default_rng(0).standard_normal(1000)
    for far in (0.001, 0.01, 0.2):
        k = top_needed(x.size, far)
        top = np.empty(0)
        for part in np.array_split(x, 7):
            top = merge_top(top, part, k)
        assert threshold_order_statistic(top, x.size, far) == quantile_threshold(x, far)["value"]
