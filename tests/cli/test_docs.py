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


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    """Build the docs once (warnings are errors); page name → HTML text."""
    out = tmp_path_factory.mktemp("html")
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-E", "-b", "html", str(ROOT / "docs"), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "WARNING" not in res.stderr, res.stderr
    return {p.stem: p.read_text(encoding="utf-8") for p in out.glob("*.html")}


def test_docs_build_without_warnings(html):
    assert {"index", "tutorial", "spec", "methods", "cli", "contract", "faq"} <= set(html)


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
