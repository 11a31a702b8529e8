"""requirements.far_on (issue #19, item 5): the FAR requirement on the nominal plant, the sampled plants or both."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from fdi_cli.pipeline import check_requirements


def _check(req: dict, sampled: bool):
    spec = SimpleNamespace(requirements=req, simulation={"scenarios": []})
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
    assert spec.requirements["far_on"] == "both"
    assert [i["what"] for i in _check(spec.requirements, True)["items"]] == ["far", "far[sampled plants]"]
    assert _check({"far_on": "nominal"}, True)["declared"] is False
