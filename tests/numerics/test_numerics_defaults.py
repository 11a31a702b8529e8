"""The tolerance registry (fdi_cli.numerics.defaults): one definition per tolerance, overridable."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from fdi_cli.errors import SpecError
from fdi_cli.numerics import defaults as nd

PACKAGE = Path(__file__).resolve().parents[2] / "fdi_cli"

# module-level tolerance constants that are not numerical decisions of the library (or not in its area):
ALLOWED_CONSTANTS = {
    ("monitor.py", "TIME_RTOL"),  # sample-time consistency of a CSV file (input checking)
    ("numerics/sdp.py", "TOL"),  # stopping criterion of the interior-point iteration (a solver setting)
    ("numerics/sdp.py", "TOL_INACCURATE"),  # ditto, for an iteration that had to stop
    ("numerics/sdp.py", "TOL_LOOSE"),  # ditto, the best iterate of a stalled or diverging run (re-verified)
}
NAMED = re.compile(r"(^|_)(R?TOL|MARGIN|ATOL|RTOL)(_|$)")


def test_every_entry_is_documented_and_in_range():
    rows = nd.table()
    assert len(rows) == len(nd.defaults) >= 15
    for row in rows:
        # relative tolerances lie in (0, 1); a ``*_limit`` is a factor (> 0)
        assert 0 < row["value"] and (row["value"] < 1 or row["name"].endswith("_limit")), row
        assert len(row["meaning"]) > 30, row


def test_set_override_reset():
    base = nd.defaults["rank_rtol"]
    with nd.override(rank_rtol=1e-6):
        assert nd.defaults["rank_rtol"] == 1e-6
        assert nd.resolve("rank_rtol", None) == 1e-6 and nd.resolve("rank_rtol", 1e-3) == 1e-3
    assert nd.defaults["rank_rtol"] == base
    nd.set(stability=1e-7)
    try:
        assert nd.defaults["stability"] == 1e-7
    finally:
        nd.reset("stability")
    assert nd.defaults["stability"] == nd.describe("stability").value
    with pytest.raises(KeyError, match="unknown numerical tolerance 'rank_tol'.*rank_rtol"):
        nd.set(rank_tol=1e-8)
    with pytest.raises(ValueError, match="in \\(0, 1\\)"):
        nd.set(rank_rtol=2.0)


def test_apply_overrides_names_the_bad_key_and_changes_nothing():
    base = dict(nd.defaults)
    with pytest.raises(SpecError, match=r"numerics\.rank_tol: unknown numerical tolerance"):
        nd.apply_overrides({"stability": 1e-6, "rank_tol": 1e-8})
    with pytest.raises(SpecError, match=r"numerics\.stability: .* got 'x'"):
        nd.apply_overrides({"stability": "x"})
    assert dict(nd.defaults) == base
    old = nd.apply_overrides({"riccati_rtol": 1e-7})
    try:
        assert nd.defaults["riccati_rtol"] == 1e-7 and old == {"riccati_rtol": base["riccati_rtol"]}
    finally:
        nd.set(**old)


def test_an_override_reaches_the_decision():
    import numpy as np

    from fdi_cli.numerics.zeros import normal_rank

    G = (np.array([[-1.0]]), np.zeros((1, 2)), np.zeros((2, 1)), np.array([[1.0, 1.0], [1.0, 1.0 + 1e-7]]))
    assert normal_rank(G).rank == 2
    with nd.override(rank_rtol=1e-6):
        assert normal_rank(G).rank == 1


def test_tolerance_constants_are_defined_once_in_the_registry():
    found = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "numerics/defaults.py":
            continue
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
            for t in targets:
                if isinstance(t, ast.Name) and NAMED.search(t.id) and (rel, t.id) not in ALLOWED_CONSTANTS:
                    found.append(f"{rel}: {t.id}")
    assert found == [], "define tolerances in fdi_cli/numerics/defaults.py"
