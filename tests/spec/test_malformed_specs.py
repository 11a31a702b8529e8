"""Every malformed spec in tests/malformed/ is rejected cleanly (DESIGN §4-§5).

Each corpus file has exactly one defect and a header that states it:

    # defect: <what is wrong>
    # path: <the YAML path the error message must name, e.g. plant.A or faults[0].input; <root> for the file>
    # line: <1-based line the message must name, or "any">

The contract for ``fdi validate FILE`` and ``fdi design FILE --out DIR`` (run as subprocesses):
exit code 2, a short message on stderr (a line or so, no traceback) of the form
``<file>:<line>: <yaml.path>: <what was expected>`` that names the expected path, and no report folder.
A directory instead of a file is a usage error with exit code 2 as well.

The subprocesses run concurrently (a thread pool) once per session, and the results are checked per
file. ``test_loader_names_the_path`` checks the same corpus in-process through ``load_spec``.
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


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    """{(stem, command): (CompletedProcess, out_dir, cwd)} for validate and design on every corpus file,
    plus the directory case."""
    base = tmp_path_factory.mktemp("malformed_cli")
    jobs = []
    for f in FILES:
        for cmd in ("validate", "design"):
            cwd = base / f"{f.stem}-{cmd}"
            cwd.mkdir()
            out = cwd / "out"
            args = ["validate", str(f)] if cmd == "validate" else ["design", str(f), "--out", str(out)]
            jobs.append(((f.stem, cmd), args, cwd, out))
    for cmd in ("validate", "design"):
        cwd = base / f"directory-{cmd}"
        cwd.mkdir()
        out = cwd / "out"
        args = ["validate", str(CORPUS)] if cmd == "validate" else ["design", str(CORPUS), "--out", str(out)]
        jobs.append((("<directory>", cmd), args, cwd, out))
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        futures = {key: (pool.submit(_run, args, cwd), out, cwd) for key, args, cwd, out in jobs}
        return {key: (fut.result(), out, cwd) for key, (fut, out, cwd) in futures.items()}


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
    h = header(spec_file)
    proc, out, cwd = cli_results[(spec_file.stem, command)]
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
def test_cli_rejects_a_directory(cli_results, command):
    proc, out, cwd = cli_results[("<directory>", command)]
    assert proc.returncode == 2, f"{command} <directory>: exit code {proc.returncode}\n{proc.stderr}"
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
