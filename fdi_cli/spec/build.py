"""Validated YAML data → :class:`Spec` with its :class:`~fdi_cli.model.plant.Plant`.

The schema (:mod:`fdi_cli.spec.format`) has checked types and keys; what needs the model is checked
here and in the section modules: the plant with its channel groups (:mod:`fdi_cli.spec.plant_section`:
dimensions against n, m, k_u, channel names, fault targets, covariances), the controller, uncertainty
and nonlinear model (:mod:`fdi_cli.spec.model_sections`), and in this module the designs, evaluation,
simulation (scenario references, sizes) and requirements. Every error names the YAML path.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from fdi_cli.model.plant import Plant
from fdi_cli.spec.limits import MAX_SAMPLES, MAX_SIMULATION_BYTES
from fdi_cli.spec.model_sections import (
    Controller,
    build_controller,
    check_nonlinear,
    check_uncertainty,
    typed_uncertainty,
)
from fdi_cli.spec.plant_section import build_plant
from fdi_cli.spec.schema import Context


@dataclass
class DesignChoice:
    """One requested design: ``method`` None means "best applicable"."""

    method: str | None
    options: dict
    path: str
    label: str | None = None
    scaling: str = "fault-gain"  # design.scaling (fdi_cli.design.scaling)


@dataclass
class Spec:
    name: str
    plant: Plant
    designs: list[DesignChoice]
    evaluation: dict
    simulation: dict | None
    requirements: dict | None
    report: dict
    description: str = ""
    source: str = ""
    file: str | None = None
    controller: Controller | None = None
    uncertainty: dict | None = None
    nonlinear: dict | None = None
    warnings: list[str] = field(default_factory=list)
    context: Context | None = field(default=None, repr=False)

    @property
    def closed_loop(self) -> bool:
        return self.controller is not None


def build_spec(data: dict, ctx: Context) -> Spec:
    plant = build_plant(data, ctx)
    warnings: list[str] = []
    controller = build_controller(data.get("controller"), plant, ctx)
    if controller is not None:  # the loop the designs work in (fdi_cli.model.loop.controller_of)
        plant = replace(plant, meta={**plant.meta, "controller": controller})
    uncertainty = data.get("uncertainty")
    if uncertainty is not None:
        check_uncertainty(uncertainty, plant, ctx)
        kind = next(k for k, v in uncertainty.items() if v is not None) if any(
            v is not None for v in uncertainty.values()) else None
        if kind is None:
            raise ctx.error(("uncertainty",), "expected one of norm_bounded, polytopic, stochastic, parametric, multimodel")
        uncertainty = {"kind": kind, **uncertainty[kind]}
        plant = replace(plant, meta={**plant.meta, "uncertainty": typed_uncertainty(uncertainty, plant, ctx)})
    nonlinear = data["plant"].get("nonlinear")
    if nonlinear is not None:
        check_nonlinear(nonlinear, plant, ctx)
        plant.meta["nonlinear_declared"] = True

    designs = _build_designs(data, ctx)
    evaluation = _build_evaluation(data.get("evaluation"), plant, ctx)
    simulation = data.get("simulation")
    if simulation is not None:
        _check_simulation(simulation, plant, controller, ctx, evaluation)
    requirements = data.get("requirements")
    if requirements is not None:
        _check_requirements(requirements, plant, simulation, ctx)
    report = data.get("report") or {"formats": ["html", "md", "json"]}
    return Spec(name=data["name"], plant=plant, designs=designs, evaluation=evaluation,
                simulation=simulation, requirements=requirements, report=report,
                description=data.get("description") or "", source=data.get("source") or "",
                file=ctx.file, controller=controller, uncertainty=uncertainty, nonlinear=nonlinear,
                warnings=warnings, context=ctx)


def _build_designs(data, ctx) -> list[DesignChoice]:
    from fdi_cli.design.registry import is_method_name, unknown_method_message

    entries = [(("design",), data["design"])] if data.get("design") is not None else []
    if data.get("designs") is not None:
        entries = [(("designs", i), d) for i, d in enumerate(data["designs"])]
    if not entries:
        entries = [(("design",), {"method": None, "options": None, "name": None})]
    out = []
    for path, d in entries:
        method = d.get("method")
        if method is not None and not is_method_name(method):
            raise ctx.error(path + ("method",), unknown_method_message(method))
        out.append(DesignChoice(method, dict(d.get("options") or {}), ".".join(str(p) for p in path),
                                d.get("name"), d.get("scaling") or "fault-gain"))
    return out


def _build_evaluation(ev, plant: Plant, ctx) -> dict:
    ev = dict(ev or {"function": "rms", "window": None, "threshold": None})
    ev["function"] = ev.get("function") or "rms"
    th = dict(ev.get("threshold") or {"method": "norm"})
    th["method"] = th.get("method") or "norm"
    th["margin"] = th.get("margin") or 1.0
    if th["method"] == "simulation" and th.get("far") is None:
        th["far"] = 0.01
    if th["method"] == "norm" and th.get("far") is not None:
        raise ctx.error(("evaluation", "threshold", "far"),
                        "a norm-based threshold has no FAR parameter (it bounds the fault-free residual); "
                        "use method: simulation for a FAR target")
    th["far_per"] = th.get("far_per") or "run"
    _check_far_per(th, ctx)
    ev["threshold"] = th
    return ev


def _check_far_per(th: dict, ctx) -> None:
    """``far_per: sample`` only for a threshold method that sets a per-sample level (exit 2 at the key)."""
    from fdi_cli.evaluation.registry import get_threshold

    accepted = get_threshold(th["method"]).far_per
    if th.get("far_per") == "sample" and "sample" not in accepted:
        raise ctx.error(("evaluation", "threshold", "far_per"),
                        f"threshold method {th['method']} " + ("sets its FAR per run only (far_per: run)" if accepted
                                                               else "takes no FAR target"))


def simulation_bytes(plant: Plant, runs: int, samples: float) -> float:
    """Estimated memory [bytes] of the Monte Carlo arrays of :mod:`fdi_cli.simulate.montecarlo`: per run
    and sample the random inputs (disturbance, process and measurement noise channels), the outputs y
    and the residuals (about one per output) and u (nonlinear simulation), 8 bytes each."""
    q = plant.Bw.shape[1] if plant.Bw is not None else 0
    channels = plant.kd + q + (plant.m if plant.Rv is not None else 0) + 2 * plant.m + plant.ku + plant.n
    return 8.0 * runs * (samples + 1) * max(channels, 1)


def _check_simulation(sim, plant: Plant, controller, ctx, evaluation=None):
    path = ("simulation",)
    if plant.ts is None:
        raise ctx.error(("plant", "ts"), "missing: simulation needs a sampling time ts > 0 for the continuous plant")
    if sim.get("plant") == "nonlinear" and plant.meta.get("nonlinear_declared") is not True:
        raise ctx.error(path + ("plant",), "simulating the nonlinear plant needs a plant.nonlinear section")
    duration = sim["duration"]
    if duration / plant.ts < 2:
        raise ctx.error(path + ("duration",), f"shorter than two samples (ts = {plant.ts})")
    window = (evaluation or {}).get("window")
    if window is not None and window > duration:
        raise ctx.error(("evaluation", "window"), f"{window:g} s is longer than the simulated run "
                        f"(simulation.duration = {duration:g} s): the evaluation would never see a full window")
    samples = duration / plant.ts
    if samples > MAX_SAMPLES:
        raise ctx.error(path + ("duration",), f"{samples:.3g} samples at ts = {plant.ts}; at most {MAX_SAMPLES} "
                        "per run (shorten the duration or lengthen ts)")
    th_runs = ((evaluation or {}).get("threshold") or {}).get("runs")
    for where, runs in ((path + ("runs",), sim["runs"]), (("evaluation", "threshold", "runs"), th_runs)):
        if runs is not None and simulation_bytes(plant, runs, samples) > MAX_SIMULATION_BYTES:
            raise ctx.error(where, f"{runs} runs of {int(samples) + 1} samples need about "
                            f"{simulation_bytes(plant, runs, samples) / 1024 ** 3:.3g} GiB for the Monte "
                            f"Carlo signals; at most {MAX_SIMULATION_BYTES / 1024 ** 3:g} GiB (lower runs, or "
                            "shorten the duration or lengthen ts)")
    nu = controller.nw if controller is not None else plant.ku
    what = "references w" if controller is not None else "inputs"
    inp = sim.get("input") or {"kind": "zero"}
    sim["input"] = inp
    kind = inp.get("kind") or "zero"
    inp["kind"] = kind
    ipath = path + ("input",)
    needs = {"zero": [], "step": ["value"], "sine": ["amplitude", "frequency"], "prbs": ["amplitude", "period"],
             "table": ["time", "values"]}[kind]
    for key in needs:
        if inp.get(key) is None:
            raise ctx.error(ipath + (key,), f"missing: input kind {kind} needs {', '.join(needs)}")
    for key in ("value", "amplitude", "offset"):
        v = inp.get(key)
        if v is not None and v.size not in (1, nu):
            raise ctx.error(ipath + (key,), f"expected 1 or {nu} entries ({nu} {what}), got {v.size}")
    if kind != "zero" and nu == 0:
        raise ctx.error(ipath + ("kind",), "the plant has no known inputs to drive")
    if kind == "table":
        t, vals = inp["time"], inp["values"]
        if np.any(np.diff(t) <= 0):
            raise ctx.error(ipath + ("time",), "expected strictly increasing times")
        if vals.shape != (t.size, nu):
            raise ctx.error(ipath + ("values",), f"expected {t.size}x{nu} (one row per time, one column per input), "
                            f"got {vals.shape[0]}x{vals.shape[1]}")
    for i, sc in enumerate(sim.get("scenarios") or []):
        spath = path + ("scenarios", i)
        if sc["fault"] not in plant.fault_names:
            raise ctx.error(spath + ("fault",), f"unknown fault {sc['fault']!r}; faults are {', '.join(plant.fault_names)}")
        if sc["start"] >= duration:
            raise ctx.error(spath + ("start",), f"the fault starts at or after the end of the simulation ({duration})")
        shape = sc.get("shape") or "step"
        sc["shape"] = shape
        req = {"step": ["magnitude"], "sine": ["magnitude", "frequency"], "pulse": ["magnitude", "duration"],
               "ramp": []}[shape]
        for key in req:
            if sc.get(key) is None:
                raise ctx.error(spath + (key,), f"missing: a {shape} fault needs {', '.join(req)}")
        if shape == "ramp" and sc.get("slope") is None and (sc.get("magnitude") is None or sc.get("duration") is None):
            raise ctx.error(spath + ("slope",), "missing: a ramp needs slope, or magnitude and duration")


def _check_requirements(req, plant, sim, ctx):
    scen = {s["name"] for s in (sim or {}).get("scenarios") or []}
    for what in ("fdr", "max_delay"):
        if isinstance(req.get(what), dict):
            for key in req[what]:
                if key not in scen and key not in plant.fault_names:
                    raise ctx.error(("requirements", what, key), f"not a scenario or fault name (scenarios: "
                                    f"{', '.join(sorted(scen)) or 'none'}; faults: {', '.join(plant.fault_names)})")
    fdr = req.get("fdr")
    if (fdr is not None or req.get("max_delay") is not None or req.get("far") is not None) and sim is None:
        raise ctx.error(("requirements",), "requirements need a simulation section to be assessed")
