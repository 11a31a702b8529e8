"""Every malformed spec in tests/malformed/ is rejected cleanly (DESIGN §4-§5).

Each corpus file has exactly one defect and a header that states it:

    # defect: <what is wrong>
    # path: <the YAML path the error message must name, e.g. plant.A or faults[0].input; <root> for the file>
    # line: <1-based line the message must name, or "any">

The contract for ``fdi validate FILE`` and ``fdi design FILE --out DIR`` (run as subprocesses):
exit code 2, a short message on stderr (a line or so, no traceback) of the form
``<file>:<line>: <yaml.path>: <what was expected>`` that names the expected path, and no report folder.
A directory instead of a file is a usage error with exit code 2 as well.

Every corpus file goes through the command line in-process (click's test runner, a fresh working directory
each); a sample of files and the directory case also run as subprocesses of ``python -m fdi_cli`` (concurrently, in
a thread pool), where the exit code, stderr and the working directory are the real ones. Both are checked by the
same contract. ``test_loader_names_the_path`` checks the corpus through ``load_spec``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "malformed"
FILES = sorted(CORPUS.glob("*.yaml"))
TIMEOUT = 120


def header(path: Path) -> dict:
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        key, sep, value = line[1:].partition(":")
        if sep and key.strip() in ("defect", "path", "line"):
            out[key.strip()] = value.strip()
    return out


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("FORCE_COLOR", None)
    env["NO_COLOR"] = "1"
    return env


def _run(args, cwd):
    try:
        return subprocess.run([sys.executable, "-m", "fdi_cli", *args], cwd=cwd, env=_env(), capture_output=True,
                              text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        return subprocess.CompletedProcess(exc.cmd, returncode=None, stdout=str(exc.stdout or ""),
                                           stderr=f"timed out after {TIMEOUT} s")


#: corpus files that also run as subprocesses: every quarter of the sorted corpus (the in-process run covers every
#: file through the same code; the subprocesses check the real exit code, stderr and working directory)
SUBPROCESS_SAMPLE = [f.stem for f in FILES[:: max(1, len(FILES) // 4)]]


def _run_in_process(args, cwd):
    """``fdi ARGS`` through click's test runner in ``cwd``, as a CompletedProcess (an escaped exception is a
    traceback on stderr)."""
    import traceback

    from click.testing import CliRunner

    from fdi_cli.cli import main

    old = os.getcwd()
    os.chdir(cwd)
    try:
        res = CliRunner().invoke(main, args, env={"NO_COLOR": "1"})
    finally:
        os.chdir(old)
    err = res.stderr
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        err += "Traceback (most recent call last):\n" + "".join(traceback.format_exception(res.exception))
    return subprocess.CompletedProcess(args, res.exit_code, res.stdout, err)


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    """{(stem, command, how): (CompletedProcess, out_dir, cwd)} for validate and design on every corpus file
    in-process, on :data:`SUBPROCESS_SAMPLE` as subprocesses, plus the directory case (both ways)."""
    base = tmp_path_factory.mktemp("malformed_cli")
    jobs = []
    cases = [(f.stem, str(f)) for f in FILES] + [("<directory>", str(CORPUS))]
    for stem, target in cases:
        for cmd in ("validate", "design"):
            for how in ("in-process", "subprocess"):
                if how == "subprocess" and stem not in (*SUBPROCESS_SAMPLE, "<directory>"):
                    continue
                cwd = base / f"{stem.strip('<>')}-{cmd}-{how}"
                cwd.mkdir()
                out = cwd / "out"
                args = ["validate", target] if cmd == "validate" else ["design", target, "--out", str(out)]
                jobs.append(((stem, cmd, how), args, cwd, out))
    results = {key: (_run_in_process(args, cwd), out, cwd) for key, args, cwd, out in jobs if key[2] == "in-process"}
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        futures = {key: (pool.submit(_run, args, cwd), out, cwd) for key, args, cwd, out in jobs
                   if key[2] == "subprocess"}
        results.update({key: (fut.result(), out, cwd) for key, (fut, out, cwd) in futures.items()})
    return results


def names_path(message: str, expected: str, file: str) -> bool:
    """The message has the form ``<file>[:<line>]: <path>: ...`` with ``path`` equal to ``expected`` or inside it.

    The file may be printed as given, or by its name only. Anchoring at the file keeps a prefix such as
    "fdi: error:" from matching the path ``fdi``."""
    text = message.replace(file, "<file>")
    text = text.replace(Path(file).name, "<file>") if "<file>" not in text else text
    pattern = r"<file>(?::\d+)?:\s*" + re.escape(expected) + r"(?:[.\[][^\s:]*)?:"
    return re.search(pattern, text) is not None


def test_corpus_is_large_and_annotated():
    assert len(FILES) >= 30
    for f in FILES:
        h = header(f)
        assert h.get("defect") and h.get("path") and h.get("line"), f"{f.name}: header needs defect, path, line"


@pytest.mark.parametrize("command", ["validate", "design"])
@pytest.mark.parametrize("spec_file", FILES, ids=[f.stem for f in FILES])
def test_cli_rejects_malformed_spec(cli_results, spec_file, command):
    for how in ("in-process", "subprocess"):
        if (spec_file.stem, command, how) in cli_results:
            _check_rejection(cli_results[(spec_file.stem, command, how)], spec_file, f"{command} ({how})")


def _check_rejection(result, spec_file, command):
    h = header(spec_file)
    proc, out, cwd = result
    where = f"{command} {spec_file.name} ({h['defect']})"
    assert proc.returncode == 2, f"{where}: exit code {proc.returncode}\nstderr: {proc.stderr}\nstdout: {proc.stdout}"
    err = proc.stderr.strip()
    assert err, f"{where}: nothing on stderr"
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, f"{where}: traceback\n{proc.stderr}"
    assert len(err.splitlines()) <= 3, f"{where}: expected a short message, got\n{err}"
    assert names_path(err, h["path"], str(spec_file)), f"{where}: message does not name {h['path']!r}:\n{err}"
    if h["line"] != "any":
        assert f":{h['line']}:" in err, f"{where}: message does not name line {h['line']}:\n{err}"
    assert not out.exists(), f"{where}: a report folder was created at {out}"
    assert not any(cwd.iterdir()), f"{where}: files were written: {sorted(p.name for p in cwd.iterdir())}"


@pytest.mark.parametrize("command", ["validate", "design"])
@pytest.mark.parametrize("how", ["in-process", "subprocess"])
def test_cli_rejects_a_directory(cli_results, command, how):
    proc, out, cwd = cli_results[("<directory>", command, how)]
    assert proc.returncode == 2, f"{command} <directory> ({how}): exit code {proc.returncode}\n{proc.stderr}"
    assert proc.stderr.strip() and "Traceback" not in proc.stderr
    assert not out.exists() and not any(cwd.iterdir())


@pytest.mark.parametrize("spec_file", FILES, ids=[f.stem for f in FILES])
def test_loader_names_the_path(spec_file):
    from fdi_cli.errors import SpecError
    from fdi_cli.spec import load_spec

    h = header(spec_file)
    with pytest.raises(SpecError) as info:
        load_spec(spec_file)
    exc = info.value
    want = "" if h["path"] == "<root>" else h["path"]
    inside = bool(want) and exc.path.startswith((want + ".", want + "["))
    assert exc.path == want or inside, \
        f"{spec_file.name} ({h['defect']}): error path {exc.path!r}, expected {h['path']!r}: {exc}"
    if h["line"] != "any":
        assert exc.line == int(h["line"]), f"{spec_file.name}: line {exc.line}, expected {h['line']}"
