"""The budget of the reference-model refinement: a number of LMI solves (option ``solve_budget``; work-based, so
the same spec and options give the same design on an idle and on a loaded machine) and a wall-clock safety cap
(option ``time_limit``, reported when it cuts); and the refinement's progress lines."""

from __future__ import annotations

import math
import time

from fdi_cli.errors import TimeLimitError
from fdi_cli.numerics.deadline import Deadline
from fdi_cli.numerics.defaults import defaults

#: default wall-clock safety cap [s] of a reference-model design (option ``time_limit``)
TIME_LIMIT = 60.0
#: default work budget of the refinement (option ``solve_budget``): at most this many LMI solves after the book's
#: block-diagonal LMI (the common-P analysis and round, the piece analyses, one round of (L, V) at the pieces'
#: certificates and its re-analysis on the closed-loop multi-model test, n = 6 with 7 models)
SOLVE_BUDGET = 12


def deadline_of(opts) -> Deadline:
    """The deadline (:class:`fdi_cli.numerics.deadline.Deadline`) at which the budget ``time_limit`` (option) from
    now is spent: the LMI solves of the design stop at it (:func:`fdi_cli.numerics.lmi.solve`)."""
    return Deadline.after(float(opts.get("time_limit", TIME_LIMIT)))


def round_stalled(new: float, old: float) -> bool:
    """Whether a refinement round lowered the certified γ by less than the refine_rtol tolerance (relative): the rounds end."""
    return new > old * (1 - defaults["refine_rtol"])


def expired(ctx, kind: str | None = None, reserve: bool = True) -> bool:
    """Whether the refinement's budget is spent: the work budget (``solve_budget`` LMI solves begun,
    :func:`timed`; deterministic), or the wall-clock safety cap ``time_limit``: (``kind``) a solve of that kind, at
    its last measured duration (not yet measured: the costliest solve so far), would not end before the deadline,
    less (``reserve``: a certified design exists) twice the duration of one full-P analysis, kept for the two LMIs
    after the refinement: the full-P re-certification of γ_ref and the d → r certificate (an LMI of at most that
    size; with one analysis kept, the family of bench/lmi_uncertain.py --part2 ended 0.4–1.2 s past a 60 s cap).
    Both are remembered for the report (``budget_spent``, ``expired``)."""
    if kind is not None and ctx["solves"] >= ctx["solve_budget"]:
        ctx["budget_spent"] = True
    costs = ctx["costs"]
    proxy = max(costs.values(), default=0.0)  # a kind not yet measured: the costliest solve so far
    ctx["reserve"] = 2 * costs.get("analysis", proxy) if reserve else 0.0
    need = 0.0 if kind is None else costs.get(kind, proxy) + ctx["reserve"]
    ctx["expired"] = ctx["expired"] or time.monotonic() + need > ctx["deadline"].at
    return ctx["budget_spent"] or ctx["expired"]


def solve_deadline(ctx) -> Deadline:
    """The deadline of a refinement solve: the design's, less the time that the last :func:`expired` kept for the
    two LMIs after the refinement (``reserve``: a certified design exists), so that a solve cut by it leaves them
    their time."""
    return ctx["deadline"].earlier(ctx.get("reserve", 0.0))


def timed(ctx, kind: str, solve, *args, **kwargs):
    """``solve(*args, **kwargs)``, counted against the work budget (the book's block-diagonal LMI excepted), its
    wall time recorded as the cost estimate of ``kind`` (a failed solve too) and in ``ctx["solve_times"]``; a solve
    cut (or not begun) by the wall-clock safety cap (TimeLimitError) marks the budget ``expired`` and is remembered
    (``ctx["cut"]``, its message: the LMI and its size) before the error is raised on."""
    t0 = time.monotonic()
    if kind != "block-diagonal LMI":
        ctx["solves"] = ctx.get("solves", 0) + 1
    try:
        return solve(*args, **kwargs)
    except TimeLimitError as exc:
        ctx["expired"], ctx["cut"] = True, f"{kind}: {exc}"
        raise
    finally:
        dt = time.monotonic() - t0
        ctx["costs"][kind] = dt
        ctx["solve_times"].append((kind, dt))


def fits(deadline: Deadline, solve_times, kind: str) -> bool:
    """Whether a solve of ``kind``, at its last duration in ``solve_times`` ([(kind, seconds)], the record of
    :func:`timed`; 0 when none was measured), ends before ``deadline``."""
    last = [dt for k, dt in solve_times if k == kind]
    return time.monotonic() + (last[-1] if last else 0.0) <= deadline.at


def capped_stop(deadline: Deadline, longest: float):
    """(stop, cut): ``stop()`` is True once a solve of the longest duration seen — ``longest`` seconds, or the time
    between two calls (a piece solved in between; the first call measures the common-P bound solved before it),
    whichever is larger — begun now would end past ``deadline`` (the wall-clock safety cap of the d → r
    certificate's pieces, whose LMIs differ from the refinement's: with ``longest`` alone a 60 s cap ended 5 s late
    on bench/lmi_uncertain.py --part2 seed 6); ``cut()`` tells whether it ever was."""
    cut, seen = [], {"last": time.monotonic(), "longest": longest}

    def stop() -> bool:
        now = time.monotonic()
        seen["longest"] = max(seen["longest"], now - seen["last"])
        seen["last"] = now
        if now + seen["longest"] > deadline.at:
            cut.append(True)
        return bool(cut)

    return stop, lambda: bool(cut)


#: work budget of the d → r certificate's parameter-dependent split in the designs without a refinement budget
#: (hminus-hinf-polytopic, whose design LMI certifies ‖(u, d) → r‖∞ < γ with a common P itself): at most this many
#: rounds of splitting or tightening (each one or two piece LMIs). 0: Lemma 8.2's common P only; on the n = 12
#: closed-loop multi-model test (11 models) the split's 3 rounds cost 12 s CPU and did not lower the common P's 20.85
CERTIFICATE_ROUNDS = 0


def work_stop(rounds: int = CERTIFICATE_ROUNDS):
    """A ``stop()`` for :func:`fdi_cli.analysis.robust_polytopic.bisect_pieces`: True from its ``rounds``-th call on
    (a deterministic, work-based end of the splitting; the bound stays valid, only looser)."""
    calls = []

    def stop() -> bool:
        calls.append(True)
        return len(calls) > rounds

    return stop


def progress(ctx, what: str, gamma) -> None:
    """One line per refinement round on the progress stream (:mod:`fdi_cli.progress`: stderr when the command line
    switched it on, a terminal without ``--json``), with the work and time budgets in view."""
    from fdi_cli import progress as stream

    left = ctx["deadline"].left()
    g = f"{gamma:.6g}" if gamma is not None and math.isfinite(gamma) else "none"
    budget = f"solve {ctx.get('solves', 0)} of {ctx['solve_budget']}, " if ctx.get("solve_budget") is not None else ""
    stream.message(f"  refinement: {what}: γ = {g} ({budget}{max(left, 0.0):.0f} s of the time cap left)")


def budget_warnings(info: dict, opts) -> list[str]:
    """The warning when the wall-clock safety cap ``time_limit`` cut the design (then its result depends on the
    machine's load); the work budget ``solve_budget`` is reported in the checks only."""
    if not info.get("time_limit_reached"):
        return []
    return [f"the wall-clock safety cap time_limit = {float(opts.get('time_limit', TIME_LIMIT)):g} s cut the design "
            f"before its work budget (solve_budget = {int(opts.get('solve_budget', SOLVE_BUDGET))} LMI solves) was "
            "spent: γ_ref is certified for the design returned, but it depends on the machine's load; a larger "
            "time_limit may lower it"]
