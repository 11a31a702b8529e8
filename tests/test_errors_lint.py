"""Errors of the library (``fdi_cli/errors.py``): everything that reaches the command line is an ``FdiError``
subclass with its exit code. Two escapes remain, each only where it is stated:

* ``raise ValueError`` marks a programming error — an argument of the Python API that the spec schema or the
  calling code rules out — and must say so in a comment (``# programming error: …``) on its line or the
  comment lines right above it;
* ``except Exception`` (or a bare ``except:``) only at a boundary — a third-party library that raises any
  type, a batch worker that must not take the batch down, the command line's entry point — stated as
  ``# boundary: …`` on the ``except`` line. A catch-all that cleans up and re-raises is not one.

:data:`ALLOWED` lists the modules that have them, with their counts: a new one fails until it is stated and
listed here (the list may only shrink).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fdi_cli"

#: module → (programming-error ValueErrors, boundary ``except Exception``)
ALLOWED = {
    "fdi_cli/batch.py": (0, 1),
    "fdi_cli/cli.py": (0, 1),
    "fdi_cli/design/integrated/comparison.py": (3, 0),
    "fdi_cli/design/integrated/monte_carlo.py": (1, 0),
    "fdi_cli/design/observer_parity/observer_forms.py": (1, 0),
    "fdi_cli/design/registry.py": (1, 0),
    "fdi_cli/design/scaling.py": (1, 0),
    "fdi_cli/evaluation/functions.py": (2, 0),
    "fdi_cli/evaluation/norm/threshold_generator.py": (1, 0),
    "fdi_cli/isolation/decision.py": (2, 0),
    "fdi_cli/model/transfer.py": (0, 1),
    "fdi_cli/monitor.py": (1, 0),
    "fdi_cli/numerics/affine.py": (6, 0),
    "fdi_cli/numerics/defaults.py": (1, 0),
    "fdi_cli/numerics/hminus.py": (3, 0),
    "fdi_cli/numerics/lmi.py": (0, 1),
    "fdi_cli/numerics/parity.py": (3, 0),
    "fdi_cli/numerics/sdp.py": (1, 0),
    "fdi_cli/numerics/statespace.py": (1, 0),
    "fdi_cli/numerics/timedomain.py": (1, 0),
    "fdi_cli/report/jobs.py": (0, 1),
    "fdi_cli/simulate/lti.py": (1, 0),
    "fdi_cli/simulate/montecarlo.py": (1, 0),
    "fdi_cli/simulate/nonlinear.py": (3, 0),
    "fdi_cli/simulate/reduction.py": (1, 0),
    "fdi_cli/simulate/signals.py": (2, 0),
    "fdi_cli/spec/model_sections.py": (0, 1),
}


def _is_value_error(exc) -> bool:
    node = exc.func if isinstance(exc, ast.Call) else exc
    return isinstance(node, ast.Name) and node.id == "ValueError"


def _catches_everything(handler: ast.ExceptHandler) -> bool:
    """A handler of every exception that does not re-raise it (``except BaseException: clean up; raise`` is fine)."""
    last = handler.body[-1]
    if isinstance(last, ast.Raise) and last.exc is None:
        return False
    if handler.type is None:
        return True
    types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return any(isinstance(t, ast.Name) and t.id in ("Exception", "BaseException") for t in types)


def _stated(lines: list[str], first: int, last: int, marker: str) -> bool:
    """Whether ``marker`` is in a comment of lines first..last (1-based) or of the comment lines right above."""
    text = [ln.partition("#")[2] for ln in lines[first - 1:last]]
    i = first - 2
    while i >= 0 and lines[i].lstrip().startswith("#"):
        text.append(lines[i])
        i -= 1
    return any(marker in t for t in text)


def findings() -> tuple[dict[str, tuple[int, int]], list[str]]:
    """Per module the (ValueError, except Exception) counts, and every occurrence without its statement."""
    counts, unstated = {}, []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        src = path.read_text(encoding="utf-8")
        lines = src.splitlines()
        nv = ne = 0
        for node in ast.walk(ast.parse(src, filename=rel)):
            if isinstance(node, ast.Raise) and node.exc is not None and _is_value_error(node.exc):
                nv += 1
                if not _stated(lines, node.lineno, node.end_lineno, "programming error"):
                    unstated.append(f"{rel}:{node.lineno}: raise ValueError without '# programming error: …'")
            elif isinstance(node, ast.ExceptHandler) and _catches_everything(node):
                ne += 1
                if not _stated(lines, node.lineno, node.lineno, "boundary"):
                    unstated.append(f"{rel}:{node.lineno}: except Exception without '# boundary: …'")
        if nv or ne:
            counts[rel] = (nv, ne)
    return counts, unstated


def test_every_value_error_and_catch_all_is_stated():
    _, unstated = findings()
    assert not unstated, "\n".join(unstated)


def test_no_new_value_error_or_catch_all():
    counts, _ = findings()
    new = {k: v for k, v in counts.items() if v[0] > ALLOWED.get(k, (0, 0))[0] or v[1] > ALLOWED.get(k, (0, 0))[1]}
    assert not new, f"new raise ValueError / except Exception (use an FdiError subclass of fdi_cli/errors.py): {new}"


def test_the_allow_list_only_shrinks():
    counts, _ = findings()
    stale = {k: (counts.get(k, (0, 0)), v) for k, v in ALLOWED.items() if counts.get(k, (0, 0)) != v}
    assert not stale, f"fewer than allowed: lower ALLOWED to the current counts (now, allowed): {stale}"


def test_the_lint_sees_what_it_must(tmp_path):
    """The checker itself: an unstated ValueError and catch-all are found, stated ones pass."""
    pkg = tmp_path / "fdi_cli"
    pkg.mkdir()
    (pkg / "m.py").write_text("def f(x):\n    if x:\n        raise ValueError('x')\n    try:\n        pass\n"
                              "    except Exception:\n        pass\n"
                              "    # programming error: callers pass x >= 0\n    raise ValueError('y')\n"
                              "def g():\n    try:\n        pass\n    except BaseException:\n        raise\n")
    global ROOT, PACKAGE
    old = ROOT, PACKAGE
    ROOT, PACKAGE = tmp_path, pkg
    try:
        counts, unstated = findings()
    finally:
        ROOT, PACKAGE = old
    assert counts == {"fdi_cli/m.py": (2, 1)}
    assert [u.split(": ", 1)[0] for u in unstated] == ["fdi_cli/m.py:3", "fdi_cli/m.py:6"]
