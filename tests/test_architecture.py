"""The package's import layering (README "Layout") and the start-up time of ``fdi --help``.

Every module of :mod:`fdi_cli` is parsed with :mod:`ast`; each ``import fdi_cli…`` and
``from fdi_cli… import …`` (at module level or inside a function) is an edge to the module it names
(``from fdi_cli.report import markdown`` names ``fdi_cli.report.markdown``). The implicit import of a
parent package's ``__init__`` is not an edge.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fdi_cli"

# The layer order, top to bottom. A module may import modules of its own layer (no cycles) and of
# the layers below it, never of a layer above. An entry names a module or a package (all of it);
# the longest entry that matches a module decides its layer.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("entry", ("fdi_cli.__main__", "fdi_cli.cli")),
    ("commands", ("fdi_cli.batch", "fdi_cli.sweep", "fdi_cli.monitor", "fdi_cli.codegen", "fdi_cli.api")),
    ("pipeline", ("fdi_cli.pipeline", "fdi_cli.assessment")),
    ("report", ("fdi_cli.report",)),
    ("spec loading", ("fdi_cli.spec",)),  # spec/__init__, build, format: names methods and thresholds
    ("design", ("fdi_cli.design",)),
    ("isolation", ("fdi_cli.isolation",)),
    # peers: the Monte Carlo runs evaluate residuals, statistical thresholds discretise the installation
    ("evaluation, simulation", ("fdi_cli.evaluation", "fdi_cli.simulate")),
    ("analysis", ("fdi_cli.analysis",)),
    ("model", ("fdi_cli.model",)),  # plant, uncertainty, internal form, option validation
    ("schema", ("fdi_cli.spec.schema", "fdi_cli.spec.yamlio", "fdi_cli.spec.limits")),
    ("numerics", ("fdi_cli.numerics",)),
    # progress bars, number formatting, the executor: used by every layer, import nothing of fdi
    ("base", ("fdi_cli.errors", "fdi_cli.atomic", "fdi_cli.progress", "fdi_cli.numfmt", "fdi_cli.jsontext", "fdi_cli.executor",
              "fdi_cli")),
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "fdi_cli")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "fdi_cli":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in MODULES else target)
    found.discard(name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def layer_of(module: str) -> int:
    best, best_len = None, -1
    for index, (_, entries) in enumerate(LAYERS):
        for entry in entries:
            exact_only = entry == "fdi_cli"
            if module == entry or (not exact_only and module.startswith(entry + ".")):
                if len(entry) > best_len:
                    best, best_len = index, len(entry)
    if best is None:
        raise AssertionError(f"{module} is in no layer of tests/test_architecture.py")
    return best


def test_every_module_has_a_layer_and_every_import_resolves():
    for name, targets in GRAPH.items():
        layer_of(name)
        unknown = sorted(t for t in targets if t not in MODULES)
        assert not unknown, f"{name} imports unknown modules {unknown}"


def test_no_import_runs_upwards():
    upwards = []
    for name, targets in sorted(GRAPH.items()):
        for target in sorted(targets):
            if layer_of(target) < layer_of(name):
                upwards.append(f"{name} ({LAYERS[layer_of(name)][0]}) -> {target} ({LAYERS[layer_of(target)][0]})")
    assert not upwards, "imports against the layer order:\n" + "\n".join(upwards)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_circular_imports():
    assert _cycles(GRAPH) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_fdi_help_starts_fast():
    """``fdi --help`` imports no heavy library: under 0.3 s wall (the best of 5 runs, so that a busy neighbour
    on a shared machine does not decide it)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "fdi_cli", "--help"], env=env, cwd=ROOT,
                              capture_output=True, text=True, timeout=60)
        best = min(best, time.perf_counter() - t0)
        assert done.returncode == 0, done.stderr
    assert best < 0.3, f"fdi --help took {best:.3f} s"


@pytest.mark.parametrize("heavy", ["numpy", "scipy", "matplotlib", "yaml"])
def test_the_cli_module_imports_no_heavy_library(heavy):
    code = f"import sys, fdi_cli.cli; sys.exit({heavy!r} in sys.modules)"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    assert subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, timeout=60).returncode == 0
