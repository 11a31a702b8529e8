"""The README's tour and its Python example as a new user runs them: every command is an ``fdi`` command with
options it has, everything the tour writes goes under ``reports/`` (nothing in the repository root), and no
command of the tour replaces the report of another design; the Python example names only what it imports and
its python-control spec loads. (The tour itself is run end to end on a fresh clone by hand: it takes minutes.)
"""

from __future__ import annotations

import ast
import builtins
import glob
import re
import shlex
from pathlib import Path

import pytest

from fdi_cli.cli import main

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
#: options of `fdi design` that change the design or its assessment (a report of another design)
VARIANT = ("-m", "--method", "-o", "--option", "--runs", "--seed", "--all-methods")


def _block(heading: str, lang: str) -> str:
    """The first fenced ``lang`` block after the README heading."""
    start = README.index(heading)
    m = re.compile(rf"```{lang}\n(.*?)```", re.S).search(README, start)
    return m.group(1)


def _tour() -> list[list[str]]:
    """The tour's commands as argument lists (after ``.venv/bin/fdi``), globs expanded, comments dropped."""
    cmds = []
    for line in _block("## A short tour", "sh").splitlines():
        words = shlex.split(line, comments=True)
        assert words[0] == ".venv/bin/fdi", line
        args = []
        for w in words[1:]:
            args += sorted(str(Path(p).relative_to(ROOT)) for p in glob.glob(str(ROOT / w))) if "*" in w else [w]
        cmds.append(args)
    return cmds


def _value(args: list[str], *names: str) -> str | None:
    for i, a in enumerate(args[:-1]):
        if a in names:
            return args[i + 1]
    return None


def _parsed(args: list[str]):
    """The click context of one tour command (parsed, not run); the shell redirect split off."""
    argv = args[: args.index(">")] if ">" in args else args
    cmd = main.commands[argv[0]]
    return cmd, cmd.make_context(argv[0], argv[1:])


def test_the_tour_has_its_commands():
    names = [a[0] for a in _tour()]
    assert {"validate", "methods", "design", "export", "check", "batch", "schema", "simulate", "monitor",
            "codegen"} <= set(names)


@pytest.mark.parametrize("args", _tour(), ids=lambda a: " ".join(a)[:60])
def test_every_tour_command_parses(args):
    cmd, ctx = _parsed(args)
    assert ctx.command is cmd


def _written(args: list[str]) -> list[tuple[str, tuple]]:
    """(path the command writes, the design variant it writes there) for one tour command."""
    out = [(args[args.index(">") + 1], ())] if ">" in args else []
    name, argv = args[0], args[: args.index(">")] if ">" in args else args
    if name == "design":
        spec = Path(argv[1]).stem
        variant = tuple(a for i, a in enumerate(argv) if a in VARIANT or (i and argv[i - 1] in VARIANT))
        out.append((_value(argv, "--out") or f"reports/{spec}", (spec, *variant)))
    elif name == "batch":
        out.append((_value(argv, "--junit"), ()))
        root = _value(argv, "--out") or "reports"
        out += [(f"{root}/{Path(p).stem}", (Path(p).stem,)) for p in glob.glob(str(ROOT / argv[1] / "*.yaml"))]
    elif name == "monitor":
        data = Path(_value(argv, "--data"))
        out.append((_value(argv, "--out") or str(data.with_name(data.stem + "_monitor.csv")), ()))
    elif name in ("simulate", "codegen") or (name == "export" and "--out" in argv):
        out.append((_value(argv, "--out"), ()))
    return out


def test_the_tour_writes_under_reports_only_and_no_design_replaces_another():
    written: dict[str, set] = {}
    for args in _tour():
        for path, variant in _written(args):
            assert path and Path(path).parts[0] == "reports" and ".." not in Path(path).parts, (args, path)
            written.setdefault(path, set()).add(variant)
    assert len(written) >= 10
    replaced = {p: v for p, v in written.items() if len(v) > 1}
    assert replaced == {}, f"tour commands writing different designs to one folder: {replaced}"


def test_the_python_example_names_only_what_it_imports_and_its_spec_loads():
    code = _block("From Python", "python")
    tree = ast.parse(code)
    bound = {a.asname or a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)
             for a in n.names}
    bound |= {t.id for n in ast.walk(tree) if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)}
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    assert used - bound - set(dir(builtins)) == set()
    import fdi_cli

    attrs = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
             and n.value.id == "fdi"}
    assert attrs and all(hasattr(fdi_cli, a) for a in attrs), attrs
    # run the statements that build the spec from python-control (the designs are the API tests' business)
    setup = [s for s in tree.body if "design" not in ast.unparse(s) and "res" not in ast.unparse(s)]
    scope: dict = {}
    exec(compile(ast.Module(body=setup, type_ignores=[]), "README.md", "exec"), scope)
    spec = fdi_cli.load_spec(scope["spec"])
    assert spec.plant.fault_names == ("f_y0",) and list(spec.plant.disturbance_channels) == ["d1"]
