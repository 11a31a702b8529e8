"""Sampled installations that grow without bound over a run are named (simulate.uncertain.unstable_installations),
and the assessment warns that the FAR/FDR over the sampled plants then measure the instability."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from fdi_cli.report.status import assessment_warnings
from fdi_cli.simulate.uncertain import unstable_installations


def _asm(eigs):
    return SimpleNamespace(system=SimpleNamespace(A=np.diag(np.asarray(eigs, float))))


def test_growth_over_the_run_decides():
    asms = [_asm([0.5, 0.9]), _asm([1.0, 0.2]), _asm([1.001]), _asm([1.01])]
    out = unstable_installations(asms, samples=201)
    # ρ^(N−1): 1 (stable), 1 (marginal), 1.001^200 = 1.22 (below the factor 2), 1.01^200 = 7.3
    assert out["plants"] == [3]
    assert np.isclose(out["growth"], 1.01 ** 200)
    assert unstable_installations(asms[:2], samples=201) == {"plants": [], "growth": 1.0}


def test_the_warning_names_the_count_and_the_growth():
    fu = {"unstable_plants": 3, "plants": 50, "uncertainty": "polytopic", "growth": 7.3}
    w = assessment_warnings({}, {"far": 0.0, "far_uncertain": fu})
    assert any("3 of the 50 plants" in x and "7.3×" in x and "polytopic" in x for x in w)
    assert not any("plants sampled" in x for x in assessment_warnings({}, {"far": 0.0, "far_uncertain": {
        **fu, "unstable_plants": 0}}))
