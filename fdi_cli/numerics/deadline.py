"""The wall-clock deadline of a chain of LMI solves: when it passes, the solve in progress stops (the interior-point
method checks it once per iteration, Clarabel and SCS get the time left as their own time limits), and a solve that
is predicted, from the measured cost of the interior-point solves before it under the same deadline, to end past it
is not begun (:class:`fdi_cli.errors.TimeLimitError` in both cases; :func:`fdi_cli.numerics.lmi.solve`).

The prediction scales the measured seconds per unit of work of earlier solves (:func:`ipm_work`: the flops of one
Newton system of the Schur-complement method, Σ_k (m_k² n_k² + m_k n_k³) + m³, times its iterations) by the work of
the new LMI and its expected iterations (the mean of the measured ones).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field


def ipm_work(unknowns: int, blocks) -> float:
    """Flops of one iteration of :func:`fdi_cli.numerics.sdp.solve_blocks` (the Schur complement and its factor) for
    ``blocks`` = [(m_k unknowns the block depends on, n_k its rows)] and ``unknowns`` in all."""
    return float(sum(m * m * n * n + m * n ** 3 for m, n in blocks)) + float(unknowns) ** 3


@dataclass
class Deadline:
    """``at``: time.monotonic() when the budget is spent; ``measured``: [(work per iteration, iterations, seconds)]
    of the interior-point solves run under it (:meth:`record`), the basis of :meth:`predicted`."""

    at: float
    measured: list = field(default_factory=list)

    @classmethod
    def after(cls, seconds: float) -> Deadline:
        """The deadline ``seconds`` from now."""
        return cls(time.monotonic() + float(seconds))

    def earlier(self, seconds: float) -> Deadline:
        """The deadline ``seconds`` before this one, sharing its record of measured solves (the cap of a step that
        must leave that much time to the steps after it)."""
        return Deadline(self.at - float(seconds), self.measured)

    def left(self) -> float:
        """Seconds until the deadline (negative once it has passed)."""
        return self.at - time.monotonic()

    def passed(self) -> bool:
        return time.monotonic() >= self.at

    def record(self, work: float, iterations: int, seconds: float) -> None:
        """Remember one interior-point solve: its work per iteration (:func:`ipm_work`), iterations and duration."""
        if work > 0 and iterations > 0:
            self.measured.append((float(work), int(iterations), float(seconds)))

    def predicted(self, work: float) -> float | None:
        """Predicted seconds of an interior-point solve of ``work`` per iteration: the median measured seconds per
        unit of work and iteration times the mean measured iterations (None before any solve was measured)."""
        if not self.measured:
            return None
        rates = sorted(s / (w * it) for w, it, s in self.measured)
        rate = rates[len(rates) // 2]
        iterations = sum(it for _, it, _ in self.measured) / len(self.measured)
        return rate * work * iterations

    def overruns(self, work: float) -> bool:
        """Whether a solve of ``work`` per iteration is predicted to end past the deadline (False when nothing was
        measured yet: the first solve is not refused on a guess)."""
        p = self.predicted(work)
        return p is not None and time.monotonic() + p > self.at
