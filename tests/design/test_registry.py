"""The design-method registry: book order, families, kebab-case names with former names as aliases,
and ``fdi methods`` (one line per method, the full entry of one, "did you mean" for unknown names)."""

from __future__ import annotations

import json
import re

import pytest
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.design.registry import FAMILIES, all_methods, get_method, section_number, unknown_method_message
from fdi_cli.errors import SpecError

OLD_NAMES = {"h2_observer": "h2-observer", "hinf_fi": "hinf-fi", "hinf_to_hminus": "hinf-to-hminus",
             "hinf_to_hminus_lmi": "hinf-to-hminus-lmi", "h2_to_hminus": "h2-to-hminus", "h2_to_h2": "h2-to-h2",
             "parity_opt": "parity-opt", "parity_order_select": "parity-order-select",
             "ud_approx_parity": "ud-approx-parity", "ud_approx_matrix": "ud-approx-matrix",
             "unified_general": "unified-general"}


def test_fifty_one_methods_in_book_order_with_chapter_and_family():
    ms = all_methods()
    assert len(ms) == 51
    keys = [(m.chapter, m.section_number) for m in ms]
    assert keys == sorted(keys)
    chapters = {f.name: f.chapter for f in FAMILIES}
    for m in ms:
        assert chapters[m.family] == m.chapter == m.section_number[0], m.name
        assert m.design.__module__.startswith(f"fdi_cli.design.{m.family}."), m.name


def test_sections_compare_numerically():
    assert section_number("Ding 2008, Sec. 7.9.1, Thm 7.10") == (7, 9, 1)
    assert section_number("Ding 2008, Sec. 7.10, Thms 7.15–7.18") > section_number("Ding 2008, Sec. 7.9.5")
    assert section_number("Ding 2008, Ch. 12 (Sec. 12.1–12.4)") == (12, 1)
    assert section_number("Ding 2008, Secs. 14.3–14.4") == (14, 3)


def test_names_are_kebab_case_and_old_names_are_aliases():
    for m in all_methods():
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", m.name), m.name
    for old, new in OLD_NAMES.items():
        m = get_method(old)
        assert m.name == new and m.aliases == (old,)
    assert sum(len(m.aliases) for m in all_methods()) == len(OLD_NAMES)


def test_unknown_method_suggests_the_nearest_names():
    assert "did you mean 'parity-opt'" in unknown_method_message("parity-opz")
    assert "did you mean" not in unknown_method_message("zzzz")
    with pytest.raises(KeyError):
        get_method("parity-opz")


def test_spec_with_an_old_name_loads_and_an_unknown_one_suggests(tmp_path):
    from fdi_cli.spec import load_spec

    base = "fdi: 1\nname: t\nplant: {domain: continuous, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}\n" \
           "faults:\n  - {name: s, kind: sensor, output: y1}\n"
    ok = tmp_path / "ok.yaml"
    ok.write_text(base + "design: {method: unified_general}\n")
    assert load_spec(str(ok)).designs[0].method == "unified_general"
    bad = tmp_path / "bad.yaml"
    bad.write_text(base + "design: {method: unified-generl}\n")
    with pytest.raises(SpecError, match="did you mean 'unified-general'"):
        load_spec(str(bad))


def test_fdi_methods_one_line_per_method_grouped_by_chapter():
    out = CliRunner().invoke(main, ["methods"])
    assert out.exit_code == 0, out.output
    lines = out.output.splitlines()
    heads = [ln for ln in lines if ln.startswith("Ch. ")]
    assert [int(h.split()[1]) for h in heads] == [5, 6, 7, 8, 12, 13, 14]
    rows = [ln for ln in lines if ln.startswith("  ")]
    assert [r.split()[0] for r in rows] == [m.name for m in all_methods()]
    assert all(len(r) <= 110 for r in rows)


def test_fdi_methods_name_prints_the_full_entry_with_aliases():
    out = CliRunner().invoke(main, ["methods", "h2_to_h2"])
    assert out.exit_code == 0, out.output
    assert out.output.startswith("h2-to-h2  (also: h2_to_h2)")
    assert "applies when:" in out.output and "option gamma:" in out.output


def test_fdi_methods_unknown_name_exits_2_with_a_suggestion():
    out = CliRunner().invoke(main, ["methods", "h2toh2"])
    assert out.exit_code == 2
    assert "did you mean 'h2-to-h2'" in out.output


def test_fdi_methods_json_keeps_the_full_list():
    out = CliRunner().invoke(main, ["methods", "--json"])
    rows = json.loads(out.output)
    assert len(rows) == 51
    assert {"name", "chapter", "family", "section", "summary", "conditions", "options", "aliases"} <= set(rows[0])
    assert next(r for r in rows if r["name"] == "parity-opt")["aliases"] == ["parity_opt"]
