"""The source lines of the package, for the lint-style tests (stability, Riccati solves, references)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "fdi_cli"


def package_lines(skip: tuple[str, ...] = ()) -> Iterator[tuple[str, int, str]]:
    """(path relative to fdi_cli/, 1-based line number, line) of every .py file except those in ``skip``."""
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in skip:
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            yield rel, i, line
