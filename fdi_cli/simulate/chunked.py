"""Chunked Monte Carlo: FAR, FDR and delays of many runs in bounded memory, on any executor.

The runs are split into chunks of whole run blocks (:data:`~fdi_cli.simulate.montecarlo.RUN_BLOCK`); a chunk is
simulated fault-free and under every fault scenario (linear model, or the nonlinear plant), vectorised over its
runs, evaluated against the threshold, and reduced to counts (:mod:`fdi_cli.simulate.reduction`). Chunks are
independent work units (:func:`run_chunk`, picklable arguments) for :mod:`fdi_cli.executor`; their counts add.

Why the statistics do not depend on the number of workers or the chunk size: the random inputs of a run come
from its run block's own stream (:func:`~fdi_cli.simulate.montecarlo.run_block_rng`), every run's recursion
gives the same bits whatever runs share its matmul (:data:`~fdi_cli.simulate.lti.ROW_ALIGN`), and integer
counts add exactly. Memory per chunk: the chunk's signals; the reduction keeps one histogram per scenario
(one integer per sample) and the ``top`` largest run maxima of J.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.evaluation.functions import evaluate
from fdi_cli.simulate.montecarlo import (
    RUN_BLOCK,
    Runs,
    SimulationSetup,
    alarms,
    fault_free_runs,
    scenario_runs,
)
from fdi_cli.simulate.reduction import (
    detection_counts,
    detection_from_counts,
    far_counts,
    far_from_counts,
    merge_counts,
    merge_top,
    onset_index,
)

#: the signals of one chunk (random inputs, residuals, evaluation) take about this many bytes when the caller names
#: no chunk size (:func:`default_chunk`): the memory of a worker is then bounded by it, whatever the number of runs
CHUNK_BYTES = 2.5e8
#: runs the pipeline simulates in its own process for the plots when the statistics come from chunks on a cluster
PLOT_RUNS = 256


@dataclass
class MonteCarloTask:
    """Everything a chunk needs (picklable: it is sent to the workers)."""

    setup: SimulationSetup  # setup.runs = all runs of the Monte Carlo
    function: str  # evaluation function
    nw: int  # window samples
    ev_options: dict  # prepared evaluation options (prepare_options)
    threshold: np.ndarray  # J_th, a scalar or (N,)
    scenarios: list = field(default_factory=list)  # validated spec fault scenarios
    stream: int = 1  # random stream (the pipeline's assessment runs use 1)
    nonlinear: dict | None = None  # {"model": plant.nonlinear, "generator_mode", "controller_mode", "substeps"}
    top: int = 0  # keep this many of the largest fault-free run maxima of J
    #: runs on plants sampled from an uncertainty: {"uncertainty": the typed uncertainty, "plants": count, "stream"};
    #: the chunks are then whole run groups (one plant each, :func:`fdi_cli.simulate.uncertain.sampled_plant_runs`)
    uncertain: dict | None = None


def default_chunk(setup: SimulationSetup) -> int:
    """Runs per chunk whose signals take about :data:`CHUNK_BYTES`: per run and sample, the random inputs
    (disturbances, process and measurement noise, at most kd + n + m columns), the residuals and their evaluation."""
    p = setup.plant
    width = p.kd + p.n + p.m + 2 * setup.generator.n_outputs + 1
    return max(RUN_BLOCK, int(CHUNK_BYTES / (8 * setup.t.size * width)) // RUN_BLOCK * RUN_BLOCK)


def chunk_spans(runs: int, chunk_size: int) -> list[tuple[int, int]]:
    """(lo, hi) of each chunk: ``chunk_size`` rounded up to whole run blocks, the last chunk ends at ``runs``."""
    size = max(RUN_BLOCK, -(-int(chunk_size) // RUN_BLOCK) * RUN_BLOCK)
    return [(lo, min(runs, lo + size)) for lo in range(0, runs, size)]


def group_spans(runs: int, plants: int, chunk_size: int) -> list[tuple[int, int]]:
    """(g0, g1) of each chunk of run groups (one sampled plant each): about ``chunk_size`` runs per chunk."""
    per = max(1, round(int(chunk_size) * plants / runs))
    return [(g, min(plants, g + per)) for g in range(0, plants, per)]


def _simulate(task: MonteCarloTask, lo: int, hi: int):
    """(fault-free runs, {scenario name: runs}) of runs lo … hi − 1 (of run groups lo … hi − 1 on sampled plants)."""
    setup = task.setup
    if task.uncertain is not None:
        from fdi_cli.simulate.uncertain import sampled_plant_runs

        u = task.uncertain
        with np.errstate(all="ignore"):
            runs = sampled_plant_runs(setup, u["uncertainty"], u["plants"], u["stream"], task.scenarios, (lo, hi))
        return runs, {name: Runs(runs.t, r, runs.y0, runs.u0)
                      for name, r in runs.extra.pop("scenario_r").items()}
    if task.nonlinear is None:
        base, asm, exo = fault_free_runs(setup, task.stream, (lo, hi))
        return base, {sc["name"]: scenario_runs(setup, sc, base, asm, exo) for sc in task.scenarios}
    from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

    no = task.nonlinear
    base, nasm, exo = nonlinear_fault_free_runs(setup, task.stream, no["model"], generator_mode=no["generator_mode"],
                                                controller_mode=no["controller_mode"], substeps=no["substeps"],
                                                span=(lo, hi))
    return base, {sc["name"]: nonlinear_scenario_runs(setup, sc, base, nasm, exo) for sc in task.scenarios}


def run_chunk(task: MonteCarloTask, lo: int, hi: int) -> dict:
    """The counts of runs lo … hi − 1: ``far`` (:func:`~fdi_cli.simulate.reduction.far_counts`), ``scenarios``
    {name: :func:`~fdi_cli.simulate.reduction.detection_counts`}, ``top`` (the largest fault-free run maxima)."""
    from fdi_cli.simulate.uncertain import plant_counts

    t = task.setup.t
    base, faulty = _simulate(task, lo, hi)
    J0, diverged = _evaluated(task, base.r)
    a0 = alarms(J0, task.threshold)
    out = {"far": {**far_counts(a0), "diverged_runs": diverged}, "scenarios": {},
           "top": merge_top(J0.max(axis=1), np.empty(0), task.top) if task.top else np.empty(0)}
    group = base.extra.get("group") if task.uncertain is not None else None
    plants = task.uncertain["plants"] if group is not None else 0
    if group is not None:  # per sampled plant (arrays over all plants, zero outside this chunk's groups: they add)
        out["far"]["plant_runs"], out["far"]["plant_alarms"] = plant_counts(a0, group, plants)
    del base
    for sc in task.scenarios:
        J, diverged = _evaluated(task, faulty.pop(sc["name"]).r)
        a = alarms(J, task.threshold)
        out["scenarios"][sc["name"]] = {**detection_counts(a, onset_index(t, sc["start"])), "diverged_runs": diverged}
        if group is not None:
            out["scenarios"][sc["name"]]["plant_counted"], out["scenarios"][sc["name"]]["plant_detected"] = \
                plant_counts(a, group, plants, t, sc["start"])
    return out


def _evaluated(task: MonteCarloTask, r: np.ndarray) -> tuple[np.ndarray, int]:
    """J of the runs ``r`` and how many runs have a non-finite J; on sampled plants (which may be unstable) such a
    run's J is ∞ (it alarms), as in the pipeline's assessment under uncertainty."""
    with np.errstate(all="ignore"):
        J = evaluate(r, task.function, task.nw, task.ev_options)
    finite = np.isfinite(J)
    if task.uncertain is not None:
        J = np.where(finite, J, np.inf)
    return J, int((~finite.all(axis=1)).sum())


def merge_chunks(a: dict, b: dict, top: int) -> dict:
    """The counts of two disjoint chunks."""
    return {"far": merge_counts(a["far"], b["far"]),
            "scenarios": {k: merge_counts(v, b["scenarios"][k]) for k, v in a["scenarios"].items()},
            "top": merge_top(a["top"], b["top"], top) if top else a["top"]}


def monte_carlo(task: MonteCarloTask, chunk_size: int | None = None, executor=None) -> dict:
    """FAR, FDR and delay statistics of ``task.setup.runs`` runs, chunk by chunk on ``executor``.

    Parameters
    ----------
    task : what to simulate and how to evaluate it.
    chunk_size : runs per chunk (rounded up to whole run blocks; default :func:`default_chunk`). The statistics
        do not depend on it, nor on the executor.
    executor : :mod:`fdi_cli.executor` executor (default: :func:`fdi_cli.executor.current`).

    Returns
    -------
    dict with ``far`` (the keys of :func:`~fdi_cli.simulate.montecarlo.far_statistics` and ``diverged_runs``: runs
    with a non-finite J, counted as alarms), ``scenarios`` {name: the keys of
    :func:`~fdi_cli.simulate.montecarlo.detection_statistics` and ``diverged_runs``}, ``top`` (the ``task.top`` largest fault-free
    run maxima of J, decreasing), ``chunks`` (how many) and, on sampled plants (``task.uncertain``), ``per_plant``:
    {"far": (runs, alarm runs), "scenarios": {name: (counted, detected)}}, arrays over the plants
    (:func:`fdi_cli.simulate.uncertain.plant_counts`).
    """
    from fdi_cli.executor import current

    executor = executor or current()
    runs = int(task.setup.runs)
    chunk_size = chunk_size or default_chunk(task.setup)
    spans = (chunk_spans(runs, chunk_size) if task.uncertain is None else
             group_spans(runs, task.uncertain["plants"], chunk_size))
    parts = executor.map(run_chunk, [task] * len(spans), [lo for lo, _ in spans], [hi for _, hi in spans])
    total = parts[0]
    for p in parts[1:]:
        total = merge_chunks(total, p, task.top)
    t = task.setup.t
    scen = {}
    for sc in task.scenarios:
        k0 = onset_index(t, sc["start"])
        counts = total["scenarios"][sc["name"]]
        scen[sc["name"]] = {**detection_from_counts(counts, t, k0, sc["start"]), "diverged_runs": counts["diverged_runs"]}
    far = {**far_from_counts(total["far"]), "diverged_runs": total["far"]["diverged_runs"]}
    out = {"far": far, "scenarios": scen, "top": total["top"], "chunks": len(spans)}
    if task.uncertain is not None:  # counts per sampled plant: (runs, alarm runs), per scenario (counted, detected)
        out["per_plant"] = {"far": (total["far"]["plant_runs"], total["far"]["plant_alarms"]),
                            "scenarios": {k: (v["plant_counted"], v["plant_detected"])
                                          for k, v in total["scenarios"].items()}}
    return out


def assessment_statistics(spec, setup: SimulationSetup, ev_options: dict, nw: int, threshold) -> dict:
    """The pipeline's assessment statistics of all ``setup.runs`` runs (linear model or ``simulation.plant:
    nonlinear``) by :func:`monte_carlo` on the current executor: the numbers of the in-process assessment.

    Parameters
    ----------
    spec : the built spec (its ``evaluation``, ``simulation`` and ``nonlinear`` sections are read).
    setup, ev_options, nw, threshold : the assessment's simulation setup, prepared evaluation options, window
        samples and threshold J_th.

    Returns
    -------
    :func:`monte_carlo`'s dict without ``diverged_runs`` (the nominal assessment reports divergence from its first
    run), and ``task``: the :class:`MonteCarloTask` (for the runs on sampled plants).
    """
    sim = spec.simulation
    nonlinear = None
    if sim.get("plant") == "nonlinear":
        no = sim.get("nonlinear") or {}
        nonlinear = {"model": spec.nonlinear, "generator_mode": no.get("generator") or "auto",
                     "controller_mode": no.get("controller") or "continuous", "substeps": no.get("substeps")}
    task = MonteCarloTask(setup, spec.evaluation["function"], nw, ev_options, threshold,
                          list(sim.get("scenarios") or []), nonlinear=nonlinear)
    mc = monte_carlo(task)
    for stats in (mc["far"], *mc["scenarios"].values()):
        stats.pop("diverged_runs")
    return {**mc, "task": task}
