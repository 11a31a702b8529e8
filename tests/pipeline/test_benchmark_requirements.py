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
