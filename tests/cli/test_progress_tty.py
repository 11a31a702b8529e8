"""Progress bars of the command line: on stderr when it is a terminal (a pseudo-terminal here), never with
--json and never when stderr is a pipe."""

import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import small_spec

ROOT = Path(__file__).resolve().parents[2]
BAR = "Monte Carlo (30 runs): fault scenarios ["


def _run(args, tty: bool, cwd) -> tuple[int, str, str]:
    """Run ``fdi ARGS`` with stderr on a pseudo-terminal (``tty``) or a pipe; (exit code, stdout, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="200")  # the bars are cut to the terminal width
    if not tty:
        p = subprocess.run([sys.executable, "-m", "fdi_cli", *args], cwd=cwd, env=env, capture_output=True,
                           text=True, timeout=600)
        return p.returncode, p.stdout, p.stderr
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "fdi_cli", *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                         stderr=slave, text=True)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    out = p.stdout.read()
    p.wait(timeout=600)
    os.close(master)
    return p.returncode, out, b"".join(chunks).decode("utf-8", "replace")


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    import yaml

    path = tmp_path_factory.mktemp("progress") / "small.yaml"
    spec = small_spec("small")
    spec["simulation"]["scenarios"].append({**spec["simulation"]["scenarios"][0], "name": "s2", "start": 6.0})
    path.write_text(yaml.safe_dump(spec))
    return path


def test_design_on_a_terminal_shows_progress(spec_file, tmp_path):
    code, out, err = _run(["design", str(spec_file), "--out", str(tmp_path / "r")], True, tmp_path)
    assert code == 0, err
    assert "fdi: structural check ..." in err and BAR in err and "2/2" in err
    assert BAR not in out


def test_no_progress_with_json_or_without_a_terminal(spec_file, tmp_path):
    code, out, err = _run(["design", str(spec_file), "--out", str(tmp_path / "j"), "--json"], True, tmp_path)
    assert code == 0 and err == "", err
    code, _, err = _run(["design", str(spec_file), "--out", str(tmp_path / "p")], False, tmp_path)
    assert code == 0 and "Monte Carlo" not in err and "\x1b[K" not in err


def test_batch_on_a_terminal_counts_specs(spec_file, tmp_path):
    code, out, err = _run(["batch", str(spec_file), "--out", str(tmp_path / "b")], True, tmp_path)
    assert code == 0, err
    assert "batch: specs done [" in err and "1/1" in err and "small: exit 0" in err
    assert " › Monte Carlo (30 runs): fault scenarios [" in err  # the spec's bars on the batch's line
