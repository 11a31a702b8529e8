"""Progress bars on stderr for the long loops (Monte Carlo scenarios and chunks, design selection, LMI refinement
rounds, batch specs), drawn only when the command line has switched them on (stderr a terminal, no ``--json``).

Any layer may use it (it imports nothing of fdi)::

    from fdi_cli.progress import bar, track

    with bar("LMI refinement", total=rounds) as b:
        for k in range(rounds):
            ...
            b.advance(note=f"γ = {gamma:.4g}")

    for sc in track(scenarios, "Monte Carlo: scenarios", lambda sc: sc["name"]):
        ...

Bars nest: the open bars share one line, outermost first (``batch 2/5 three_tank › Monte Carlo 3/5 s3``).
Switched off (the default: library use, tests, pipes, ``--json``) or in a process forked from the one that
switched them on (batch workers), a bar only counts.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from contextlib import contextmanager

_state = {"stream": None, "pid": None, "stack": [], "line": False, "last": 0.0}
#: seconds between two redraws of the progress line
_REDRAW_S = 0.1
_WIDTH = 20


def enable(stream=None) -> None:
    """Draw bars on ``stream`` (default: sys.stderr), from this process only."""
    _state.update(stream=stream or sys.stderr, pid=os.getpid())


def disable() -> None:
    _state.update(stream=None, pid=None)


def _out():
    return _state["stream"] if _state["pid"] == os.getpid() else None


def message(text: str) -> None:
    """One line on the progress stream (a stage message), above the bars; nothing when switched off."""
    out = _out()
    if out is None:
        return
    out.write(("\r\x1b[K" if _state["line"] else "") + text + "\n")
    out.flush()
    _state["line"] = False
    _render(force=True)


class Bar:
    """A counter ``done`` of ``total`` steps (total None: a count only) with a ``note`` on the item in progress."""

    def __init__(self, label: str, total: int | None):
        self.label, self.total, self.done, self.note = label, total, 0, ""
        self.t0 = time.monotonic()

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done += n
        self.note = note or self.note
        _render(force=self.total is not None and self.done >= self.total)

    def text(self) -> str:
        if self.total:
            k = min(_WIDTH, round(_WIDTH * self.done / self.total))
            count = f"[{'#' * k}{'.' * (_WIDTH - k)}] {self.done}/{self.total}"
        else:
            count = str(self.done)
        return f"{self.label} {count}" + (f" {self.note}" if self.note else "")


def _render(force: bool = False) -> None:
    """Redraw the progress line: every open bar, outermost first, cut to the terminal's width."""
    out, stack = _out(), _state["stack"]
    now = time.monotonic()
    if out is None or not stack or (not force and now - _state["last"] < _REDRAW_S):
        return
    _state["last"] = now
    line = f"  {' › '.join(b.text() for b in stack)}  {now - stack[0].t0:.0f} s"
    width = shutil.get_terminal_size((100, 20)).columns - 1
    out.write("\r\x1b[K" + (line if len(line) <= width else line[: width - 1] + "…"))
    out.flush()
    _state["line"] = True


@contextmanager
def bar(label: str, total: int | None = None):
    """A progress bar over ``total`` steps for the ``with`` block; yields the :class:`Bar` (call ``advance``)."""
    b = Bar(label, total)
    _state["stack"].append(b)
    _render(force=True)
    try:
        yield b
    finally:
        _state["stack"].remove(b)
        out = _out()
        if _state["stack"]:
            _render(force=True)
        elif out is not None and _state["line"]:
            out.write("\r\x1b[K")  # the last finished bar leaves no line behind
            out.flush()
            _state["line"] = False


def track(items, label: str, name=None):
    """Iterate over ``items`` (a sequence) with a bar counting them; ``name(item)`` labels the item in progress."""
    with bar(label, total=len(items)) as b:
        for item in items:
            if name is not None:
                b.note = str(name(item))
                _render()
            yield item
            b.advance()
