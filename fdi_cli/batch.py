"""``fdi batch``: many specs, one process per spec (a crash or time-out fails that spec only), a summary
table, JUnit XML and the CI exit code."""

from __future__ import annotations

import time
from pathlib import Path

from fdi_cli.errors import EXIT_NUMERICS, EXIT_OK, EXIT_REQUIREMENT, EXIT_SPEC, FdiError, SpecError


def collect_specs(paths) -> list[str]:
    files = []
    for p in paths:
        q = Path(p)
        if q.is_dir():
            found = sorted(str(f) for f in q.glob("*.yaml")) + sorted(str(f) for f in q.glob("*.yml"))
            if not found:
                raise SpecError("", "no *.yaml specs in this directory", file=str(p))
            files.extend(found)
        else:
            files.append(str(p))
    return files


def report_folders(files, out_root: Path) -> list[tuple[Path, str | None]]:
    """One report folder per spec file: ``out_root/<spec name>``, or, when several specs of the batch
    share a name, ``<name>-2``, ``<name>-3``, … in file order, with a note saying so (no report is
    written over another of the same batch). A spec that does not load keeps its file stem."""
    from fdi_cli.spec import load_spec

    names = []
    for f in files:
        try:
            names.append(load_spec(f).name)
        except FdiError:
            names.append(Path(f).stem)
    taken: dict[str, str] = {}
    out = []
    for f, name in zip(files, names):
        folder, k = name, 1
        while folder in taken:
            k += 1
            folder = f"{name}-{k}"
        note = None if k == 1 else f"spec name {name!r} also used by {taken[name]}: report written to {folder}/"
        taken[folder] = f
        out.append((Path(out_root) / folder, note))
    return out


def _row(path: str, note: str | None = None) -> dict:
    """A summary row before the spec has run: nothing known yet, exit code 0."""
    return {"file": path, "spec": Path(path).stem, "method": None, "threshold": None, "far": None,
            "fdr_min": None, "requirements_met": None, "requirements_declared": None, "detected": None,
            "exit_code": EXIT_OK, "error": None, "note": note}


def run_one(path: str, folder: str, runs: int | None, note: str | None = None) -> dict:
    """Design one spec and write its report into ``folder``; never raises (errors become a row)."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.folder import check_out_folder
    from fdi_cli.report.writer import write_report
    from fdi_cli.simulate.montecarlo import DETECTED
    from fdi_cli.spec import load_spec

    t0 = time.perf_counter()
    row = _row(path, note)
    try:
        s = load_spec(path)
        row["spec"] = s.name
        check_out_folder(folder)
        out = run_design(s, runs=runs)
        res = write_report(out, Path(folder))
        row["method"] = res["design"]["method"]
        row["qualified"] = res.get("requirements_qualified") or []
        if res["threshold"]:
            row["threshold"] = res["threshold"]["value"]
            row["at_rounding_level"] = res["threshold"]["at_rounding_level"]
        if res["assessment"]:
            row["far"] = res["assessment"]["far"]
            row["fdr_min"] = min(res["assessment"]["fdr"].values(), default=None)
            verdicts = res["assessment"]["verdict"].values()
            row["detected"] = f"{sum(v['verdict'] == DETECTED for v in verdicts)}/{len(verdicts)}"
        row["requirements_met"] = res["requirements_met"]
        row["requirements_declared"] = res["requirements_declared"]
        row["failed"] = [i["what"] for i in res["requirements"] if not i["met"]]
        row["exit_code"] = EXIT_OK if res["requirements_met"] else EXIT_REQUIREMENT
        row["report"] = res["report"].get("html")
    except FdiError as exc:
        row["exit_code"], row["error"] = exc.exit_code, str(exc)
    except Exception as exc:  # boundary: a bug must not take the whole batch down (reported as exit 3)
        row["exit_code"], row["error"] = EXIT_NUMERICS, f"internal error: {exc.__class__.__name__}: {exc}"
    row["seconds"] = round(time.perf_counter() - t0, 3)
    return row


def _failed_row(path: str, why: str, seconds: float) -> dict:
    return {**_row(path), "exit_code": EXIT_NUMERICS, "error": why, "seconds": round(seconds, 3)}


def _child(conn, path: str, folder: str, runs: int | None, note: str | None) -> None:
    try:
        conn.send(run_one(path, folder, runs, note))
    finally:
        conn.close()


def _isolated(tasks, jobs: int, timeout: float | None, progress) -> list[dict]:
    """Each spec in its own process, at most ``jobs`` at a time: a worker that dies (a crash, the
    out-of-memory killer) or exceeds ``timeout`` seconds becomes that spec's failed row (exit 3);
    the other specs' results are unaffected."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    rows: list[dict | None] = [None] * len(tasks)
    pending = list(range(len(tasks)))
    running = {}  # receiving end of the pipe → (task index, process, start time)

    def finish(i, row):
        rows[i] = row
        if progress:
            progress(row)

    while pending or running:
        while pending and len(running) < jobs:
            i = pending.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(send, *tasks[i]), daemon=True)
            proc.start()
            send.close()
            running[recv] = (i, proc, time.perf_counter())
        for conn in wait(list(running), timeout=0.2):
            i, proc, t0 = running.pop(conn)
            try:
                row = conn.recv()
            except EOFError:
                proc.join()
                code = proc.exitcode
                why = f"signal {-code}" if code is not None and code < 0 else f"exit status {code}"
                row = _failed_row(tasks[i][0], f"the worker process died ({why}) while designing this spec; "
                                               "the other specs are unaffected", time.perf_counter() - t0)
            conn.close()
            proc.join()
            finish(i, row)
        if timeout is not None:
            for conn, (i, proc, t0) in list(running.items()):
                if time.perf_counter() - t0 > timeout:
                    proc.kill()
                    proc.join()
                    conn.close()
                    del running[conn]
                    finish(i, _failed_row(tasks[i][0], f"timed out after {timeout:g} s (--timeout)",
                                          time.perf_counter() - t0))
    return rows


def _dask_spec(task, timeout: float | None, started: str) -> dict:
    """One spec as a Dask task: in the worker, or with a ``timeout`` in a child process of the worker (the
    time limit and a crash then fail that spec only, as :func:`_isolated`). It first creates the file ``started``,
    so that a lost worker's queued tasks can be told from the one it was running."""
    Path(started).touch()
    return run_one(*task) if timeout is None else _isolated([task], 1, timeout, None)[0]


def _on_dask(tasks, executor, timeout: float | None, progress) -> list[dict]:
    """Each spec a task on the Dask cluster of ``executor``; a spec whose worker is lost while running it (killed,
    out of memory; Dask does not retry it on a LocalCluster, :class:`~fdi_cli.executor.DaskExecutor`) becomes its
    failed row (exit 3); a spec the lost worker had not started yet is submitted again, and the other specs'
    results are kept."""
    import tempfile
    from concurrent.futures import CancelledError

    from dask.distributed import KilledWorker, as_completed

    t0 = time.perf_counter()
    rows: list[dict | None] = [None] * len(tasks)
    with tempfile.TemporaryDirectory(prefix="fdi-batch-") as marks:
        def submit(i):
            return executor.submit(_dask_spec, tasks[i], timeout, str(Path(marks) / str(i)), exclusive=True)

        futures = {submit(i): i for i in range(len(tasks))}
        retried = set()  # a spec is submitted again once at most (a remote worker's marker is not seen here)
        pending = as_completed(list(futures))
        for fut in pending:
            i = futures[fut]
            try:
                row = fut.result()
            except (KilledWorker, CancelledError, OSError) as exc:
                if not (Path(marks) / str(i)).exists() and i not in retried:  # queued on the lost worker
                    retried.add(i)
                    again = submit(i)
                    futures[again] = i
                    pending.add(again)
                    continue
                row = _failed_row(tasks[i][0], f"the Dask worker running this spec was lost "
                                               f"({exc.__class__.__name__}); the other specs are unaffected",
                                  time.perf_counter() - t0)
            rows[i] = row
            if progress:
                progress(row)
    return rows


def run_batch(files, jobs=1, out_root=Path("reports"), runs=None, progress=None, timeout=None,
              executor=None) -> list[dict]:
    """Design every spec of ``files``; rows in file order. With a Dask ``executor``
    (:mod:`fdi_cli.executor`) each spec is a task on its cluster; with ``jobs`` > 1 or a ``timeout`` (seconds
    per spec), each spec runs in its own process (a crash or time-out fails that spec only); otherwise
    in this process, one after the other. Never raises for a spec's failure."""
    tasks = [(f, str(folder), runs, note) for f, (folder, note) in zip(files, report_folders(files, Path(out_root)))]
    if executor is not None and executor.distributed:
        return _on_dask(tasks, executor, timeout, progress)
    if jobs == 1 and timeout is None:
        rows = []
        for task in tasks:
            rows.append(run_one(*task))
            if progress:
                progress(rows[-1])
        return rows
    return _isolated(tasks, jobs, timeout, progress)


def summary_table(rows) -> str:
    def f(x, d=4):
        return "–" if x is None else (f"{x:.{d}g}" if isinstance(x, float) else str(x))

    head = (f"{'spec':<20} {'method':<8} {'threshold':>11} {'FAR':>7} {'min FDR':>8} {'detected':>8} {'req.':>5} "
            f"{'exit':>4} {'time':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['spec']:<20} {f(r['method']):<8} {f(r['threshold']):>11} {f(r['far']):>7} "
                     f"{f(r['fdr_min']):>8} {f(r.get('detected')):>8} {_requirement_cell(r):>5} {r['exit_code']:>4} "
                     f"{r['seconds']:>6.1f}s")
        if r.get("note"):
            lines.append(f"    note: {r['note']}")
        if r["error"]:
            lines.append(f"    error: {r['error']}")
        for w in r.get("failed") or []:
            lines.append(f"    requirement not met: {w}")
        if r.get("at_rounding_level"):
            lines.append("    threshold at rounding level: FAR and detections rest on an exact simulation of the model")
        for q in r.get("qualified") or []:
            lines.append(f"    met, but {q}")
    ok = sum(1 for r in rows if r["exit_code"] == 0)
    lines.append(f"{ok} passed, {len(rows) - ok} failed")
    return "\n".join(lines)


def _requirement_cell(row) -> str:
    """"ok" only for declared requirements that are all met ("ok*" when that is qualified: a threshold at
    rounding level, a FAR checked on the nominal plant only; the lines below the row say how); "none" when the
    spec declares none (and nothing implicit failed); "FAIL" when any failed; "–" when the spec did not run."""
    if row["requirements_met"] is None:
        return "–"
    if not row["requirements_met"]:
        return "FAIL"
    if not row.get("requirements_declared"):
        return "none"
    return "ok*" if row.get("qualified") or row.get("at_rounding_level") else "ok"


def write_junit(rows, path: Path) -> None:
    from xml.sax.saxutils import escape, quoteattr

    fails = sum(1 for r in rows if r["exit_code"] == EXIT_REQUIREMENT)
    errors = sum(1 for r in rows if r["exit_code"] not in (EXIT_OK, EXIT_REQUIREMENT))
    total = sum(r["seconds"] for r in rows)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuite name="fdi batch" tests="{len(rows)}" failures="{fails}" errors="{errors}" time="{total:.3f}">']
    for r in rows:
        out.append(f'  <testcase classname="fdi.batch" name={quoteattr(r["spec"])} time="{r["seconds"]:.3f}">')
        if r["exit_code"] == EXIT_REQUIREMENT:
            msg = "; ".join(r.get("failed") or ["requirement not met"])
            out.append(f"    <failure message={quoteattr(msg)}>{escape(msg)}</failure>")
        elif r["exit_code"] != EXIT_OK:
            kind = "invalid spec" if r["exit_code"] == EXIT_SPEC else "numerics"
            out.append(f"    <error type={quoteattr(kind)} message={quoteattr(r['error'] or '')}>"
                       f"{escape(r['error'] or '')}</error>")
        out.append("  </testcase>")
    out.append("</testsuite>")
    Path(path).write_text("\n".join(out) + "\n")
