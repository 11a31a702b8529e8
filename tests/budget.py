"""The budget of the long checks: ``FDI_SLOW_BUDGET`` (1 = full; ``make test`` and CI run 0.5, ``make test-all`` 1).

Tests marked ``@pytest.mark.slow`` scale their counts (plants, Monte Carlo runs, clusters) with it rather than
being skipped, so every long check still runs on the smaller budget.
"""

from __future__ import annotations

import os

#: the factor of the long checks' counts
SLOW = float(os.environ.get("FDI_SLOW_BUDGET", "1"))


def scaled(count: int, minimum: int = 1) -> int:
    """``count`` at the full budget, scaled by :data:`SLOW` and never below ``minimum``."""
    return max(minimum, int(round(count * SLOW)))
