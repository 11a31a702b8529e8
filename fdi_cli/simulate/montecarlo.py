"""Monte Carlo assessment: FAR, FDR per scenario and detection delays (DESIGN §3 Assessment).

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


def _exogenous(setup: SimulationSetup, asm, runs: int, rng: np.random.Generator) -> Exogenous:
    t = setup.t
    N = t.size
    ref = asm.inputs["ref"]
    common = known_input(setup.sim.get("input"), t, ref.stop - ref.start, rng)
    plant = setup.plant
    energy_dt = 1.0 if plant.discrete else setup.ts
    parts, cols = [], []
    if plant.kd:
        parts.append(disturbance_signals(plant.disturbances, t, runs, rng, energy_dt))
        cols += _cols(asm.inputs["d"])
    if plant.Qw is not None:
        parts.append(gaussian_noise(plant.Qw, runs, N, rng))
        cols += _cols(asm.inputs["w"])
    if plant.Rv is not None:
        parts.append(gaussian_noise(plant.Rv, runs, N, rng))
        cols += _cols(asm.inputs["v"])
    rand = np.concatenate(parts, axis=2) if parts else np.zeros((runs, N, 0))
    return Exogenous(_cols(ref), common, cols, rand)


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


def fault_free_runs(setup: SimulationSetup, stream: int) -> tuple[Runs, object, Exogenous]:
    """Simulate the fault-free installation for ``setup.runs`` runs (random stream ``stream``)."""
    asm = assemble(setup.plant, setup.controller, setup.generator)
    rng = np.random.default_rng([setup.seed, stream])
    exo = _exogenous(setup, asm, setup.runs, rng)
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
    # multiplicative: switched system, one segment per distinct theta value (piecewise constant)
    segments, cache = [], {}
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
    runs = alarm.shape[0]
    any_alarm = alarm.any(axis=1)
    return {"far": float(any_alarm.mean()), "false_alarm_runs": int(any_alarm.sum()), "runs": int(runs),
            "sample_alarm_rate": float(alarm.mean())}


def detection_statistics(alarm: np.ndarray, t: np.ndarray, start: float) -> dict:
    """FDR (runs with an alarm at or after the onset) and the delay distribution [s]."""
    k0 = int(np.searchsorted(t, start - 1e-12))
    after = alarm[:, k0:]
    detected = after.any(axis=1)
    first = np.argmax(after, axis=1)
    delays = (t[k0 + first] - start)[detected]
    stats = {"fdr": float(detected.mean()), "detected_runs": int(detected.sum()), "runs": int(alarm.shape[0]),
             "alarm_before_onset": float(alarm[:, :k0].any(axis=1).mean()) if k0 else 0.0}
    if delays.size:
        stats.update({"delay_mean": float(delays.mean()), "delay_median": float(np.median(delays)),
                      "delay_p90": float(np.percentile(delays, 90)), "delay_max": float(delays.max())})
    else:
        stats.update({"delay_mean": None, "delay_median": None, "delay_p90": None, "delay_max": None})
    return stats


def window_samples(window: float | None, ts: float) -> int:
    return max(1, int(round((window if window is not None else 20 * ts) / ts)))


def evaluate_runs(runs: Runs, function: str, nw: int) -> np.ndarray:
    return evaluate(runs.r, function, nw)
