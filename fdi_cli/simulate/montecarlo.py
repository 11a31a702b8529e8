"""Monte Carlo assessment: FAR, FDR per scenario and detection delays.

Everything is linear in the exogenous inputs, so one vectorised simulation of the fault-free runs
serves all additive-fault scenarios: r_faulty = r_fault_free + r_fault, the latter a single
deterministic simulation (common random numbers across scenarios). Multiplicative faults change
the plant, so their scenarios are simulated as switched systems, again vectorised over runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.evaluation.functions import evaluate
from fdi_cli.simulate.assembly import assemble
from fdi_cli.simulate.lti import simulate, simulate_segments
from fdi_cli.simulate.reduction import (
    detection_counts,
    detection_from_counts,
    far_counts,
    far_from_counts,
    onset_index,
)
from fdi_cli.simulate.signals import disturbance_signals, fault_signal, gaussian_noise, known_input, time_grid


@dataclass
class SimulationSetup:
    """What the pipeline hands to the simulator."""

    plant: object
    controller: object
    generator: object  # SS [u; y] -> r
    sim: dict  # validated spec simulation section
    runs: int
    seed: int
    ts: float

    @property
    def t(self) -> np.ndarray:
        return time_grid(self.sim["duration"], self.ts)


@dataclass
class Runs:
    """Simulated signals: r for all runs, y/u of the first run (for plots)."""

    t: np.ndarray
    r: np.ndarray  # (runs, N, nr)
    y0: np.ndarray  # (N, m) first run
    u0: np.ndarray  # (N, ku)
    extra: dict = field(default_factory=dict)


@dataclass
class Exogenous:
    """The nonzero exogenous inputs, by column of E: the known part (common to all runs) and the
    random part (per run). Only these columns are simulated."""

    common_cols: list
    common: np.ndarray  # (N, kc)
    random_cols: list
    random: np.ndarray  # (runs, N, kr)


def _cols(sl: slice) -> list:
    return list(range(sl.start, sl.stop))


#: runs per block of random numbers: the random inputs of runs [RUN_BLOCK·b, RUN_BLOCK·(b + 1)) of a stream come from
#: :func:`run_block_rng` (stream, b) alone, so any split of the runs into chunks of whole blocks, on any number of
#: workers, simulates the same runs (a multiple of :data:`fdi_cli.simulate.lti.ROW_ALIGN`, see there)
RUN_BLOCK = 64


def run_block_rng(seed: int, stream: int, block: int) -> np.random.Generator:
    """The generator of run block ``block`` of random stream ``stream``: child ``block`` of
    ``numpy.random.SeedSequence([seed, stream]).spawn(...)`` (built directly from its spawn key, without spawning
    the children before it). The known input (common to all runs) draws from ``default_rng([seed, stream])``."""
    return np.random.default_rng(np.random.SeedSequence([seed, stream], spawn_key=(block,)))


def _sources(setup: SimulationSetup, asm, runs: int, rng: np.random.Generator) -> list:
    """The random exogenous inputs as [(columns of E, draw)], in the order they draw from ``rng``: disturbances,
    process noise, measurement noise; ``draw(out)`` writes (runs, N, len(columns)) into ``out``."""
    plant = setup.plant
    N = setup.t.size
    energy_dt = 1.0 if plant.discrete else setup.ts
    out = []
    if plant.kd:
        out.append((_cols(asm.inputs["d"]),
                    lambda o: disturbance_signals(plant.disturbances, setup.t, runs, rng, energy_dt, o)))
    if plant.Qw is not None:
        out.append((_cols(asm.inputs["w"]), lambda o: gaussian_noise(plant.Qw, runs, N, rng, o)))
    if plant.Rv is not None:
        out.append((_cols(asm.inputs["v"]), lambda o: gaussian_noise(plant.Rv, runs, N, rng, o)))
    return out


def _random_inputs(setup: SimulationSetup, asm, runs: int, rng: np.random.Generator,
                   out: np.ndarray | None = None) -> tuple[list, np.ndarray]:
    """The random exogenous columns of E and their signals (runs, N, kr), drawn from ``rng`` (into ``out``)."""
    sources = _sources(setup, asm, runs, rng)
    cols = [c for cs, _ in sources for c in cs]
    out = np.empty((runs, setup.t.size, len(cols))) if out is None else out
    j = 0
    for cs, draw in sources:
        draw(out[:, :, j:j + len(cs)])
        j += len(cs)
    return cols, out


def _known(setup: SimulationSetup, asm, rng: np.random.Generator) -> np.ndarray:
    ref = asm.inputs["ref"]
    return known_input(setup.sim.get("input"), setup.t, ref.stop - ref.start, rng)


def _exogenous(setup: SimulationSetup, asm, runs: int, rng: np.random.Generator) -> Exogenous:
    """The known input and ``runs`` runs of random inputs, all from one generator (a group of runs on one sampled
    plant, :mod:`fdi_cli.simulate.uncertain`)."""
    common = _known(setup, asm, rng)
    cols, rand = _random_inputs(setup, asm, runs, rng)
    return Exogenous(_cols(asm.inputs["ref"]), common, cols, rand)


def exogenous_runs(setup: SimulationSetup, asm, stream: int, lo: int = 0, hi: int | None = None) -> Exogenous:
    """The exogenous inputs of runs ``lo`` … ``hi`` − 1 of the ``setup.runs`` runs of random stream ``stream``.

    The known input draws from ``default_rng([seed, stream])``; the random inputs of run block b (runs
    RUN_BLOCK·b … of ``setup.runs``; the last block may be shorter) from :func:`run_block_rng`. ``lo`` is a
    multiple of :data:`RUN_BLOCK` and ``hi`` one or ``setup.runs``: the runs of a chunk are then those of the
    same indices in one pass over all runs, bit for bit.
    """
    total = int(setup.runs)
    hi = total if hi is None else int(hi)
    if lo % RUN_BLOCK or (hi % RUN_BLOCK and hi != total) or not 0 <= lo < hi <= total:
        raise ValueError(f"exogenous_runs: runs [{lo}, {hi}) of {total} are not whole blocks of {RUN_BLOCK}")  # programming error
    common = _known(setup, asm, np.random.default_rng([setup.seed, stream]))
    cols = [c for cs, _ in _sources(setup, asm, 0, None) for c in cs]
    rand = np.empty((hi - lo, setup.t.size, len(cols)))
    for b in range(lo // RUN_BLOCK, -(-hi // RUN_BLOCK)):
        first = b * RUN_BLOCK
        size = min(RUN_BLOCK, total - first)
        _random_inputs(setup, asm, size, run_block_rng(setup.seed, stream, b), rand[first - lo:first - lo + size])
    return Exogenous(_cols(asm.inputs["ref"]), common, cols, rand)


def _x0(setup, asm):
    x0 = np.zeros(asm.system.n)
    if setup.plant.x0 is not None:
        x0[: setup.plant.n] = setup.plant.x0
    return x0


def _run(system_or_segments, exo: Exogenous, x0, asm, t: np.ndarray) -> Runs:
    """Runs of a system (or switched system): the known-input response once, the random response of
    the residual outputs for every run, and of all outputs (y, u) for the first run only."""
    ro, yo, uo = asm.outputs["r"], asm.outputs["y"], asm.outputs["u"]
    r_idx = list(range(ro.start, ro.stop))
    if isinstance(system_or_segments, list):
        segs = system_or_segments

        def sim(cols, U, rows=None, x=None):
            return simulate_segments([(k, (s.rows(rows) if rows else s).columns(cols)) for k, s in segs], U, x)
    else:
        sysd = system_or_segments

        def sim(cols, U, rows=None, x=None):
            return simulate((sysd.rows(rows) if rows else sysd).columns(cols), U, x)
    out_c = sim(exo.common_cols, exo.common, x=x0)[0]
    r_rand = sim(exo.random_cols, exo.random, rows=r_idx)
    first = sim(exo.random_cols, exo.random[:1])[0]
    return Runs(t, out_c[None, :, ro] + r_rand, out_c[:, yo] + first[:, yo], out_c[:, uo] + first[:, uo],
                {"r_known_input": out_c[:, ro]})


def fault_free_runs(setup: SimulationSetup, stream: int, span: tuple[int, int] | None = None
                    ) -> tuple[Runs, object, Exogenous]:
    """Simulate the fault-free installation for ``setup.runs`` runs (random stream ``stream``), or for the runs
    ``span`` = (lo, hi) of them (whole run blocks, :func:`exogenous_runs`)."""
    asm = assemble(setup.plant, setup.controller, setup.generator)
    exo = exogenous_runs(setup, asm, stream, *(span or (0, None)))
    return _run(asm.system, exo, _x0(setup, asm), asm, setup.t), asm, exo


def scenario_runs(setup: SimulationSetup, scenario: dict, base: Runs, asm, exo: Exogenous) -> Runs:
    """Residuals of every run under one fault scenario."""
    t = setup.t
    plant = setup.plant
    fault = plant.fault(scenario["fault"])
    fsig = fault_signal(scenario, t)
    ro, yo, uo = asm.outputs["r"], asm.outputs["y"], asm.outputs["u"]
    if fault.additive:
        col = asm.inputs["f"].start + fault.column
        out_f = simulate(asm.system.columns([col]), fsig[:, None])[0]
        return Runs(t, base.r + out_f[None, :, ro], base.y0 + out_f[:, yo], base.u0 + out_f[:, uo])
    # multiplicative: switched system, one segment per distinct theta value (piecewise constant); theta = 0 is the
    # fault-free installation (A + 0·A_i = A: equal up to the sign of zero entries), not assembled again
    segments, cache = [], {0.0: asm.system}
    values = np.round(fsig, 12)
    change = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
    for k in change:
        th = float(values[k])
        if th not in cache:
            cache[th] = assemble(plant.with_faults({fault.name: th}), setup.controller, setup.generator).system
        segments.append((int(k), cache[th]))
    return _run(segments, exo, _x0(setup, asm), asm, t)


def alarms(J: np.ndarray, threshold) -> np.ndarray:
    """Boolean alarm matrix (runs, N); ``threshold`` is a scalar or a (N,) time series."""
    return J > np.asarray(threshold)


def far_statistics(alarm: np.ndarray) -> dict:
    """FAR (share of runs with any alarm) and the per-sample alarm rate of the fault-free alarm matrix (runs, N),
    from its counts (:mod:`fdi_cli.simulate.reduction`: the same numbers as from chunks of the runs)."""
    return far_from_counts(far_counts(alarm))


def detection_statistics(alarm: np.ndarray, t: np.ndarray, start: float) -> dict:
    """FDR and the delay distribution [s] of one fault scenario, over the runs whose alarm was off at the onset.

    A run whose alarm is already on at the last sample before the onset cannot detect the fault: it is left out
    of the FDR and the delays and counted in ``runs_in_alarm_at_onset``. FDR = counted runs with an alarm at or
    after the onset / ``runs_counted`` (0 when no run is counted); ``alarm_before_onset`` is the share of all
    runs with any alarm before the onset. Computed from counts and the histogram of first-alarm samples
    (:func:`~fdi_cli.simulate.reduction.detection_counts`), so chunks of the runs give the same numbers.
    """
    k0 = onset_index(t, start)
    return detection_from_counts(detection_counts(alarm, k0), t, k0, start)


#: significance level of the detection verdict's one-sided test (reported with every verdict)
VERDICT_LEVEL = 0.01
#: FAR at or above which the threshold does not separate the fault-free runs: no scenario is called detected, and
#: the console and result.json warn
FAR_SEPARATION_LEVEL = 0.5
DETECTED = "detected"
NOT_DETECTED = "not detected"
NOT_DETECTABLE = "not detectable by this design"


def detection_verdict(det: dict, far: dict, sensitive: bool = True, level: float = VERDICT_LEVEL) -> dict:
    """Verdict on one fault scenario from its :func:`detection_statistics` and the :func:`far_statistics` of
    the fault-free runs (standard statistics, not from Ding 2008).

    * ``not detectable by this design`` when ``sensitive`` is False: the generator's transfer from the fault to
      the residual is a numerical cancellation (the pipeline's rule: scale-free relative transfer
      ≤ ``defaults['sensitivity_rtol']``), whatever the simulation shows;
    * ``detected`` when, among the runs whose alarm was off at the onset, those alarming at or after the onset
      are significantly more than the fault-free runs with a false alarm: one-sided Fisher exact test of
      H0 "P(detection) ≤ P(false alarm)" on the 2×2 table (detected, not detected | false alarm, none),
      p-value < ``level``. Both rates are estimates from finitely many runs, so the FAR is not taken as
      exact: a one-sample binomial test against a measured FAR of 0 would call one alarmed run in 200
      a detection. The counted alarms start at or after the onset by construction. And only when the FAR is
      below ``FAR_SEPARATION_LEVEL`` (0.5): a threshold that most fault-free runs cross separates nothing an
      operator could act on, however much more often the faulty runs cross it;
    * ``not detected`` otherwise, in particular when no run was off at the onset (FAR 1).
    """
    from fdi_cli.numerics.tail_probabilities import fisher_greater

    n1, k1 = det["runs_counted"], det["detected_runs"]
    n0, k0 = far["runs"], far["false_alarm_runs"]
    p = fisher_greater([[k1, n1 - k1], [k0, n0 - k0]]) if n1 and n0 else None
    if not sensitive:
        verdict = NOT_DETECTABLE
    elif p is not None and p < level and far["far"] < FAR_SEPARATION_LEVEL:
        verdict = DETECTED
    else:
        verdict = NOT_DETECTED
    return {"verdict": verdict, "fdr": det["fdr"], "far": far["far"], "p_value": p, "level": level,
            "runs_counted": n1, "runs_in_alarm_at_onset": det["runs_in_alarm_at_onset"],
            "median_delay": det["delay_median"]}


def window_samples(window: float | None, ts: float) -> int:
    return max(1, int(round((window if window is not None else 20 * ts) / ts)))


def evaluate_runs(runs: Runs, function: str, nw: int) -> np.ndarray:
    return evaluate(runs.r, function, nw)


#: a simulated signal "explodes" when its largest magnitude over the last tenth of the run exceeds this
#: many times its largest magnitude over the first tenth (and the installation is unstable)
DIVERGENCE_GROWTH = 1e3


def divergence(runs: Runs, system=None) -> dict | None:
    """Why the fault-free simulation ``runs`` diverged, or None: non-finite outputs or residuals, or (with the
    simulated installation ``system``, a discrete :class:`~fdi_cli.numerics.statespace.SS`, unstable) outputs
    or residuals of the first run growing by more than :data:`DIVERGENCE_GROWTH` over the run. FAR and FDR of
    such a simulation describe the divergence, not the detection system."""
    signals = {"outputs y": runs.y0, "residuals r": runs.r[0]}
    for what, x in signals.items():
        if not np.all(np.isfinite(x)):
            return {"reason": f"non-finite simulated {what}", "growth": None}
    if system is None or system.is_stable():
        return None
    poles = system.poles()
    worst = complex(poles[np.argmax(np.abs(poles))])
    k = max(2, runs.t.size // 10)
    for what, x in signals.items():
        a = np.abs(np.asarray(x, float)).reshape(x.shape[0], -1)
        early, late = float(a[:k].max()), float(a[-k:].max())
        scale = max(early, np.finfo(float).tiny)
        if late > DIVERGENCE_GROWTH * scale:
            return {"reason": f"the simulated installation is unstable (a pole at z = {worst:.4g} per sample) and "
                              f"the {what} grow by {late / scale:.3g} over the run", "growth": late / scale}
    return None
