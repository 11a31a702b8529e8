"""Numbers as text for people (console, report, messages): significant digits, ∞ for an infinite value.

Any layer may use it (it imports nothing of fdi)."""

from __future__ import annotations

import math


def sig(x, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits (``%g``: 42.63, 1.972e-115); ∞ / −∞ for infinities, "–" for None,
    yes/no for a bool; integers and text unchanged."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float) or hasattr(x, "dtype"):  # numpy scalars too
        v = float(x)
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.{digits}g}"
    return str(x)
