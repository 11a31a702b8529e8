"""The default γ search (fdi_cli.design.robust.gamma_search): bracketing then bisection of the smallest γ with a
verified solution, for a feasibility monotone in γ (Ding 2008, Sec. 8.4.2: γ enters the bounded real lemma
linearly), within a deterministic work budget."""

from __future__ import annotations

import math

import pytest

from fdi_cli.design.robust.gamma_search import smallest_feasible
from fdi_cli.errors import NumericsError
from fdi_cli.numerics.deadline import Deadline


def _ctx(budget: int) -> dict:
    return {"deadline": Deadline.after(3600), "expired": False, "solve_budget": budget, "budget_spent": False,
            "solves": 0, "costs": {}, "solve_times": []}


def _probe(threshold: float, calls: list):
    def probe(g):
        calls.append(g)
        if g < threshold:
            raise NumericsError(f"no verified solution at γ = {g}")
        return {"gamma": g}
    return probe


@pytest.mark.parametrize("threshold,guess,step", [(1.2345, 100.0, 2.0), (1.2345, 1e-3, 2.0), (7.0, 7.02, 1.01)])
def test_the_bracket_holds_the_threshold_within_the_tolerance(threshold, guess, step):
    calls, rtol = [], 1e-2
    s = smallest_feasible(_probe(threshold, calls), guess, rtol, _ctx(40), step=step)
    lo, hi = s["bracket"]
    assert s["converged"] and lo < threshold <= hi <= lo * (1 + rtol) * (1 + 1e-12)
    assert s["gamma"] == hi and s["result"] == {"gamma": hi}
    assert s["probes"] == calls and s["feasible"] == [g >= threshold for g in calls]
    assert max(g for g in calls if g < threshold) == lo and min(g for g in calls if g >= threshold) == hi


def test_a_start_within_the_tolerance_needs_two_probes():
    """The start of the estimate route: γ_est (1 + rtol/2) with the step 1 + rtol, the estimate exact."""
    calls, rtol = [], 1e-2
    s = smallest_feasible(_probe(3.0, calls), 3.0 * (1 + rtol / 2), rtol, _ctx(10), step=1 + rtol)
    assert s["converged"] and len(calls) == 2 and s["feasible"] == [True, False]


def test_the_work_budget_ends_the_search_with_the_best_certified_gamma():
    calls = []
    ctx = _ctx(3)
    s = smallest_feasible(_probe(1.2345, calls), 100.0, 1e-3, ctx)
    assert len(calls) == 3 and ctx["budget_spent"] and not s["converged"]
    assert s["gamma"] == min(g for g in calls if g >= 1.2345)


def test_no_feasible_probe_returns_none_and_inf():
    s = smallest_feasible(_probe(math.inf, []), 1.0, 1e-2, _ctx(4))
    assert s["result"] is None and s["gamma"] == math.inf and s["feasible"] == [False] * 4
    assert s["probes"] == [1.0, 2.0, 8.0, 128.0]  # the step squared on the same side


def test_a_probe_cut_by_the_time_cap_ends_the_search_and_is_not_taken_as_infeasible():
    """The fourth probe is cut by the wall-clock cap (TimeLimitError): the search ends there with the feasible γ
    found so far, the cut γ is neither listed nor taken as a lower end of the bracket, and the cap is reported."""
    from fdi_cli.errors import TimeLimitError

    calls = []
    inner = _probe(1.2345, calls)

    def probe(g):
        if len(calls) == 3:
            calls.append(g)
            raise TimeLimitError("cut")
        return inner(g)

    ctx = _ctx(40)
    s = smallest_feasible(probe, 100.0, 1e-2, ctx)
    assert len(calls) == 4 and s["probes"] == calls[:3]
    assert s["bracket"][0] == max([0.0] + [g for g in calls[:3] if g < 1.2345])
    assert s["gamma"] == min(g for g in calls[:3] if g >= 1.2345) and not s["converged"]
    assert ctx["expired"] and "cut" in ctx["cut"]
