"""Each bundled benchmark's default design meets its declared requirements (issue #19, item 6), with the spec's own
runs scaled by FDI_SLOW_BUDGET (all of them at budget 1), and reports a smallest detectable size per additive fault."""

from __future__ import annotations

import pytest
from budget import SLOW as BUDGET

from fdi_cli.pipeline import run_design
from fdi_cli.spec import load_spec

BENCHMARKS = ["dc_motor", "ehsa", "inverted_pendulum", "three_tank", "vehicle_lateral"]


@pytest.mark.slow
@pytest.mark.parametrize("name", BENCHMARKS)
def test_default_design_meets_the_requirements(name):
    spec = load_spec(name)
    out = run_design(spec, runs=max(50, int(spec.simulation["runs"] * min(BUDGET, 1.0))))
    assert out.requirements["declared"]
    failed = [i for i in out.requirements["items"] if not i["met"]]
    assert not failed, failed
    sizes = out.primary.smallest_detectable
    assert set(sizes) == {f.name for f in spec.plant.additive_faults}
    if spec.uncertainty is not None and "far" in spec.requirements:
        # far_on: both on every benchmark with a declared uncertainty: its sampled installations are physical
        # (none grows without bound) and the FAR requirement holds on them too
        fu = out.assessment["far_uncertain"]
        assert spec.requirements["far_on"] == "both" and fu["unstable_plants"] == 0, fu
        assert any(i["what"] == "far[sampled plants]" for i in out.requirements["items"])


@pytest.mark.slow
def test_dc_motor_book_figures_at_the_extreme_gain_errors():
    """Figs 9.2, 9.3, 9.8, 9.9 are drawn at Δ = −100. Noise-free runs at Δ = 0, ±100 (plant B + E Δ H, the
    bundled generator and threshold generator, composed here): f_A = 0.05 and f_S1 = −0.125, −0.25 alarm within
    0.5 s of the onset and never before it at every Δ; f_A = 0.006 alarms at Δ = 0 and +100 but not at Δ = −100
    (peak J/J_th < 1), as the spec comment states."""
    from dataclasses import replace

    import numpy as np

    from fdi_cli import pipeline
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.simulate.assembly import assemble
    from fdi_cli.simulate.lti import simulate
    from fdi_cli.simulate.montecarlo import window_samples
    from fdi_cli.simulate.signals import known_input, time_grid

    spec = load_spec("dc_motor")
    spec.simulation["scenarios"] = []
    d = pipeline.design_one(spec, spec.designs[0])
    _, _, sig = pipeline.assess(spec, d, runs=2)
    plant, unc = spec.plant, spec.uncertainty
    t = time_grid(spec.simulation["duration"], plant.ts)
    th = np.broadcast_to(np.asarray(sig["threshold"], float), t.shape)
    u = known_input(spec.simulation["input"], t, plant.ku, np.random.default_rng(0))
    nw = window_samples(spec.evaluation["window"], plant.ts)
    cases = {("f_A", 0.05): True, ("f_S1", -0.125): True, ("f_S1", -0.25): True, ("f_A", 0.006): None}
    for delta in (0.0, 100.0, -100.0):
        asm = assemble(replace(plant, B=plant.B + unc["E"] @ (delta * unc["H"])), None, d.result.generator.system)
        fi, ri = asm.inputs["f"], asm.inputs["ref"]
        for (name, mag), fast in cases.items():
            f = np.zeros((t.size, fi.stop - fi.start))
            f[t >= 25.0, [x.name for x in plant.additive_faults].index(name)] = mag
            cols = list(range(ri.start, ri.stop)) + list(range(fi.start, fi.stop))
            r = simulate(asm.system.columns(cols), np.concatenate([u, f], axis=1)[None])[:, :, asm.outputs["r"]]
            over = evaluate(r, "rms", nw)[0] > th
            assert not over[t < 25.0].any(), (delta, name)
            if fast:
                assert over[(t >= 25.0) & (t <= 25.5)].any(), (delta, name, mag)
            else:
                assert over.any() == (delta != -100.0), (delta, name, mag)
