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


def expired(ctx, kind: str | None = None, reserve: bool = True) -> bool:
    """Whether the refinement's time budget (option ``time_limit``) is spent, or (``kind``) a solve of that kind, at
    its last measured duration (:func:`timed`; not yet measured: the costliest solve so far), would not end before
    it, less (``reserve``: a certified design exists) the duration of one full-P analysis, kept for the d → r
    certificate after the refinement (an LMI of at most that size); remembered for the report."""
    costs = ctx["costs"]
    proxy = max(costs.values(), default=0.0)  # a kind not yet measured: the costliest solve so far
    need = 0.0 if kind is None else costs.get(kind, proxy) + (costs.get("analysis", proxy) if reserve else 0.0)
    ctx["expired"] = ctx["expired"] or time.monotonic() + need > ctx["deadline"]
    return ctx["expired"]


def timed(ctx, kind: str, solve, *args, **kwargs):
    """``solve(*args, **kwargs)``, its wall time recorded as the cost estimate of ``kind`` (a failed solve too) and
    in ``ctx["solve_times"]``."""
    t0 = time.monotonic()
    try:
        return solve(*args, **kwargs)
    finally:
        dt = time.monotonic() - t0
        ctx["costs"][kind] = dt
        ctx["solve_times"].append((kind, dt))


def fits(deadline: float, solve_times, kind: str) -> bool:
    """Whether a solve of ``kind``, at its last duration in ``solve_times`` ([(kind, seconds)], the record of
    :func:`timed`; 0 when none was measured), ends before ``deadline`` (time.monotonic)."""
    last = [dt for k, dt in solve_times if k == kind]
    return time.monotonic() + (last[-1] if last else 0.0) <= deadline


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
