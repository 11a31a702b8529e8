"""The wall-clock budget of the reference-model refinement (option ``time_limit``) and its progress lines."""

from __future__ import annotations

import math
import time

from fdi_cli.numerics.defaults import defaults

#: default wall-clock budget [s] of the reference-model refinement (option ``time_limit``)
TIME_LIMIT = 60.0


def deadline_of(opts) -> float:
    """time.monotonic() at which the budget ``time_limit`` (option) from now is spent."""
    return time.monotonic() + float(opts.get("time_limit", TIME_LIMIT))


def round_stalled(new: float, old: float) -> bool:
    """Whether a refinement round lowered the certified γ by less than the refine_rtol tolerance (relative): the rounds end."""
    return new > old * (1 - defaults["refine_rtol"])


def expired(ctx) -> bool:
    """Whether the refinement's time budget (option ``time_limit``) is spent; remembered for the report."""
    ctx["expired"] = ctx["expired"] or time.monotonic() > ctx["deadline"]
    return ctx["expired"]


def progress(ctx, what: str, gamma) -> None:
    """One line per refinement round on stderr when it is a terminal (the time budget in view)."""
    import sys

    if not sys.stderr.isatty():
        return
    left = ctx["deadline"] - time.monotonic()
    g = f"{gamma:.6g}" if gamma is not None and math.isfinite(gamma) else "none"
    print(f"  refinement: {what}: γ = {g} ({max(left, 0.0):.0f} s of the time budget left)", file=sys.stderr,
          flush=True)


def budget_warnings(info: dict, opts) -> list[str]:
    if not info.get("time_limit_reached"):
        return []
    return [f"the refinement stopped at its time budget (time_limit = {float(opts.get('time_limit', TIME_LIMIT)):g} s): γ_ref "
            "is certified for the design returned, a larger time_limit may lower it"]
