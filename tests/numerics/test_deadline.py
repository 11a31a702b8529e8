"""The wall-clock deadline of LMI solves (fdi_cli.numerics.deadline): the interior-point method stops at it (checked
per iteration, status TimeLimit, no point), fdi_cli.numerics.lmi.solve raises TimeLimitError naming the LMI and its
size and tries no further solver, and a solve predicted to overrun is not begun."""

from __future__ import annotations

import time

import numpy as np
import pytest

import fdi_cli.numerics.sdp as sdp
from fdi_cli.analysis.robust_polytopic import robust_hinf_polytopic
from fdi_cli.errors import NumericsError, TimeLimitError
from fdi_cli.numerics.deadline import Deadline, ipm_work
from fdi_cli.numerics.statespace import SS


class CountedDeadline(Deadline):
    """A deadline that passes at its ``checks``-th query (deterministic: no clock)."""

    def __init__(self, checks: int):
        super().__init__(at=time.monotonic() + 3600.0)
        self.checks, self.calls = checks, 0

    def passed(self) -> bool:
        self.calls += 1
        return self.calls >= self.checks


def _polytope(n=6, vertices=5, seed=3) -> list[SS]:
    """Stable vertex systems A₀ + δ_i (a common Lyapunov matrix exists: the δ_i are small)."""
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n))
    A0 -= (np.max(np.linalg.eigvals(A0).real) + 1.0) * np.eye(n)
    B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((2, n)), np.zeros((2, 2))
    return [SS(A0 + 0.05 * rng.standard_normal((n, n)), B, C, D) for _ in range(vertices)]


def test_the_interior_point_method_stops_at_the_iteration_the_deadline_passes():
    """Lemma 8.2 on 5 vertices (n = 6): solved without a deadline in more than 5 iterations; with a deadline that
    passes at its 4th query (the lmi layer queries it once before the solve, the method at the start of every
    iteration) the method ends after 2 iterations with status TimeLimit and no point, and solve raises TimeLimitError naming the LMI, its size and the cap."""
    systems = _polytope()
    seen = []
    real = sdp.solve_blocks

    def spy(*a, **k):
        sol = real(*a, **k)
        seen.append((sol.status, sol.iterations, sol.x))
        return sol

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sdp, "solve_blocks", spy)
        full = robust_hinf_polytopic(systems, solvers=("IPM",), scale_states=False)
        assert seen[-1][0] in ("Solved", "AlmostSolved") and seen[-1][1] > 5
        with pytest.raises(TimeLimitError) as exc:
            robust_hinf_polytopic(systems, solvers=("IPM", "CLARABEL", "SCS"), scale_states=False,
                                  deadline=CountedDeadline(4))
    assert seen[-1] == ("TimeLimit", 2, None)
    assert len(seen) == 2  # no further solver, no second coordinate system, after the cut
    msg = str(exc.value)
    assert "Lemma 8.2" in msg and "safety cap cut" in msg
    assert "rows in 6 blocks" in msg and f"{6 * 7 // 2 + 1} unknowns" in msg
    assert isinstance(exc.value, NumericsError) and exc.value.exit_code == 3
    assert np.isfinite(full["gamma"])


def test_a_passed_deadline_begins_no_solve(monkeypatch):
    calls = []
    monkeypatch.setattr(sdp, "solve_blocks", lambda *a, **k: calls.append(1))
    with pytest.raises(TimeLimitError, match="safety cap"):
        robust_hinf_polytopic(_polytope(), solvers=("IPM",), scale_states=False, deadline=Deadline.after(-1.0))
    assert calls == []


def test_a_solve_predicted_to_overrun_is_not_begun(monkeypatch):
    """One measured solve of the same work that took 1000 s (20 iterations): with 60 s left the next is predicted to
    take 1000 s and is not begun; the message gives the prediction and the time left."""
    systems = _polytope()
    n, k = 6, 5
    work = ipm_work(n * (n + 1) // 2 + 1, [(n * (n + 1) // 2, n)] + [(n * (n + 1) // 2 + 1, n + 4)] * k)
    d = Deadline.after(60.0)
    d.record(work, 20, 1000.0)
    assert d.predicted(work) == pytest.approx(1000.0, rel=0.05)
    calls = []
    monkeypatch.setattr(sdp, "solve_blocks", lambda *a, **k: calls.append(1))
    with pytest.raises(TimeLimitError, match=r"not begun.*predicted to take"):
        robust_hinf_polytopic(systems, solvers=("IPM",), scale_states=False, deadline=d)
    assert calls == []


def test_a_wall_clock_deadline_cuts_a_solve_within_one_iteration():
    """A medium LMI (Lemma 8.2, n = 12, 8 vertices): its uncut solve measured in the same run (seconds per
    iteration); with a real deadline at a third of that duration the solve ends within the deadline plus one
    iteration (bound: two iterations, for the load of a shared machine, plus 0.2 s of set-up and the cvxpy-free
    assembly) and is reported as cut."""
    systems = _polytope(n=12, vertices=8, seed=5)
    seen = []
    real = sdp.solve_blocks

    def spy(*a, **k):
        t0 = time.monotonic()
        sol = real(*a, **k)
        seen.append((sol.status, sol.iterations, time.monotonic() - t0))
        return sol

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sdp, "solve_blocks", spy)
        robust_hinf_polytopic(systems, solvers=("IPM",), scale_states=False)
        status, iters, full = seen[-1]
        per_iteration = full / iters
        cap = full / 3
        t0 = time.monotonic()
        with pytest.raises(TimeLimitError):
            robust_hinf_polytopic(systems, solvers=("IPM",), scale_states=False, deadline=Deadline.after(cap))
        elapsed = time.monotonic() - t0
    assert seen[-1][0] == "TimeLimit" and 0 < seen[-1][1] < iters
    assert elapsed <= cap + 2 * per_iteration + 0.2, (elapsed, cap, per_iteration)
