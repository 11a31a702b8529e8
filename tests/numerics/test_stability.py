"""One stability decision (fdi_cli.numerics.stability) and the lint rule that keeps it the only one."""

from __future__ import annotations

import re

import numpy as np
from package_scan import package_lines

from fdi_cli.numerics import defaults as nd
from fdi_cli.numerics.stability import is_stable, on_boundary, stability_margin, unstable_mask
from fdi_cli.numerics.statespace import SS

# an ad-hoc pole-location test: a real part compared with 0 or a negative margin, or a modulus with 1
AD_HOC = re.compile(r"\.real\)?\s*(<|<=|>|>=)\s*(0(\.0*)?\b|-)"
                    r"|abs\([^()]*(\([^()]*\))?[^()]*\)\)?\s*(<|<=|>|>=)\s*1(\.0*)?\s*(-|\)|$|\s*(if|else|for|and|or)\b)")
# legitimate uses that are not stability decisions (file, text of the line)
ALLOWED = {
    # the report's plant section: to use is_stable (report/ is another branch's area)
    ("report/writer.py", "stable = np.all(np.abs(np.linalg.eigvals(plant.A)) < 1) if plant.discrete else np.all("),
    ("report/writer.py", "np.linalg.eigvals(plant.A).real < 0)"),
    # the direction of a real signature vector, not a pole
    ("design/integrated/monte_carlo.py", "sig = np.outer(np.ones(n_sig), v.real if np.linalg.norm(v.real) > 0 else np.abs(v))"),
}


def _ad_hoc() -> list[str]:
    return [f"{rel}:{i}: {line.strip()}" for rel, i, line in package_lines(skip=("numerics/stability.py",))
            if AD_HOC.search(line.split("#")[0]) and (rel, line.strip()) not in ALLOWED]


def test_no_ad_hoc_stability_checks_outside_numerics_stability():
    assert _ad_hoc() == [], "decide stability with fdi_cli.numerics.stability (is_stable, unstable_mask)"


def test_the_lint_pattern_finds_the_usual_forms():
    for bad in ("stable = bool(np.all(np.abs(ev) < 1)) if d else bool(np.all(ev.real < 0))",
                "bad = [x for x in z if x.real >= -1e-9 * sc]", "if np.max(np.abs(lam)) >= 1 - 1e-9:",
                "if (np.abs(ev) >= 1).any():"):
        assert re.search(AD_HOC, bad), bad
    for good in ("if abs(z.imag) <= 1e-12 * max(abs(z), 1.0):", "rho = float(np.max(np.abs(p)))",
                 "if np.real(tf_value(gi, 0.0)) < 0:"):
        assert not re.search(AD_HOC, good), good


def test_the_predicate_and_its_tolerance():
    assert is_stable([-1.0, -2 + 3j], False) and not is_stable([-1.0, 0.0], False)
    assert is_stable(np.zeros(0), True) and is_stable([0.5, -0.9j], True) and not is_stable([1.0], True)
    # relative in CT: −1e-11 is rounding next to a pole at −100; −1e-3 next to −1e6 is a slow stable pole
    assert not is_stable([-1e-11, -100.0], False) and is_stable([-1e-3, -1e6], False)
    assert not is_stable([1 - 1e-13], True)
    with nd.override(stability=1e-14):
        assert is_stable([1 - 1e-13], True)
    # zeros are decided with the looser zero_stability tolerance
    assert is_stable([-1e-8], False) and not is_stable([-1e-10], False, zeros=True)
    assert list(unstable_mask([-1.0, 1e-3, 2j], False)) == [False, True, True]
    stack = np.array([[-1.0, -2.0], [-1.0, 0.5]])
    assert list(is_stable(stack, False)) == [True, False]
    assert stability_margin([-1.0, -0.5], False) == 0.5 and abs(stability_margin([0.5], True) - 0.5) < 1e-15
    assert list(on_boundary([1j, -1.0 + 1j], False)) == [True, False]
    assert list(on_boundary([1j, 0.5], True)) == [True, False]


def test_ss_is_stable_delegates():
    assert SS([[-1.0]], [[1.0]], [[1.0]], [[0.0]]).is_stable()
    assert not SS([[-1e-12]], [[1.0]], [[1.0]], [[0.0]]).is_stable()
    assert not SS([[1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1).is_stable()
