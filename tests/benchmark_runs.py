"""Designs of the bundled benchmarks shared between test modules: each is run once per pytest worker
(``functools.cache``) and read by every test that only reads it. Tests sharing one are marked
:func:`shared` so that ``--dist loadgroup`` (``make test``) runs them on one worker.

Callers get fresh copies of the JSON (parsed again per call), so no test sees another's edits.
"""

from __future__ import annotations

import atexit
import functools
import json
import shutil
import tempfile
from pathlib import Path

import pytest
from budget import SLOW

#: the Monte Carlo runs of the shared designs: 60 at the full budget, never below 20 (30 for ``make test``)
RUNS = max(20, int(60 * SLOW))


def shared(name: str):
    """The xdist group of the tests that read the shared design of benchmark ``name``."""
    return pytest.mark.xdist_group(f"benchmark-{name}")


@functools.cache
def _folder() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="fdi-shared-designs-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


@functools.cache
def cli_design(name: str):
    """``fdi design NAME --json --runs RUNS --out FOLDER`` in process: (click result, report folder); the
    report folder is shared: read it, do not change it."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    out = _folder() / f"cli-{name}"
    return CliRunner().invoke(main, ["design", name, "--json", "--runs", str(RUNS), "--out", str(out)]), out


@functools.cache
def _pipeline(name: str):
    from fdi_cli.jsontext import dumps
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json
    from fdi_cli.report.writer import write_report
    from fdi_cli.spec import load_spec

    spec = load_spec(name)
    out = run_design(spec, runs=RUNS)
    folder = _folder() / f"pipeline-{name}"
    return spec, out, dumps(finite_json(write_report(out, folder)), allow_nan=False), folder


def pipeline_design(name: str):
    """``run_design(load_spec(NAME), runs=RUNS)`` and its report (``write_report``), independent of
    :func:`cli_design`: (spec, outcome, result.json as a dict, report folder). The spec and the outcome are
    shared: read them, do not change them."""
    spec, out, text, folder = _pipeline(name)
    return spec, out, json.loads(text), folder
