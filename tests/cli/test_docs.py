"""The documentation builds without warnings, and its generated references are complete: every command and
option of ``fdi``, every key of the spec format (walked in the JSON Schema, independently of the
generator) and every design method with its options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import click
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import fdi_docs  # noqa: E402

#: the tests reading the built docs: one xdist group, so that ``make test`` (--dist loadgroup) builds them once (the
#: module-scoped build ran on both workers: 3.5 and 3.0 s CPU of Sphinx, measured)
HTML = pytest.mark.xdist_group("docs-html")


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    """Build the docs once (warnings are errors); page name → HTML text."""
    out = tmp_path_factory.mktemp("html")
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-E", "-b", "html", str(ROOT / "docs"), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "WARNING" not in res.stderr, res.stderr
    return {p.stem: p.read_text(encoding="utf-8") for p in out.glob("*.html")}


@HTML
def test_docs_build_without_warnings(html):
    assert {"index", "tutorial", "spec", "methods", "cli", "contract", "faq"} <= set(html)


@HTML
def test_every_command_and_option_is_in_the_cli_reference(html):
    from fdi_cli.cli import main

    for name, cmd in main.commands.items():
        assert f'id="cli-{name}"' in html["cli"], name
        for p in cmd.params:
            for opt in p.opts + p.secondary_opts if isinstance(p, click.Option) else [p.human_readable_name]:
                assert opt in html["cli"], (name, opt)


def _schema_keys(s: dict, path: str = ""):
    """(dotted path of a mapping, key) for every key of the JSON Schema; [] = list entries, <name> = free keys."""
    for alt in s.get("anyOf", []):
        yield from _schema_keys(alt, path)
    for key, sub in s.get("properties", {}).items():
        yield path, key
        yield from _schema_keys(sub, f"{path}.{key}" if path else key)
    if "items" in s:
        yield from _schema_keys(s["items"], path + "[]")
    if isinstance(s.get("additionalProperties"), dict):
        yield from _schema_keys(s["additionalProperties"], path + ".<name>")


def _sections(rst: str) -> dict[str, str]:
    """Generated reST split at its labels: label → text up to the next label."""
    parts = rst.split("\n.. _")
    return {p.split(":", 1)[0].removeprefix(".. _"): p for p in parts}


@HTML
def test_every_spec_key_is_in_the_spec_reference(html):
    from fdi_cli.spec.format import json_schema

    sections = _sections(fdi_docs.spec_reference_rst())
    keys = list(_schema_keys(json_schema()))
    assert len(keys) > 150
    for path, key in keys:
        label = fdi_docs.anchor("spec", path)
        assert label in sections, path
        assert f"``{key}`` —" in sections[label], (path, key)
        assert f'id="{label}"' in html["spec"], label


@HTML
def test_every_method_and_option_is_in_the_method_guide(html):
    from fdi_cli.design.registry import all_methods

    sections = _sections(fdi_docs.methods_rst())
    for m in all_methods():
        label = fdi_docs.anchor("method", m.name)
        assert f'id="{label}"' in html["methods"], m.name
        for key in m.options.fields:
            assert f"``{key}`` —" in sections[label], (m.name, key)


def test_chapter_from_the_attribute_or_else_the_section():
    assert fdi_docs.chapter_of(SimpleNamespace(name="a", section="Ding 2008, Sec. 7.7, Thm 7.7")) == 7
    assert fdi_docs.chapter_of(SimpleNamespace(name="b", section="Ding 2008, Thm 7.6, Alg. 7.5")) == 7
    assert fdi_docs.chapter_of(SimpleNamespace(name="c", section="Ding 2008, Ch. 12 (Sec. 12.1–12.4)")) == 12
    assert fdi_docs.chapter_of(SimpleNamespace(name="d", section="Ding 2008, Secs. 14.3–14.4")) == 14
    assert fdi_docs.chapter_of(SimpleNamespace(name="e", section="Ding 2008, Sec. 5.4", chapter=6)) == 6
    assert fdi_docs.chapter_of(SimpleNamespace(name="f", section="Ding 2008, Sec. 5.4", chapter="Ch. 6")) == 6


def test_method_role_accepts_names_and_aliases_only():
    names = fdi_docs.method_names()
    assert names["uido"] == "uido" and "no-such-method" not in names


def _literal_blocks(rst: str) -> list[list[str]]:
    """The literal blocks (after a line ending in ``::``) of a reST text, each as its dedented lines."""
    blocks, lines = [], rst.splitlines()
    for i, line in enumerate(lines):
        if line.rstrip().endswith("::"):
            block = []
            for nxt in lines[i + 1:]:
                if nxt.strip() and not nxt.startswith("    "):
                    break
                block.append(nxt[4:].rstrip())
            blocks.append([b for b in block if b.strip()])
    return blocks


def _tutorial_spec() -> str:
    """The tutorial's ``tank.yaml``: its first literal block."""
    return "\n".join(_literal_blocks((ROOT / "docs" / "tutorial.rst").read_text(encoding="utf-8"))[0]) + "\n"


#: the broken copies of the tutorial's tank.yaml that docs/faq.rst shows, the command and its exit code
FAQ_CASES = {
    "bad_key.yaml": (("  ts: 0.1", "  sampling: 0.1"), ["validate"], 2),
    "missing.yaml": (("  domain: continuous\n", ""), ["validate"], 2),
    "bad_shape.yaml": (("C: [[1.0]]", "C: [[1.0, 2.0]]"), ["validate"], 2),
    "badname.yaml": (("output: y1", "output: y2"), ["validate"], 2),
    "syntax.yaml": (("A: [[-1.0]]", "A: [[-1.0]"), ["validate"], 2),
    "pols.yaml": (("poles:", "pols:"), ["validate"], 2),
    "undetectable.yaml": (("faults:\n", "faults:\n  - {name: leak, kind: process, B: [0.0], D: [0.0]}\n"),
                          ["check"], 1),
    "unstable.yaml": (("A: [[-1.0]]", "A: [[1.0]]"), ["design", "-o", "L=[[0.5]]", "--runs", "5"], 3),
}
FAQ_TANK_CASES = [(["design", "tank.yaml", "-m", "uido"], 3), (["design", "tank.yaml", "-m", "nosuch"], 2),
                  (["design", "tank.yaml", "-o", "poles=[-5.0, -6.0]"], 2), (["design", "tank.yaml", "--out", "mine"], 2)]


def test_faq_messages_are_real_output(tmp_path, monkeypatch):
    """Every output line docs/faq.rst shows ("real output for a broken copy of the tutorial's tank.yaml") is
    printed by the command for that copy, with the exit code the FAQ states; ``...`` elides text."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    monkeypatch.chdir(tmp_path)
    tank = _tutorial_spec()
    (tmp_path / "tank.yaml").write_text(tank)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine\n")
    runs = [(args, code) for args, code in FAQ_TANK_CASES]
    for name, ((old, new), args, code) in FAQ_CASES.items():
        text = tank.replace(old, new, 1)
        if name == "unstable.yaml":
            text = text.replace("design: {method: fdf, options: {poles: [-5.0]}}", "design: {method: fdf}")
        assert text != tank, name
        (tmp_path / name).write_text(text)
        runs.append(([args[0], name, *args[1:]], code))
    printed = []
    for args, code in runs:
        res = CliRunner().invoke(main, args)
        assert res.exit_code == code, (args, res.output)
        printed += [" ".join(line.split()) for line in res.output.splitlines()]
    faq = (ROOT / "docs" / "faq.rst").read_text(encoding="utf-8")
    shown = [" ".join(line.split()) for block in _literal_blocks(faq) for line in block
             if not line.lstrip().startswith("$") and line.strip() != "..."]
    assert len(shown) >= 10
    for line in shown:
        pieces = [p.strip() for p in line.split("...") if p.strip()]
        assert any(all(p in out for p in pieces) and out.index(pieces[0]) <= out.index(pieces[-1])
                   for out in printed), line


@pytest.mark.parametrize("command", ["validate", "check", "export"])
def test_tutorial_outputs_are_real(tmp_path, monkeypatch, command):
    """The tutorial's ``fdi validate``, ``fdi check`` and ``fdi export`` of tank.yaml print what it shows (its design
    outputs were produced the same way; they take a Monte Carlo run each and are not repeated here)."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank.yaml").write_text(_tutorial_spec())
    blocks = _literal_blocks((ROOT / "docs" / "tutorial.rst").read_text(encoding="utf-8"))
    shown = next(b for b in blocks if b[0] == f"$ fdi {command} tank.yaml")[1:]
    res = CliRunner().invoke(main, [command, "tank.yaml"])
    assert res.exit_code == 0, res.output
    assert [line.rstrip() for line in res.output.splitlines() if line.strip()] == shown


def test_the_method_guide_states_the_default_selection_as_the_pipeline_ranks():
    """A spec without a method is designed by the objective-driven selection: the guide gives its runs and its
    ranking in the pipeline's own words (fdi_cli.pipeline.SELECTION_RULE, SELECTION_RUNS)."""
    from fdi_cli.pipeline import SELECTION_RULE, SELECTION_RUNS

    text = " ".join((ROOT / "docs" / "methods.rst").read_text(encoding="utf-8").split())
    assert f"ranked by: {SELECTION_RULE}" in text and f"threshold rule and {SELECTION_RUNS} runs" in text


def test_the_contract_names_every_requirement_item():
    """Each kind of requirement item the pipeline writes (``"what": "…"``) is named in the JSON contract."""
    import re

    source = (ROOT / "fdi_cli" / "pipeline.py").read_text(encoding="utf-8")
    kinds = set(re.findall(r'"what": f?"([a-z_]+(?:\[sampled plants\])?)', source))
    assert {"far", "fdr", "delay", "simulation", "detectable"} <= kinds
    contract = " ".join((ROOT / "docs" / "contract.rst").read_text(encoding="utf-8").split())
    for kind in kinds:
        assert f"``{kind}``" in contract or f"``{kind}[" in contract, kind


@pytest.mark.slow
def test_tutorial_batch_output_is_real(tmp_path, monkeypatch):
    """The tutorial's ``fdi batch`` block (the tuned tank.yaml: 10 s window, the small offset added, beside the
    bundled dc_motor.yaml) is what the command prints, the time column aside."""
    import re
    import shutil

    from click.testing import CliRunner

    from fdi_cli.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "ci").mkdir()
    tank = _tutorial_spec().replace("window: 2.0", "window: 10.0")
    offset = "    - {name: offset, fault: sensor, shape: step, start: 10.0, magnitude: 0.5}\n"
    assert offset in tank
    tank = tank.replace(offset, offset + offset.replace("name: offset", "name: small_offset")
                        .replace("magnitude: 0.5", "magnitude: 0.03"))
    (tmp_path / "ci" / "tank.yaml").write_text(tank)
    shutil.copy(ROOT / "specs" / "benchmarks" / "dc_motor.yaml", tmp_path / "ci")
    command = "$ fdi batch ci --jobs 2 --runs 50 --out ci-reports --junit ci-reports/junit.xml"
    blocks = _literal_blocks((ROOT / "docs" / "tutorial.rst").read_text(encoding="utf-8"))
    shown = next(b for b in blocks if b[0] == command)[1:]
    res = CliRunner().invoke(main, command.split()[2:])
    assert res.exit_code == 0, res.output

    def untimed(lines):
        return [re.sub(r"\s+[0-9.]+s$", "", line.rstrip()) for line in lines if line.strip()]

    assert untimed(res.output.splitlines()) == untimed(shown)
