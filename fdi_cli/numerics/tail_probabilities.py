"""Two tail probabilities of the Monte Carlo assessment without importing :mod:`scipy.stats`.

``import scipy.stats`` costs about 0.5 s CPU (it builds every distribution's docstring at import), a tenth
of a whole ``fdi design`` on a bundled benchmark, for two functions. Both are evaluated here with the Boost
routines that :mod:`scipy.stats` itself calls, through :mod:`scipy.special` (loaded anyway by
:mod:`scipy.optimize` and :mod:`scipy.linalg`), so the numbers are the ones :mod:`scipy.stats` gives, to the
last bit: ``tests/numerics/test_tail_probabilities.py`` compares them on grids of the arguments used.
Standard statistics, not from Ding 2008.
"""

from __future__ import annotations

import numpy as np


def beta_quantiles(q, a: float, b: float) -> np.ndarray:
    """Quantiles of the Beta(a, b) distribution, ``scipy.stats.beta.ppf(q, a, b)``.

    Parameters
    ----------
    q : array_like
        Probabilities in [0, 1].
    a, b : float
        The shape parameters, > 0.

    Returns
    -------
    ndarray
        The quantiles, the shape of ``q``.
    """
    from scipy.special import betaincinv

    return betaincinv(a, b, np.asarray(q, dtype=float))


def fisher_greater(table) -> float:
    """p-value of the one-sided Fisher exact test on a 2×2 table, alternative "greater" (the odds ratio
    of the first row exceeds the second's): ``scipy.stats.fisher_exact(table, alternative="greater")[1]``.

    With rows n1 = a + b and n2 = c + d of ``table`` = [[a, b], [c, d]], the p-value is the hypergeometric
    distribution function P(X ≤ b), X the count from the first row among the b + d draws of the second
    column from the n1 + n2 units; 1 when a row or a column of the table is empty.

    Parameters
    ----------
    table : array_like
        2×2 non-negative integer counts.

    Returns
    -------
    float
        The p-value in [0, 1].
    """
    try:  # the routine of scipy.stats.hypergeom.cdf; a private name, so a scipy without it falls back to scipy.stats
        from scipy.special._ufuncs import _hypergeom_cdf
    except ImportError:
        from scipy.stats import fisher_exact

        return float(fisher_exact(np.asarray(table, dtype=np.int64), alternative="greater")[1])

    (a, b), (c, d) = np.asarray(table, dtype=np.int64).tolist()
    n1, n2, draws = a + b, c + d, b + d
    if 0 in (n1, n2, a + c, draws):
        return 1.0
    if b >= min(n1, draws):  # the upper end of the support
        return 1.0
    return float(min(max(_hypergeom_cdf(b, n1, draws, n1 + n2), 0.0), 1.0))
