"""Files written whole or not at all: the text goes to a temporary sibling that is renamed onto the
target only when complete, so a failure or a kill never leaves a half-written output."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_text_file(path, newline: str | None = ""):
    """``with atomic_text_file(p) as fh: ...`` writes ``p`` (UTF-8) atomically; the folder is created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "w", newline=newline, encoding="utf-8") as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
