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


def _exogenous(setup: SimulationSetup, asm, runs: int, rng: np.random.Generator):
    """(common (N, ne), random (runs, N, ne)) exogenous inputs; faults zero."""
    t = setup.t
    N = t.size
    ne = asm.system.n_inputs
    common = np.zeros((N, ne))
    ref = asm.inputs["ref"]
    common[:, ref] = known_input(setup.sim.get("input"), t, ref.stop - ref.start, rng)
    rand = np.zeros((runs, N, ne))
    plant = setup.plant
    energy_dt = 1.0 if plant.discrete else setup.ts
    if plant.kd:
        rand[:, :, asm.inputs["d"]] = disturbance_signals(plant.disturbances, t, runs, rng, energy_dt)
    if plant.Qw is not None:
        rand[:, :, asm.inputs["w"]] = gaussian_noise(plant.Qw, runs, N, rng)
    if plant.Rv is not None:
        rand[:, :, asm.inputs["v"]] = gaussian_noise(plant.Rv, runs, N, rng)
    return common, rand


def _x0(setup, asm):
    x0 = np.zeros(asm.system.n)
    if setup.plant.x0 is not None:
        x0[: setup.plant.n] = setup.plant.x0
    return x0


def fault_free_runs(setup: SimulationSetup, stream: int) -> tuple[Runs, object, tuple]:
    """Simulate the fault-free installation for ``setup.runs`` runs (random stream ``stream``)."""
    asm = assemble(setup.plant, setup.controller, setup.generator)
    rng = np.random.default_rng([setup.seed, stream])
    common, rand = _exogenous(setup, asm, setup.runs, rng)
    out_common = simulate(asm.system, common, _x0(setup, asm))[0]
    out_rand = simulate(asm.system, rand)
    ro = asm.outputs["r"]
    r = out_common[None, :, ro] + out_rand[:, :, ro]
    y0 = out_common[:, asm.outputs["y"]] + out_rand[0, :, asm.outputs["y"]]
    u0 = out_common[:, asm.outputs["u"]] + out_rand[0, :, asm.outputs["u"]]
    runs = Runs(setup.t, r, y0, u0, {"r_known_input": out_common[:, ro]})
    return runs, asm, (common, rand)


def scenario_runs(setup: SimulationSetup, scenario: dict, base: Runs, asm, inputs) -> Runs:
    """Residuals of every run under one fault scenario."""
    t = setup.t
    plant = setup.plant
    fault = plant.fault(scenario["fault"])
    fsig = fault_signal(scenario, t)
    ro, yo, uo = asm.outputs["r"], asm.outputs["y"], asm.outputs["u"]
    if fault.additive:
        U = np.zeros((t.size, asm.system.n_inputs))
        U[:, asm.inputs["f"].start + fault.column] = fsig
        out_f = simulate(asm.system, U)[0]
        return Runs(t, base.r + out_f[None, :, ro], base.y0 + out_f[:, yo], base.u0 + out_f[:, uo])
    # multiplicative: switched system, one segment per distinct theta value (piecewise constant)
    common, rand = inputs
    segments, cache = [], {}
    values = np.round(fsig, 12)
    change = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
    for k in change:
        th = float(values[k])
        if th not in cache:
            cache[th] = assemble(plant.with_faults({fault.name: th}), setup.controller, setup.generator).system
        segments.append((int(k), cache[th]))
    x0 = _x0(setup, asm)
    out_c = simulate_segments(segments, common, x0)[0]
    out_r = simulate_segments(segments, rand)
    r = out_c[None, :, ro] + out_r[:, :, ro]
    return Runs(t, r, out_c[:, yo] + out_r[0, :, yo], out_c[:, uo] + out_r[0, :, uo])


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
