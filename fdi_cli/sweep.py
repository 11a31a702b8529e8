"""``fdi sweep``: one spec designed and assessed over a grid of spec values, a table and trade-off plots.

``--param KEY=V1,V2,…`` names a dotted path into the spec (``design.options.poles``,
``evaluation.threshold.far``, ``design.method``, ``simulation.scenarios.NAME.magnitude`` — a list entry by its
``name`` or its index) and its values (YAML each; commas inside brackets belong to the value). The grid is the
product of all ``--param`` lists; every point is a spec of its own, checked before any design runs (a bad key
or value: exit 2 naming the ``--param``), then designed and assessed as ``fdi design`` does, one point per
work unit of the executor (:mod:`fdi_cli.executor`). The folder ``--out`` gets ``sweep.csv``, ``sweep.json``
and the plots (FDR against FAR per scenario, the ROC of the grid; mean detection delay against FAR), written
whole or not at all (:mod:`fdi_cli.report.folder`).
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path

from fdi_cli.errors import FdiError, SpecError, UsageError


def split_values(text: str) -> list[str]:
    """``"1,[2,3],x"`` → ``["1", "[2,3]", "x"]``: commas at bracket depth 0 separate values."""
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_params(pairs) -> list[tuple[str, list]]:
    """``--param`` texts → [(dotted key, [values])]; UsageError (exit 2) naming the ``--param`` when unreadable."""
    from fdi_cli.spec.yamlio import parse_yaml

    grid = []
    for p in pairs:
        key, sep, values = p.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise UsageError(f"--param {p!r}: expected KEY=V1,V2,… (a dotted spec path and its values)")
        try:
            grid.append((key, [parse_yaml(v, f"--param {key}")[0] for v in split_values(values)]))
        except SpecError as exc:
            raise UsageError(f"--param {key}: cannot read the values {values!r}: {exc.message}") from None
    if not grid:
        raise UsageError("--param: at least one KEY=V1,V2,… is needed")
    return grid


def set_path(data: dict, key: str, value) -> None:
    """Set the dotted ``key`` of the parsed spec ``data`` (a list entry by its ``name`` or index); the parent must
    exist. UsageError (exit 2) naming the ``--param`` otherwise."""
    parts = key.split(".")
    node = data
    for depth, part in enumerate(parts[:-1]):
        where = ".".join(parts[:depth + 1])
        if isinstance(node, list):
            node = _entry(node, part, key, where)
        elif isinstance(node, dict):
            if part not in node:
                node[part] = {}  # e.g. design.options when the spec sets none
            node = node[part]
        else:
            raise UsageError(f"--param {key}: {where} is not a mapping or a list in the spec")
    last = parts[-1]
    if isinstance(node, list):
        node[node.index(_entry(node, last, key, key))] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise UsageError(f"--param {key}: its parent is not a mapping or a list in the spec")


def _entry(items: list, part: str, key: str, where: str):
    if part.isdigit() and int(part) < len(items):
        return items[int(part)]
    for item in items:
        if isinstance(item, dict) and item.get("name") == part:
            return item
    names = [str(i.get("name")) for i in items if isinstance(i, dict) and "name" in i]
    raise UsageError(f"--param {key}: no entry {part!r} in {where.rpartition('.')[0] or where} "
                     f"(entries: {', '.join(names) or f'0 … {len(items) - 1}'})")


def grid_specs(data: dict, grid, source: str) -> list[tuple[dict, dict]]:
    """Every point of the grid: (its values {key: value}, its parsed spec), each validated (exit 2 names the key)."""
    from fdi_cli.spec import spec_from_data
    from fdi_cli.spec.schema import Context

    points = []
    for combo in itertools.product(*(values for _, values in grid)):
        values = {k: v for (k, _), v in zip(grid, combo)}
        point = copy.deepcopy(data)
        for k, v in values.items():
            set_path(point, k, v)
        try:
            spec_from_data(copy.deepcopy(point), Context(file=source))
        except SpecError as exc:
            raise UsageError(f"--param {', '.join(values)} (point {values}): {exc}") from None
        points.append((values, point))
    return points


def run_point(values: dict, data: dict, source: str, runs: int | None, seed: int | None) -> dict:
    """Design and assess one grid point; a row of the table (a failed design is a row with its error)."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.spec import spec_from_data
    from fdi_cli.spec.schema import Context

    row = {"params": values, "method": None, "threshold": None, "far": None, "scenarios": {}, "error": None}
    try:
        out = run_design(spec_from_data(data, Context(file=source)), runs=runs, seed=seed)
    except FdiError as exc:
        return {**row, "error": str(exc), "exit_code": exc.exit_code}
    a = out.assessment or {}
    row.update({"method": out.primary.result.generator.method, "exit_code": 0 if out.requirements["met"] else 1,
                "threshold": (out.threshold or {}).get("value"), "far": a.get("far")})
    sizes = smallest_steps(out.primary.smallest_detectable)
    for name, sc in (a.get("scenarios") or {}).items():
        row["scenarios"][name] = {"fault": sc.get("fault"), "fdr": sc["fdr"], "delay_mean": sc["delay_mean"],
                                  "verdict": a["verdict"][name]["verdict"],
                                  "smallest_detectable_step": sizes.get(sc.get("fault"))}
    return row


def smallest_steps(sizes: dict | None) -> dict:
    """Fault name → the smallest step size the threshold guarantees to detect (``DesignOutcome.smallest_detectable``,
    Ding 2008, Sec. 12.1); faults without a finite size (multiplicative, R_f(0) = 0 for a step) are left out."""
    import math

    steps = {f: v["step"].get("magnitude") for f, v in (sizes or {}).items()
             if isinstance(v, dict) and isinstance(v.get("step"), dict)}
    return {f: float(x) for f, x in steps.items() if isinstance(x, int | float) and math.isfinite(x)}


def sweep(spec_arg: str, params, out_dir, runs=None, seed=None, executor=None) -> list[dict]:
    """The grid of ``params`` (``--param`` texts) over the spec ``spec_arg``: rows in grid order, written to
    ``out_dir`` (table and plots). Exit-2 problems (spec, ``--param``, folder) are raised before any design."""
    from fdi_cli.executor import current
    from fdi_cli.report.folder import check_out_folder
    from fdi_cli.spec import load_spec, resolve_spec_path
    from fdi_cli.spec.yamlio import read_spec_file

    folder = check_out_folder(Path(out_dir))
    load_spec(spec_arg)  # the spec itself is valid
    source = str(resolve_spec_path(spec_arg))
    data = read_spec_file(source)[0]
    points = grid_specs(data, parse_params(params), source)
    n = len(points)
    rows = (executor or current()).map(run_point, [v for v, _ in points], [p for _, p in points], [source] * n,
                                       [runs] * n, [seed] * n)
    write_sweep(rows, folder)
    return rows


def table(rows) -> tuple[list[str], list[list]]:
    """The CSV header and rows: one line per grid point and scenario."""
    keys = list(rows[0]["params"]) if rows else []
    head = keys + ["method", "threshold", "far", "scenario", "fdr", "delay_mean_s", "verdict", "smallest_detectable_step",
                   "error"]
    lines = []
    for r in rows:
        first = [r["params"][k] for k in keys] + [r["method"], r["threshold"], r["far"]]
        for name, sc in (r["scenarios"] or {"": None}).items():
            tail = ([name, sc["fdr"], sc["delay_mean"], sc["verdict"], sc.get("smallest_detectable_step")] if sc
                    else ["", None, None, None, None])
            lines.append(first + tail + [r["error"]])
    return head, lines


def write_sweep(rows, folder: Path) -> None:
    """``sweep.csv``, ``sweep.json``, ``roc.png``, ``delay_far.png`` and ``detectable_far.png`` into ``folder``
    (atomic replace)."""
    import csv
    import json

    from fdi_cli import __version__
    from fdi_cli.report.folder import replace_folder, temporary_folder

    tmp = temporary_folder(folder)
    head, lines = table(rows)
    with open(tmp / "sweep.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        w.writerows([["" if x is None else (json.dumps(x) if isinstance(x, list | dict) else x) for x in ln]
                     for ln in lines])
    (tmp / "sweep.json").write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    _plots(rows, tmp)
    replace_folder(tmp, folder, __version__)


def _plots(rows, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({s for r in rows for s in r["scenarios"]})
    titles = {"fdr": "FDR against FAR over the sweep (ROC per scenario)",
              "delay_mean": "detection delay against FAR over the sweep",
              "smallest_detectable_step": "smallest step the threshold guarantees to detect, against FAR"}
    for name, what, label in (("roc.png", "fdr", "fault detection rate FDR [–]"),
                              ("delay_far.png", "delay_mean", "mean detection delay [s]"),
                              ("detectable_far.png", "smallest_detectable_step",
                               "smallest detectable step [fault units]")):
        fig, ax = plt.subplots(figsize=(6, 4))
        for sc in scenarios:
            pts = sorted((r["far"], r["scenarios"][sc][what]) for r in rows
                         if r["far"] is not None and sc in r["scenarios"] and r["scenarios"][sc][what] is not None)
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=sc)
        ax.set_xlabel("false alarm rate FAR [–] (share of fault-free runs with an alarm)")
        ax.set_ylabel(label)
        ax.set_title(titles[what], fontsize=10)
        if what == "smallest_detectable_step" and ax.lines:
            ax.set_yscale("log")
        if scenarios:
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
