"""fdi_cli.numerics.tail_probabilities gives the numbers of scipy.stats to the last bit (bitwise equality, no
tolerance) on the arguments the assessment uses, and the Fisher p-value is checked independently against the
exact hypergeometric sum in rational arithmetic."""

from __future__ import annotations

import math
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
from scipy.stats import beta, fisher_exact

from fdi_cli.numerics.tail_probabilities import beta_quantiles, fisher_greater


@pytest.mark.parametrize("far", [0.1, 0.05, 0.01, 0.002, 0.001])
def test_beta_quantiles_equal_scipy_stats_for_quantile_threshold(far):
    # the order statistic of evaluation.norm.nominal.quantile_threshold for every run count up to 2000
    for N in range(1, 2001):
        k = int(math.ceil((1 - far) * (N + 1)))
        if k <= N:
            q = [0.005, 0.995]
            assert np.array_equal(beta_quantiles(q, k, N + 1 - k), beta.ppf(q, k, N + 1 - k)), (N, k)


def test_beta_quantiles_equal_scipy_stats_for_clopper_pearson():
    for n in range(1, 101):
        for k in range(n + 1):
            for q, a, b in ((0.005, k, n - k + 1), (0.995, k + 1, n - k)):
                if a > 0 and b > 0:
                    assert float(beta_quantiles(q, a, b)) == float(beta.ppf(q, a, b)), (k, n, q)


def _exact_greater(a, b, c, d):
    """P(X ≤ b) of the hypergeometric law in rational arithmetic (independent of scipy)."""
    n1, n2, draws = a + b, c + d, b + d
    if 0 in (n1, n2, a + c, draws):
        return Fraction(1)
    total = math.comb(n1 + n2, draws)
    return Fraction(sum(math.comb(n1, x) * math.comb(n2, draws - x)
                        for x in range(max(0, draws - n2), min(b, draws) + 1)), total)


@pytest.mark.parametrize("n1,n0", [(1, 1), (3, 7), (20, 20), (50, 200), (200, 200)])
def test_fisher_greater_equals_scipy_stats_bitwise(n1, n0):
    step = 1 if n1 * n0 <= 2500 else 7
    for k1 in range(0, n1 + 1, step if n1 > 50 else 1):
        for k0 in range(0, n0 + 1, step):
            table = [[k1, n1 - k1], [k0, n0 - k0]]
            p = fisher_greater(table)
            assert p == float(fisher_exact(table, alternative="greater")[1]), table
            # independent check: the exact tail, 1e-12 relative (Boost's hypergeometric CDF is not correctly rounded)
            exact = float(_exact_greater(k1, n1 - k1, k0, n0 - k0))
            assert abs(p - min(exact, 1.0)) <= 1e-12 * exact + 1e-300, table


def test_assessment_tail_probabilities_do_not_import_scipy_stats():
    code = ("import sys; from fdi_cli.numerics.tail_probabilities import beta_quantiles, fisher_greater; "
            "beta_quantiles([0.005, 0.995], 199, 2); fisher_greater([[30, 170], [2, 198]]); "
            "print('scipy.stats' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_fisher_falls_back_to_scipy_stats_without_the_private_routine(monkeypatch):
    """A scipy without the private ``_hypergeom_cdf`` gives the same p-values through scipy.stats."""
    import sys
    import types

    from scipy.stats import fisher_exact

    from fdi_cli.numerics.tail_probabilities import fisher_greater

    tables = [[[3, 17], [12, 8]], [[0, 5], [0, 5]], [[10, 0], [2, 8]], [[40, 160], [2, 198]]]
    direct = [fisher_greater(t) for t in tables]
    monkeypatch.setitem(sys.modules, "scipy.special._ufuncs", types.ModuleType("scipy.special._ufuncs"))
    for t, p in zip(tables, direct):
        want = float(fisher_exact(t, alternative="greater")[1])
        assert fisher_greater(t) == want == p
