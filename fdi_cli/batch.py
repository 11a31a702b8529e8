"""``fdi batch``: many specs, a process pool, a summary table, JUnit XML and the CI exit code."""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from fdi_cli.errors import EXIT_OK, EXIT_REQUIREMENT, EXIT_SPEC, FdiError, SpecError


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


def run_one(path: str, out_root: str, runs: int | None) -> dict:
    """Design one spec and write its report; never raises (errors become a row)."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.writer import write_report
    from fdi_cli.simulate.montecarlo import DETECTED
    from fdi_cli.spec import load_spec

    t0 = time.perf_counter()
    row = {"file": path, "spec": Path(path).stem, "method": None, "threshold": None, "far": None,
           "fdr_min": None, "requirements_met": None, "requirements_declared": None, "detected": None,
           "exit_code": EXIT_OK, "error": None}
    try:
        s = load_spec(path)
        row["spec"] = s.name
        out = run_design(s, runs=runs)
        res = write_report(out, Path(out_root) / s.name)
        row["method"] = res["design"]["method"]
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
    except Exception as exc:  # a bug must not take the whole batch down
        row["exit_code"], row["error"] = 3, f"internal error: {exc.__class__.__name__}: {exc}"
    row["seconds"] = round(time.perf_counter() - t0, 3)
    return row


def run_batch(files, jobs=1, out_root=Path("reports"), runs=None, progress=None) -> list[dict]:
    rows = []
    if jobs == 1 or len(files) == 1:
        for f in files:
            rows.append(run_one(f, str(out_root), runs))
            if progress:
                progress(rows[-1])
        return rows
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futures = [ex.submit(run_one, f, str(out_root), runs) for f in files]
        for fut in futures:
            rows.append(fut.result())
            if progress:
                progress(rows[-1])
    return rows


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
        if r["error"]:
            lines.append(f"    error: {r['error']}")
        for w in r.get("failed") or []:
            lines.append(f"    requirement not met: {w}")
        if r.get("at_rounding_level"):
            lines.append("    threshold at rounding level: FAR and detections rest on an exact simulation of the model")
    ok = sum(1 for r in rows if r["exit_code"] == 0)
    lines.append(f"{ok} passed, {len(rows) - ok} failed")
    return "\n".join(lines)


def _requirement_cell(row) -> str:
    """"ok" only for declared requirements that are all met; "none" when the spec declares none (and nothing
    implicit failed); "FAIL" when any failed; "–" when the spec did not run."""
    if row["requirements_met"] is None:
        return "–"
    if not row["requirements_met"]:
        return "FAIL"
    return "ok" if row.get("requirements_declared") else "none"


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
