"""Issue #19, "what must hold": on seeded random plants with exact decoupling and no noise, no design reports a FAR
above its target (norm thresholds: none; every fourth plant a simulation threshold with a per-run FAR 0.05) and none
reports a fault "detected" whose gain cannot lift J over the threshold.

Independent check of the second promise: the exported generator is composed with the plant here
(:func:`fdi_cli.model.internal.internal_form`), the fault's peak-to-peak gain bound ‖R_f‖_peak (ℓ1 norm of the
impulse response, ≥ the peak of the fault's response to a step of that size, and the rms over any window is at
most the peak) times |magnitude| bounds the fault's share of J; a detection needs it to reach J_th minus the
largest fault-free J of the assessment. Faults that enter like the disturbance are decoupled with it and must never
be called detected. The count scales with FDI_SLOW_BUDGET (30 plants at 1)."""

from __future__ import annotations

import numpy as np
import pytest
from budget import SLOW
from conftest import plant_spec_dict, random_plant
from scipy.stats import binom

from fdi_cli import pipeline
from fdi_cli.errors import FdiError
from fdi_cli.evaluation.norm.nominal import peak_gain_bound
from fdi_cli.model.internal import internal_form
from fdi_cli.simulate.montecarlo import DETECTED
from fdi_cli.spec import load_spec

PLANTS = max(4, int(round(30 * SLOW)))
FAR_TARGET = 0.05
METHODS = ("uio", "ui-parity", "uido")


def _spec(seed: int, tmp_path):
    rng = np.random.default_rng(seed)
    plant = random_plant(rng, 3, 2, 1, kd=1, kf=2, domain="continuous", ts=0.05, bound_kind="l2", bound=1.0,
                         fault_kinds=["sensor", "process"])
    mags = 10.0 ** rng.uniform(-12, 1, size=2)
    sim = {"duration": 6.0, "runs": 20, "seed": seed, "input": {"kind": "step", "value": [1.0]},
           "scenarios": [{"name": f"s{j}", "fault": f"f{j + 1}", "shape": "step", "start": 3.0,
                          "magnitude": float(mags[j])} for j in range(2)]}
    ev = {"function": "rms", "window": 0.5}
    if seed % 4 == 3:  # an empirical threshold with a per-run FAR target
        ev["threshold"] = {"method": "simulation", "far": FAR_TARGET}
    spec = plant_spec_dict(plant, f"p{seed}", METHODS[seed % len(METHODS)], evaluation=ev, simulation=sim)
    if seed % 2:  # the process fault enters like the disturbance: decoupled with it
        spec["faults"][1]["B"] = spec["disturbances"][0]["B"]
        spec["faults"][1]["D"] = spec["disturbances"][0]["D"]
    import yaml

    p = tmp_path / f"p{seed}.yaml"
    p.write_text(yaml.safe_dump(spec, sort_keys=False))
    return load_spec(str(p))


@pytest.mark.slow
def test_decoupled_noise_free_designs_keep_their_far_and_detect_only_what_they_can(tmp_path):
    checked = detected = decoupled = 0
    for seed in range(PLANTS):
        spec = _spec(seed, tmp_path)
        try:
            d = pipeline.design_one(spec, spec.designs[0])
        except FdiError:  # the method does not apply to this plant: no claim to check
            continue
        th, a, sig = pipeline.assess(spec, d)
        checked += 1
        if th["method"] == "norm":  # the norm threshold's target: no fault-free alarm
            assert a["far"] == 0.0, (seed, th, a["far"])
        else:  # the per-run target, within the binomial 99.9 % upper limit of the assessment's runs
            assert a["far"] <= binom.ppf(0.999, a["runs"], FAR_TARGET) / a["runs"], (seed, th, a["far"])
        form = internal_form(spec.plant, d.result.generator.system)
        J0 = float(np.max(sig["J_fault_free_max"]))
        for name, v in a["verdict"].items():
            sc = next(s for s in spec.simulation["scenarios"] if s["name"] == name)
            if v["verdict"] != DETECTED:
                continue
            detected += 1
            gain = peak_gain_bound(form.fault(spec.plant, sc["fault"]))
            assert gain * abs(sc["magnitude"]) >= (th["value"] - J0) * (1 - 1e-6), (seed, name, gain, th["value"])
            if seed % 2 and sc["fault"] == "f2":
                raise AssertionError(f"seed {seed}: a fault decoupled with the disturbance is called detected")
        if seed % 2 and d.result.indices.get("sensitive_to", {}).get("f2") is False:
            decoupled += 1
    print(f"{checked} plants designed, {detected} detections checked, {decoupled} decoupled faults")
    assert checked >= PLANTS // 2 and detected >= 1 and decoupled >= 1, (checked, detected, decoupled)
