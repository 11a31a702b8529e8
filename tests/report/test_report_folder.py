"""The user's files are safe from fdi's outputs: ``--out`` replaces only fdi reports, batch reports do
not overwrite each other, ``monitor`` does not write over its data, killed runs' temporary folders are
cleaned (fdi_cli.report.folder)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner
from conftest import dump_spec, small_spec

from fdi_cli.cli import main
from fdi_cli.report.folder import MARKER, remove_stale


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def snapshot(folder):
    """Every file under ``folder`` with its bytes and modification time."""
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def spec_file(tmp_path):
    return dump_spec(small_spec("tiny"), tmp_path / "tiny.yaml")


@pytest.fixture
def no_design(monkeypatch):
    """Fail the test if a design starts: the output path must be refused before any computation."""
    import fdi_cli.pipeline

    def refuse(*a, **k):
        raise AssertionError("the design ran before the output path was checked")

    monkeypatch.setattr(fdi_cli.pipeline, "run_design", refuse)


def test_out_on_a_folder_with_foreign_files_exits_2_and_touches_nothing(spec_file, tmp_path, no_design):
    out = tmp_path / "mine"
    (out / "sub").mkdir(parents=True)
    (out / "notes.txt").write_text("my notes")
    (out / "result.json").write_text('{"not": "fdi"}')
    (out / "sub" / "data.csv").write_text("1,2,3")
    before = snapshot(out)
    res = invoke("design", spec_file, "--out", out)
    assert res.exit_code == 2, res.output
    assert "notes.txt" in res.output and "did not write" in res.output and "Traceback" not in res.output
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "tiny.yaml"]  # no temporary folder left


def test_out_replaces_its_own_report_and_lists_its_files(spec_file, tmp_path):
    out = tmp_path / "rep"
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    marker = json.loads((out / MARKER).read_text())
    assert set(marker["files"]) == {p.name for p in out.iterdir()} - {MARKER}
    assert {"result.json", "report.md", "report.html"} <= set(marker["files"])
    (out / "report.md").write_text("stale")
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    assert (out / "report.md").read_text() != "stale"
    assert oct(out.stat().st_mode & 0o777) == oct(0o777 & ~_umask())  # not mkdtemp's private 0700


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_a_file_added_to_a_report_folder_is_not_deleted(spec_file, tmp_path):
    out = tmp_path / "rep"
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    (out / "my_analysis.py").write_text("print(1)")
    before = snapshot(out)
    res = invoke("design", spec_file, "--out", out, "--runs", 10)
    assert res.exit_code == 2 and "my_analysis.py" in res.output
    assert snapshot(out) == before


def test_a_report_of_an_earlier_version_without_marker_is_replaced(spec_file, tmp_path):
    out = tmp_path / "rep"
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    (out / MARKER).unlink()
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    assert (out / MARKER).exists()


def test_empty_folder_is_used(spec_file, tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert invoke("design", spec_file, "--out", out, "--runs", 10).exit_code == 0
    assert (out / "result.json").exists()


@pytest.mark.parametrize("case", ["under_a_file", "is_a_file", "name_too_long"])
def test_bad_output_paths_are_refused_before_the_design(spec_file, tmp_path, no_design, case):
    (tmp_path / "afile").write_text("x")
    out = {"under_a_file": tmp_path / "afile" / "sub", "is_a_file": tmp_path / "afile",
           "name_too_long": tmp_path / ("n" * 300)}[case]
    res = invoke("design", spec_file, "--out", out)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and "internal error" not in res.output
    assert (tmp_path / "afile").read_text() == "x"


def test_long_spec_name_without_out_is_refused(tmp_path, no_design, monkeypatch):
    path = dump_spec(small_spec("s" * 300), tmp_path / "long.yaml")
    monkeypatch.chdir(tmp_path)
    res = invoke("design", path)
    assert res.exit_code == 2, res.output
    assert "bytes" in res.output and "Traceback" not in res.output


def test_batch_gives_specs_of_one_name_their_own_folders(tmp_path):
    d = tmp_path / "specs"
    d.mkdir()
    dump_spec(small_spec("same"), d / "a.yaml")
    dump_spec(small_spec("same", requirements={"far": 0.5}), d / "b.yaml")
    res = invoke("batch", d, "--out", tmp_path / "reports", "--runs", 10, "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["note"] for r in rows][0] is None and "same-2" in rows[1]["note"]
    a = json.loads((tmp_path / "reports" / "same" / "result.json").read_text())
    b = json.loads((tmp_path / "reports" / "same-2" / "result.json").read_text())
    assert a["requirements"] != b["requirements"]  # each report is its own spec's


def test_batch_refuses_a_foreign_folder_as_that_specs_error(tmp_path):
    d = tmp_path / "specs"
    d.mkdir()
    dump_spec(small_spec("one"), d / "one.yaml")
    (tmp_path / "reports" / "one").mkdir(parents=True)
    (tmp_path / "reports" / "one" / "keep.txt").write_text("k")
    res = invoke("batch", d, "--out", tmp_path / "reports", "--runs", 10, "--json")
    assert res.exit_code == 2
    assert "keep.txt" in json.loads(res.stdout)[0]["error"]
    assert (tmp_path / "reports" / "one" / "keep.txt").read_text() == "k"


def test_monitor_refuses_to_overwrite_its_data(spec_file, tmp_path, no_design):
    data = tmp_path / "run.csv"
    data.write_text("time,u1,y1\n0,0,0\n")
    for out in (data, tmp_path / "." / "run.csv"):
        res = invoke("monitor", spec_file, "--data", data, "--out", out)
        assert res.exit_code == 2, res.output
        assert "data file itself" in res.output
    assert data.read_text() == "time,u1,y1\n0,0,0\n"


def test_stale_temporary_folders_of_dead_runs_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = tmp_path / f".rep.tmp-{dead}-abcdefgh"
    live = tmp_path / f".rep.tmp-{os.getpid()}-abcdefgh"
    other = tmp_path / f".other.tmp-{dead}-abcdefgh"
    for p in (stale, live, other):
        p.mkdir()
    assert remove_stale(tmp_path / "rep") == [stale]
    assert not stale.exists() and live.exists() and other.exists()
