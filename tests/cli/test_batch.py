"""``fdi batch`` isolates specs: a worker that dies or runs past ``--timeout`` fails its own spec only
(exit 3 in its row), every other spec's result and report are intact."""

from __future__ import annotations

import json
import os
import time

import pytest
from click.testing import CliRunner
from conftest import dump_spec, small_spec

import fdi_cli.batch
from fdi_cli.cli import main

pytestmark = pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(),
                                reason="the injected faults reach the workers through fork")


def test_a_crashed_and_a_hung_worker_fail_only_their_own_specs(tmp_path, monkeypatch):
    d = tmp_path / "specs"
    d.mkdir()
    for name in ("crash", "good", "hang"):
        dump_spec(small_spec(name), d / f"{name}.yaml")
    real = fdi_cli.batch.run_one

    def faulty(path, folder, runs, note=None):
        if path.endswith("crash.yaml"):
            os._exit(7)  # as a segfault or the OOM killer would: no row, no exception
        if path.endswith("hang.yaml"):
            time.sleep(600)
        return real(path, folder, runs, note)

    monkeypatch.setattr(fdi_cli.batch, "run_one", faulty)
    t0 = time.perf_counter()
    res = CliRunner().invoke(main, ["batch", str(d), "--jobs", "2", "--timeout", "10", "--runs", "10",
                                    "--out", str(tmp_path / "reports"), "--json"])
    assert time.perf_counter() - t0 < 60
    assert res.exit_code == 3, res.output
    rows = {r["file"].rsplit("/", 1)[-1]: r for r in json.loads(res.stdout)}
    assert rows["good.yaml"]["exit_code"] == 0 and rows["good.yaml"]["error"] is None
    assert rows["crash.yaml"]["exit_code"] == 3 and "exit status 7" in rows["crash.yaml"]["error"]
    assert rows["hang.yaml"]["exit_code"] == 3 and "timed out after 10 s" in rows["hang.yaml"]["error"]
    assert [r["file"].rsplit("/", 1)[-1] for r in json.loads(res.stdout)] == ["crash.yaml", "good.yaml", "hang.yaml"]
    assert (tmp_path / "reports" / "good" / "result.json").exists()
    assert not (tmp_path / "reports" / "crash").exists() and not (tmp_path / "reports" / "hang").exists()
