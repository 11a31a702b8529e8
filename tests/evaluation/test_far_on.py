"""requirements.far_on (issue #19, item 5) and fdr_on (issue #20, item 5): the FAR requirement on the nominal plant,
the sampled plants or both; the FDR requirement on the nominal plant, the worst sampled plant or both."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from fdi_cli.pipeline import check_requirements


def _check(req: dict, sampled: bool):
    spec = SimpleNamespace(requirements=req, simulation={"scenarios": []}, evaluation={})
    design = SimpleNamespace(result=SimpleNamespace(indices={"sensitive_to": {}}))
    assessment = {"far": 0.0, "scenarios": {}}
    if sampled:
        assessment["far_uncertain"] = {"far": 0.3}
    return check_requirements(spec, assessment, design)


@pytest.mark.parametrize("far_on, sampled, items, met", [
    ("both", True, ["far", "far[sampled plants]"], False),
    ("nominal", True, ["far"], True),
    ("sampled", True, ["far[sampled plants]"], False),
    ("both", False, ["far"], True),
    ("sampled", False, ["far"], True),  # no sampled plants: the nominal one is the only one assessed
])
def test_far_on_selects_the_plants(far_on, sampled, items, met):
    res = _check({"far": 0.1, "far_on": far_on}, sampled)
    assert [i["what"] for i in res["items"]] == items and res["met"] is met and res["declared"]


def test_far_on_default_is_both_and_alone_declares_nothing(write_spec):
    from conftest import small_spec

    from fdi_cli.spec import load_spec

    spec = load_spec(write_spec(small_spec("far_on", requirements={"far": 0.1})))
    assert spec.requirements["far_on"] == spec.requirements["fdr_on"] == "both"
    assert [i["what"] for i in _check(spec.requirements, True)["items"]] == ["far", "far[sampled plants]"]
    assert _check({"far_on": "nominal"}, True)["declared"] is False
    assert _check({"far_on": "nominal", "fdr_on": "sampled"}, True)["declared"] is False


def _check_fdr(fdr_on: str | None, worst: float | None):
    """One scenario "s" of FDR 1 on the nominal plant; ``worst``: the lowest FDR of a sampled plant (None: no
    sampled plants)."""
    req = {"fdr": 0.9} if fdr_on is None else {"fdr": 0.9, "fdr_on": fdr_on}
    spec = SimpleNamespace(requirements=req, simulation={"scenarios": []}, evaluation={})
    design = SimpleNamespace(result=SimpleNamespace(indices={"sensitive_to": {}}))
    assessment = {"far": 0.0, "scenarios": {"s": {"fault": "f", "fdr": 1.0, "delay_mean": 0.1}}}
    if worst is not None:
        assessment["uncertainty"] = {"plants": 50, "scenarios": {"s": {"fdr": 0.8, "fdr_min": worst,
                                                                     "fdr_worst_plant": 7}}}
    return check_requirements(spec, assessment, design)


@pytest.mark.parametrize("fdr_on, worst, items, met", [
    (None, 0.0, ["fdr[s]", "fdr[s][worst sampled plant]"], False),  # the default: both
    ("both", 0.95, ["fdr[s]", "fdr[s][worst sampled plant]"], True),
    ("sampled", 0.0, ["fdr[s][worst sampled plant]"], False),
    ("nominal", 0.0, ["fdr[s]"], True),
    ("sampled", None, ["fdr[s]"], True),  # no sampled plants: the nominal one is the only one assessed
])
def test_fdr_on_judges_the_worst_sampled_plant(fdr_on, worst, items, met):
    """The FDR requirement over the uncertainty is judged on the worst sampled plant (its FDR over its own runs),
    not on the pooled FDR (0.8 here); fdr_on: nominal keeps the shortfall as a qualification naming that plant."""
    res = _check_fdr(fdr_on, worst)
    assert [i["what"] for i in res["items"]] == items and res["met"] is met
    if "fdr[s][worst sampled plant]" in items:
        assert next(i for i in res["items"] if i["what"].endswith("plant]"))["achieved"] == worst
    assert bool(res["qualified"]) is (fdr_on == "nominal")
    if res["qualified"]:
        assert "worst plant's FDR is 0 < 0.9 (plant 7; pooled FDR 0.8)" in res["qualified"][0]
    assert _check_fdr("nominal", None)["declared"]
