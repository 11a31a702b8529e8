"""Size limits of the package: no module over 600 lines, no function over 80 lines (split by job).

Lines are counted without docstrings (the numpydoc Parameters / Returns / Raises sections that
``tests/test_docstrings.py`` asks for must not force a split): a module's physical lines minus the lines
of every docstring in it, a function's lines (``def`` to its last line, nested functions included) minus
its own docstring. :data:`ALLOWED` lists the current exceptions with their counts; it may only shrink —
an exception that grows, or a new one, fails, and so does an entry that is no longer needed.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fdi_cli"
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80

#: the exceptions of today, "module" or "module:function" → lines; to be split, never to grow
ALLOWED = {
}


def _docstring_lines(node) -> int:
    body = getattr(node, "body", None)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        return body[0].end_lineno - body[0].lineno + 1
    return 0


def sizes() -> dict[str, int]:
    """Every module and function of the package with its line count (docstrings excluded)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        src = path.read_text(encoding="utf-8")
        tree = ast.parse(src, filename=str(path))
        rel = path.relative_to(ROOT).as_posix()
        docs = sum(_docstring_lines(n) for n in ast.walk(tree)
                   if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef))
        out[rel] = len(src.splitlines()) - docs
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                key = f"{rel}:{node.name}"
                out[key] = max(out.get(key, 0), node.end_lineno - node.lineno + 1 - _docstring_lines(node))
    return out


def _limit(key: str) -> int:
    return MAX_FUNCTION_LINES if ":" in key else MAX_MODULE_LINES


def test_no_new_long_module_or_function():
    over = {k: v for k, v in sizes().items() if v > _limit(k)}
    new = {k: v for k, v in over.items() if k not in ALLOWED}
    grown = {k: (v, ALLOWED[k]) for k, v in over.items() if k in ALLOWED and v > ALLOWED[k]}
    assert not new, f"over {MAX_MODULE_LINES} lines per module / {MAX_FUNCTION_LINES} per function: {new}"
    assert not grown, f"allowed exceptions that grew (lines now, allowed): {grown}"


def test_the_allow_list_only_shrinks():
    now = sizes()
    stale = {k: now.get(k) for k in ALLOWED if now.get(k, 0) <= _limit(k)}
    assert not stale, f"no longer over the limit (or gone): remove from ALLOWED: {stale}"
    loose = {k: (now[k], v) for k, v in ALLOWED.items() if k in now and now[k] < v}
    assert not loose, f"shrunk: lower the allowed count to the current one (now, allowed): {loose}"
