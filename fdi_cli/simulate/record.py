"""One recorded run of the installation, in the CSV format ``fdi monitor`` reads (``fdi simulate``).

The run is the first run of the design's Monte Carlo assessment: the same random streams
(:func:`fdi_cli.simulate.montecarlo.fault_free_runs`, stream 1, the spec's seed unless overridden),
the same known input, controller, noise and disturbances, and, with a scenario, the same injected
fault (:func:`~fdi_cli.simulate.montecarlo.scenario_runs`). It does not depend on any residual
generator. With ``simulation.plant: nonlinear`` the nonlinear plant is simulated.

Coordinates. The simulators work in the deviations of the linear model from its operating point.
The recording is written in the coordinates ``fdi monitor --offsets`` expects: ``auto`` (default)
writes absolute values u = u₀ + u_dev, y = y₀ + y_dev when the spec has a
``plant.nonlinear.operating_point`` and deviations otherwise (the rule of
:func:`fdi_cli.model.linearise.operating_offsets`), ``operating-point`` always absolute, ``none`` always
deviations.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from fdi_cli.atomic import atomic_text_file
from fdi_cli.errors import SpecError
from fdi_cli.numerics.statespace import SS


def record_run(spec, scenario: str | None = None, seed: int | None = None, offsets: str = "auto") -> dict:
    """``{"t", "u", "y", "coordinates", "scenario", "seed"}`` of one run (module docstring)."""
    from fdi_cli.model.linearise import operating_offsets
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, scenario_runs

    if spec.simulation is None:
        raise SpecError("simulation", "fdi simulate needs the spec's simulation section", file=spec.file)
    sim = spec.simulation
    plant = spec.plant
    scenarios = {s["name"]: s for s in sim.get("scenarios") or []}
    if scenario is not None and scenario not in scenarios:
        known = ", ".join(scenarios) or "none declared"
        raise SpecError("--scenario", f"no scenario {scenario!r} in simulation.scenarios (known: {known})",
                        file=spec.file)
    u0, y0 = operating_offsets(spec, offsets)
    seed = int(sim["seed"] if seed is None else seed)
    # a static zero residual in place of a generator: the simulators need one, the recording does not
    no_generator = SS(np.zeros((0, 0)), np.zeros((0, plant.ku + plant.m)), np.zeros((1, 0)),
                      np.zeros((1, plant.ku + plant.m)), plant.ts if plant.discrete else None)
    # all of the spec's runs are drawn (the random streams fill run by run, source after source), so
    # that run 0 is the Monte Carlo's first run; only its y and u are kept
    setup = SimulationSetup(plant, spec.controller, no_generator, sim, int(sim["runs"]), seed, plant.ts)
    if sim.get("plant") == "nonlinear":
        from fdi_cli.simulate.nonlinear import nonlinear_fault_free_runs, nonlinear_scenario_runs

        no = sim.get("nonlinear") or {}
        base, asm, exo = nonlinear_fault_free_runs(setup, 1, spec.nonlinear, generator_mode="sampled",
                                                   controller_mode=no.get("controller") or "continuous",
                                                   substeps=no.get("substeps"))
        run = nonlinear_scenario_runs(setup, scenarios[scenario], base, asm, exo) if scenario else base
    else:
        base, asm, exo = fault_free_runs(setup, stream=1)
        run = scenario_runs(setup, scenarios[scenario], base, asm, exo) if scenario else base
    U, Y = run.u0, run.y0
    absolute = u0 is not None
    if absolute:
        U, Y = U + np.asarray(u0, float)[None], Y + np.asarray(y0, float)[None]
    return {"t": run.t, "u": U, "y": Y, "coordinates": "absolute" if absolute else "deviation",
            "scenario": scenario, "seed": seed}


def check_recording_path(path: Path, inputs, outputs) -> None:
    """Refuse (exit 2) an output that is a folder or an existing file other than an fdi recording of
    the same channels (its first line differs from the header this recording would have)."""
    from fdi_cli.errors import UsageError

    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--out {path}: is a folder, expected a CSV file name")
    if path.exists():
        try:
            with open(path, encoding="utf-8", newline="") as fh:
                first = next(csv.reader(fh), [])
        except (OSError, UnicodeDecodeError):
            first = None
        if first != ["time", *inputs, *outputs]:
            raise UsageError(f"--out {path}: exists and is not a recording of this spec's channels; fdi does not "
                             "overwrite it: name another file")


def write_recording(path: Path, rec: dict, inputs, outputs) -> None:
    """The CSV ``time, <inputs>, <outputs>`` at full precision, written atomically."""
    with atomic_text_file(path) as fh:
        w = csv.writer(fh)
        w.writerow(["time", *inputs, *outputs])
        for k, t in enumerate(rec["t"]):
            w.writerow([repr(float(t)), *(repr(float(v)) for v in rec["u"][k]), *(repr(float(v)) for v in rec["y"][k])])


__all__ = ["check_recording_path", "record_run", "write_recording"]
