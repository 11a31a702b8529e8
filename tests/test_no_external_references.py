"""What fdi ships to users refers to the book (Ding 2008, by section) and to files in this repository only:
no pointers to working notes outside it (design notes, chapter digests, the book's source text, draft
benchmark files). Checked: README.md, the docs/ sources, every bundled spec, ``fdi methods`` and a
generated report (report.md, result.json).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner
from package_scan import package_lines

from fdi_cli.cli import main

ROOT = Path(__file__).resolve().parents[1]

EXTERNAL = re.compile(r"(?i:\.\./shared|shared/reference|\bdigests?\b|\bseed lines?\b|\bseed/0|benchmark-drafts"
                      r"|\bthe draft\b)|DESIGN\.md|DESIGN §|\[FIX\]|\[RECON\]|\[not in book\]"
                      r"|\[(?:U|L|K|PS|AP|H|F|P)\d+\]")
# lines in modules that other branches own (pipeline, spec loading, report): they are cleaned there. The list
# may only shrink; any other line of the package that points outside the repository fails the test below.


def external_references(text: str) -> list[str]:
    """Each line of ``text`` that points outside the repository."""
    return [line.strip() for line in text.splitlines() if EXTERNAL.search(line)]


def _files() -> list[Path]:
    files = [ROOT / "README.md"]
    files += sorted(p for p in (ROOT / "docs").rglob("*") if p.suffix in (".rst", ".py")
                    and "_build" not in p.parts)
    files += sorted((ROOT / "specs").rglob("*.yaml")) + sorted((ROOT / "fdi_cli" / "benchmarks").glob("*.yaml"))
    return list(dict.fromkeys(p.resolve() for p in files))  # fdi_cli/benchmarks links to specs/benchmarks


def test_the_pattern_finds_what_it_must_and_nothing_else():
    for bad in ("See `../shared/DESIGN.md` §4", "robust designs tend to large ‖L‖ (digest §1.7)",
                "Example 11.1 (seed lines 11528-11550)", "from ../shared/reference/benchmark-drafts/ehsa.yaml",
                "(regularised, Ch. 7 digest [U5])", "(8.101) [FIX] corrected", "the draft's surrogate",
                "ΔA_o factorisation [RECON]", "formulation (b), [not in book]", "Ch. 7 digest [L3]", "[PS6]"):
        assert external_references(bad), bad
    for good in ("option seed: seed of the parity-vector combinations", "design: {method: fdf}", "seed: 1",
                 "Ding 2008, Sec. 3.7.3", "Measured with seeds 1 and 2", "drafting", "A[F1, F2]", "x[k + 1]",
                 "corrected: Q = D_r D (the book prints Q = −D_r D)"):
        assert not external_references(good), good


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(ROOT.resolve())))
def test_shipped_text_has_no_external_reference(path):
    assert external_references(path.read_text(encoding="utf-8")) == []


def test_files_checked_include_docs_and_specs():
    names = {p.name for p in _files()}
    assert {"README.md", "index.rst", "three_tank.yaml", "dc_motor.yaml"} <= names


def test_generated_report_has_no_external_reference(tmp_path):
    out = tmp_path / "report"
    res = CliRunner().invoke(main, ["design", "dc_motor", "--runs", "10", "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("report.md", "result.json"):
        assert external_references((out / name).read_text(encoding="utf-8")) == [], name


def test_method_texts_have_no_external_reference():
    res = CliRunner().invoke(main, ["methods", "--json"])
    assert res.exit_code == 0, res.output
    found = [f"{m['name']}: {line}" for m in json.loads(res.output)
             for line in external_references(json.dumps(m, ensure_ascii=False))]
    assert found == []


def test_package_sources_have_no_external_reference():
    """Every .py file of the package — messages, notes, option docs, docstrings and comments alike — cites the
    book (section, equation, algorithm) and states corrections in words, never working notes."""
    found = [f"{rel}:{i}: {line.strip()}" for rel, i, line in package_lines()
             if EXTERNAL.search(line)]
    assert found == []
