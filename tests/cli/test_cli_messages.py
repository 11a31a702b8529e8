"""Command-line messages: usage errors with ``--json`` are JSON too; Python warnings carry no source paths."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
from click.testing import CliRunner

from fdi_cli.cli import _show_warning, main


@pytest.mark.parametrize("args", [["design", "three_tank", "--runs", "0", "--json"], ["design", "--json"],
                                  ["check", "--json", "--nonsense"], ["batch", "--json"]])
def test_usage_errors_with_json_print_json(args):
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2
    data = json.loads(res.stdout)
    assert data["exit_code"] == 2 and data["error"]
    assert "Traceback" not in res.output


def test_usage_errors_without_json_are_click_messages():
    res = CliRunner().invoke(main, ["design", "three_tank", "--runs", "0"])
    assert res.exit_code == 2 and "Invalid value for '--runs'" in res.output
    assert not res.stdout.lstrip().startswith("{")


def test_warnings_show_no_source_path(capsys):
    _show_warning(RuntimeWarning("overflow encountered in matmul"), RuntimeWarning, "/x/fdi_cli/numerics/y.py", 3)
    err = capsys.readouterr().err
    assert err == "fdi: warning: RuntimeWarning: overflow encountered in matmul\n"


def test_warning_hook_is_installed_by_the_command_line():
    code = ("import warnings\nfrom fdi_cli.cli import main\n"
            "try:\n    main(['methods', '--json'])\nexcept SystemExit:\n    pass\n"
            "warnings.warn('w1', RuntimeWarning)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "fdi: warning: RuntimeWarning: w1" in out.stderr and ".py" not in out.stderr


@pytest.mark.parametrize("value, says", [("-4,-5", "-o poles[0]: expected a pole"),
                                         ("[-4,-5]", "-o poles: expected n = 3 values, got 2")])
def test_option_errors_name_the_command_line(tmp_path, value, says):
    """An -o value is the user's command line, not a spec line: the message names -o, exit 2, nothing written."""
    res = CliRunner().invoke(main, ["design", "dc_motor", "-o", f"poles={value}", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.output
    assert f"fdi: error: {says}" in res.stderr and ".yaml" not in res.stderr
    assert not (tmp_path / "r").exists()


def test_an_option_conflicting_with_the_spec_names_both_sides(tmp_path):
    """-o L beside the spec's design.options.poles (L and poles exclude each other): the message starts at the
    command line and points to the spec line, not to the spec alone."""
    res = CliRunner().invoke(main, ["design", "dc_motor", "-o", "L=[[1.0], [2.0], [3.0]]", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.output
    assert "fdi: error: -o L: give only one of poles, L; got poles, L (-o adds to the spec's design.options, " in res.stderr
    assert re.search(r"dc_motor(\.yaml)?:\d+: remove the other key there\)", res.stderr), res.stderr
    assert not (tmp_path / "r").exists()
