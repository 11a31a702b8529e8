"""Progress bars on stderr for the long loops (Monte Carlo scenarios, design selection, LMI refinement rounds,
batch specs), drawn only when the command line has switched them on (stderr a terminal, no ``--json``).

Any layer may use it (it imports nothing of fdi)::

    from fdi_cli.progress import bar

    with bar("LMI refinement", total=rounds) as b:
        for k in range(rounds):
            ...
            b.advance(note=f"γ = {gamma:.4g}")

    for sc in track(scenarios, "Monte Carlo: scenarios", lambda sc: sc["name"]):
        ...

Bars nest: only the outermost open bar is drawn (a batch shows its specs, not each spec's scenarios), inner
ones count silently. Switched off (the default: library use, tests, pipes, ``--json``), a bar does nothing.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

_state = {"stream": None, "depth": 0, "line": False}
#: seconds between two redraws of a bar
_REDRAW_S = 0.1
_WIDTH = 24


def enable(stream=None) -> None:
    """Draw bars on ``stream`` (default: sys.stderr)."""
    _state["stream"] = stream or sys.stderr


def disable() -> None:
    _state["stream"] = None


def enabled() -> bool:
    return _state["stream"] is not None


def message(text: str) -> None:
    """One line on the progress stream (a stage message), above the bar being drawn; nothing when switched off."""
    out = _state["stream"]
    if out is None:
        return
    if _state["line"]:
        out.write("\r\x1b[K")
        _state["line"] = False
    out.write(text + "\n")
    out.flush()


class Bar:
    """A counter ``done`` of ``total`` steps (total None: a count only), drawn when it is the outermost bar."""

    def __init__(self, label: str, total: int | None, drawn: bool):
        self.label, self.total, self.done, self.note = label, total, 0, ""
        self._drawn, self._t0, self._last = drawn, time.monotonic(), 0.0
        self._draw(force=True)

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done += n
        self.note = note or self.note
        self._draw(force=self.total is not None and self.done >= self.total)

    def _draw(self, force: bool = False) -> None:
        out = _state["stream"]
        now = time.monotonic()
        if not self._drawn or out is None or (not force and now - self._last < _REDRAW_S):
            return
        self._last = now
        if self.total:
            k = min(_WIDTH, round(_WIDTH * self.done / self.total))
            count = f"[{'#' * k}{'.' * (_WIDTH - k)}] {self.done}/{self.total}"
        else:
            count = f"{self.done}"
        note = f"  {self.note}" if self.note else ""
        out.write(f"\r\x1b[K  {self.label} {count}  {now - self._t0:.0f} s{note}")
        out.flush()
        _state["line"] = True

    def close(self) -> None:
        out = _state["stream"]
        if self._drawn and out is not None and _state["line"]:
            out.write("\r\x1b[K")  # a finished bar leaves no line behind
            out.flush()
            _state["line"] = False


@contextmanager
def bar(label: str, total: int | None = None):
    """A progress bar over ``total`` steps for the ``with`` block; yields the :class:`Bar` (call ``advance``)."""
    b = Bar(label, total, drawn=_state["depth"] == 0)
    _state["depth"] += 1
    try:
        yield b
    finally:
        _state["depth"] -= 1
        b.close()


def track(items, label: str, name=None):
    """Iterate over ``items`` (a sequence) with a bar counting them; ``name(item)`` labels the item in progress."""
    with bar(label, total=len(items)) as b:
        for item in items:
            if name is not None:
                b.note = str(name(item))
                b._draw()
            yield item
            b.advance()
