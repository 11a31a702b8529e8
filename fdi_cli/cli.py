"""The ``fdi`` command line. Click commands only: parse, call the pipeline, print,
return the exit code. Heavy libraries are imported inside the commands so ``fdi --help`` is fast.

Exit codes: 0 success; 1 a requirement is not met or a fault is not detectable; 2 invalid spec or
usage; 3 the method does not apply or the numerics failed.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

# Single-threaded BLAS unless the user says otherwise: fdi's numerics are many small products, for
# which OpenBLAS threads cost far more than they gain (5-10x slower on 2 busy cores, bench/montecarlo.py);
# batch runs parallelise over specs instead. numpy is imported lazily, after this line.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import click  # noqa: E402

from fdi_cli import __version__
from fdi_cli.errors import EXIT_NUMERICS, EXIT_OK, EXIT_REQUIREMENT, FdiError, SpecError
from fdi_cli.jsontext import dumps as json_text  # json.dumps(…, indent=2): the same text, fast


def _fail(exc: Exception, as_json: bool) -> int:
    code = exc.exit_code if isinstance(exc, FdiError) else EXIT_NUMERICS
    msg = str(exc) if isinstance(exc, FdiError) else f"internal error: {exc.__class__.__name__}: {exc}"
    if os.environ.get("FDI_DEBUG"):
        import traceback

        traceback.print_exc()
    if as_json:
        click.echo(json.dumps({"error": msg, "exit_code": code}))
    click.echo(f"fdi: error: {msg}", err=True)
    return code


def _run(fn, as_json: bool):
    try:
        code = fn()
    except click.exceptions.Exit:
        raise
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        sys.exit(EXIT_OK)
    except (FdiError, Exception) as exc:  # noqa: B014 - FdiError first for clarity; boundary: the entry point
        code = _fail(exc, as_json)
    sys.exit(code or 0)


def _parse_overrides(pairs: tuple[str, ...]) -> dict:
    from fdi_cli.spec.yamlio import parse_yaml

    out = {}
    for p in pairs:
        if "=" not in p:
            raise SpecError("-o", f"expected key=value, got {p!r}")
        k, v = p.split("=", 1)
        try:
            out[k.strip()] = parse_yaml(v, f"-o {k}")[0]
        except SpecError as exc:
            raise SpecError(f"-o {k.strip()}", f"cannot read value {v!r}: {exc.message}") from None
    return out


def _bounded_runs(ctx, param, value):
    """--runs: at most the spec format's MAX_RUNS (imported here, so ``fdi --help`` stays fast)."""
    from fdi_cli.spec.limits import MAX_RUNS

    if value is not None and value > MAX_RUNS:
        raise click.BadParameter(f"at most {MAX_RUNS} Monte Carlo runs; for more, run several seeds and pool "
                                 "the results")
    return value



_SCHEDULER_HELP = ("where the Monte Carlo chunks run: local (default), local:N (a Dask LocalCluster of N workers) or "
                   "a Dask scheduler address tcp://host:8786; default $FDI_SCHEDULER")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Python warnings (numpy's RuntimeWarning, …) as one line without fdi's source paths."""
    click.echo(f"fdi: warning: {category.__name__}: {message}", err=True)


class _FdiGroup(click.Group):
    """The command group: with ``--json`` on the command line a usage error is also answered as JSON on
    stdout (``{"error": ..., "exit_code": 2}``), so a consumer parsing stdout sees the error."""

    def main(self, args=None, **kwargs):
        import warnings

        warnings.showwarning = _show_warning
        argv = list(sys.argv[1:] if args is None else args)
        if "--json" not in argv:
            return super().main(argv, **kwargs)
        try:
            return super().main(argv, standalone_mode=False, **kwargs)
        except click.UsageError as exc:
            click.echo(json.dumps({"error": exc.format_message(), "exit_code": exc.exit_code}))
            exc.show()
            sys.exit(exc.exit_code)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(1)


def _detector_options(offsets_help: str):
    """The options of the commands that build the on-line detector (monitor, codegen): method and its option
    overrides, the operating-point offsets, the threshold (given, or computed with runs/seed), --json."""
    options = [
        click.option("--method", "-m", help="design method (overrides the spec)"),
        click.option("-o", "overrides", multiple=True, metavar="KEY=VALUE", help="method option override"),
        click.option("--offsets", type=click.Choice(["auto", "operating-point", "none"]), default="auto",
                     help=offsets_help),
        click.option("--threshold", type=float, help="use this threshold instead of the spec's threshold method"),
        click.option("--runs", type=click.IntRange(min=1), callback=_bounded_runs,
                     help="Monte Carlo runs for a simulation threshold"),
        click.option("--seed", type=click.IntRange(min=0), help="random seed for a simulation threshold"),
        click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout"),
    ]

    def apply(f):
        for opt in reversed(options):
            f = opt(f)
        return f

    return apply


@click.group(cls=_FdiGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fdi")
def main():
    """fdi — design workbench for model-based fault detection, isolation and identification
    (after S.X. Ding, Model-based Fault Diagnosis Techniques, Springer 2008).

    SPEC is a YAML file or the name of a bundled benchmark (dc_motor, inverted_pendulum,
    three_tank, vehicle_lateral, ehsa)."""


@main.command()
@click.argument("spec")
@click.option("--method", "-m", help="design method (overrides the spec); see `fdi methods`")
@click.option("-o", "overrides", multiple=True, metavar="KEY=VALUE", help="method option override (repeatable)")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              help="report folder (default reports/<spec>); an existing one is replaced only if it holds an fdi "
                   "report and nothing else")
@click.option("--runs", type=click.IntRange(min=1), callback=_bounded_runs, help="Monte Carlo runs (overrides the spec)")
@click.option("--seed", type=click.IntRange(min=0), help="random seed (overrides the spec)")
@click.option("--json", "as_json", is_flag=True, help="write only result JSON to stdout")
@click.option("--all-methods", "all_methods", is_flag=True,
              help="a spec without a method: assess expensive candidate methods (LMI-based, Ch. 8) too")
@click.option("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP)
def design(spec, method, overrides, out_dir, runs, seed, as_json, all_methods, scheduler):
    """Check, design, threshold, simulate and write the report for SPEC."""

    def go():
        from fdi_cli.executor import from_scheduler, use
        from fdi_cli.pipeline import run_design
        from fdi_cli.report.folder import check_out_folder
        from fdi_cli.report.writer import ReportDraft, write_report
        from fdi_cli.spec import load_spec

        s = load_spec(spec)
        folder = check_out_folder(Path(out_dir) if out_dir else Path("reports") / s.name)
        opts = _parse_overrides(overrides)
        progress = _progress(as_json)
        with ReportDraft(folder) as draft:  # figures drawn on two processes while the design is assessed
            with use(from_scheduler(scheduler)):
                out = run_design(s, method=method, options=opts, runs=runs, seed=seed, progress=progress,
                                 include_expensive=all_methods, before_assessment=draft.begin)
            if progress:
                progress(f"report → {folder}")
            result = write_report(out, folder, draft=draft)
        if as_json:
            from fdi_cli.report.jsonout import finite_json

            click.echo(json_text(finite_json(result)))
        else:
            from fdi_cli.report.console import design_summary

            click.echo(design_summary(result))
            click.echo(f"report: {folder / 'report.html'}")
        return EXIT_OK if result["requirements_met"] else EXIT_REQUIREMENT

    _run(go, as_json)


def _progress(as_json: bool):
    """Stage messages and progress bars (:mod:`fdi_cli.progress`) on stderr when it is a terminal, else None."""
    if as_json or not sys.stderr.isatty():
        return None
    from fdi_cli import progress

    progress.enable()
    return lambda msg: progress.message(f"fdi: {msg} ...")


@main.command()
@click.argument("spec")
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def check(spec, as_json):
    """Structural detectability, isolability, identifiability and decoupling existence."""

    def go():
        from fdi_cli.pipeline import run_check
        from fdi_cli.report.jsonout import finite_json, jsonable
        from fdi_cli.spec import load_spec

        s = load_spec(spec)
        res = run_check(s)
        if res is None:
            raise FdiError("structural analysis is not available in this build")
        res = jsonable({"spec": s.name, **res})
        if as_json:
            click.echo(json_text(finite_json(res)))
        else:
            from fdi_cli.analysis import format_check_table

            click.echo(format_check_table(res))
        return EXIT_OK if all(res["detectable"].values()) else EXIT_REQUIREMENT

    _run(go, as_json)


@main.command()
@click.argument("specs", nargs=-1, required=True)
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def validate(specs, as_json):
    """Parse and validate SPEC files; print a model summary."""

    def go():
        from fdi_cli.spec import load_spec

        rows = []
        for sp in specs:
            s = load_spec(sp)
            _validate_design_options(s)
            p = s.plant
            rows.append({"spec": s.name, "file": str(sp), "domain": p.domain, "ts": p.ts, "n": p.n,
                         "inputs": list(p.inputs), "outputs": list(p.outputs),
                         "disturbances": list(p.disturbance_channels), "faults": list(p.fault_names),
                         "closed_loop": s.closed_loop, "uncertainty": (s.uncertainty or {}).get("kind"),
                         "designs": [c.method or "auto" for c in s.designs]})
        if as_json:
            click.echo(json_text(rows if len(rows) > 1 else rows[0]))
        else:
            for r in rows:
                click.echo(f"{r['file']}: ok — {r['spec']}: {r['domain']}"
                           + (f" (ts {r['ts']:g} s)" if r["ts"] else "")
                           + f", n={r['n']}, inputs [{', '.join(r['inputs'])}], outputs [{', '.join(r['outputs'])}], "
                           f"disturbances [{', '.join(r['disturbances'])}], faults [{', '.join(r['faults'])}]"
                           + (", closed loop" if r["closed_loop"] else "")
                           + (f", uncertainty {r['uncertainty']}" if r["uncertainty"] else ""))
        return EXIT_OK

    _run(go, as_json)


@main.command()
@click.argument("spec")
@click.option("--method", "-m", help="design method (overrides the spec)")
@click.option("-o", "overrides", multiple=True, metavar="KEY=VALUE", help="method option override")
@click.option("--format", "fmt", type=click.Choice(["text", "json", "mat"]), default=None,
              help="text (default), json (as --json) or mat: a MATLAB file (needs --out) with A, B, C, D, ts "
                   "(0: continuous), inputs, outputs")
@click.option("--out", "out_file", type=click.Path(dir_okay=False), help="the file --format mat writes (.mat)")
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def export(spec, method, overrides, fmt, out_file, as_json):
    """The designed residual generator: state space from [u; y] to r (implementation form)."""
    if as_json and fmt not in (None, "json"):
        raise click.UsageError(f"--json and --format {fmt} contradict each other; give one of them")
    fmt = "json" if as_json else (fmt or "text")
    if fmt == "mat" and not out_file:
        raise click.UsageError("--format mat writes a binary file: name it with --out FILE.mat")
    if out_file and fmt != "mat":
        raise click.UsageError("--out is the file of --format mat; the text and json formats go to stdout")
    as_json = fmt == "json"

    def go():
        from fdi_cli.api import export as export_generator
        from fdi_cli.api import generator_from_export
        from fdi_cli.spec import load_spec

        s = load_spec(spec)
        if fmt == "mat":
            from fdi_cli.api import check_mat_path

            check_mat_path(Path(out_file))
        res = export_generator(s, method, _parse_overrides(overrides))
        if fmt == "mat":
            from fdi_cli.api import write_mat

            write_mat(Path(out_file), res)
            click.echo(f"{s.name}: generator ({res['method']}, order {len(res['A'])}) → {out_file}")
        elif as_json:
            click.echo(json_text(res))
        else:
            import numpy as np

            with np.printoptions(precision=6, suppress=False, linewidth=120):
                click.echo(f"{s.name}: method {res['method']}, {res['domain']}"
                           + (f" ts={res['ts']:g}" if res["ts"] else "") + f", order {len(res['A'])}")
                click.echo(f"inputs  [{', '.join(res['inputs'])}]\noutputs [{', '.join(res['outputs'])}]")
                sc = res.get("scaling") or {}
                if sc.get("reference"):
                    click.echo(f"r scaled by 2^{sc['exponent']} (design.scaling: {sc['mode']}; -o scaling=none "
                               "for the design's own normalisation)")
                g = generator_from_export(res)
                for k in "ABCD":
                    click.echo(f"{k} =\n{getattr(g, k)}")
        return EXIT_OK

    _run(go, as_json)


@main.command()
@click.argument("name", required=False)
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def methods(name, as_json):
    """The design methods by chapter of the book, one line each; NAME: the full entry of one method, or, for a spec
    file or bundled benchmark name, whether each method applies to its plant with its default options (the reason
    when not)."""

    def go():
        from fdi_cli.design.listing import method_entry, method_row, truncate
        from fdi_cli.design.registry import (
            FAMILIES,
            all_methods,
            get_method,
            is_method_name,
            unknown_method_message,
        )
        from fdi_cli.spec import names_a_spec

        if name is not None and not is_method_name(name) and names_a_spec(name):
            return _applicable_methods(name, as_json)
        if name is not None:
            try:
                m = get_method(name)
            except KeyError:
                raise SpecError("methods NAME", unknown_method_message(name)) from None
            row = method_row(m)
            if as_json:
                click.echo(json_text(row))
            else:
                click.echo(method_entry(row))
            return EXIT_OK
        rows = [method_row(m) for m in all_methods()]
        if as_json:
            click.echo(json_text(rows))
            return EXIT_OK
        titles = {f.chapter: f.title for f in FAMILIES}
        width = max(len(r["name"]) for r in rows)
        chapter = None
        for r in rows:
            if r["chapter"] != chapter:
                chapter = r["chapter"]
                click.echo(("" if r is rows[0] else "\n") + f"Ch. {chapter}  {titles.get(chapter, '')}")
            sec = ".".join(str(x) for x in r["section_number"])
            head = f"  {r['name']:<{width}}  {sec:<7} "
            click.echo(head + truncate(r["summary"], max(110 - len(head), 30)))
        click.echo("\n`fdi methods NAME` prints a method's full entry: conditions, options, former names.")
        return EXIT_OK

    _run(go, as_json)


def _applicable_methods(spec_arg: str, as_json: bool) -> int:
    """``fdi methods SPEC``: per method whether it applies to the spec's plant (registry ``applicability_rows``)."""
    from fdi_cli.design.listing import applicability_lines
    from fdi_cli.design.registry import applicability_rows
    from fdi_cli.spec import load_spec

    s = load_spec(spec_arg)
    rows = applicability_rows(s.plant)
    click.echo(json_text({"spec": s.name, "methods": rows}) if as_json else "\n".join(applicability_lines(s.name, rows)))
    return EXIT_OK


def _validate_design_options(spec) -> None:
    """The options of each named design method against that method's option keys, as ``fdi design`` checks them
    (a misspelt option is an error of ``fdi validate`` too, at its spec line)."""
    from fdi_cli.design.registry import get_method
    from fdi_cli.model.options import validate_options

    for choice in spec.designs:
        if choice.method is not None:
            validate_options(get_method(choice.method).options, dict(choice.options), choice.path, spec.context)


@main.command()
@click.argument("spec")
@click.option("--data", "data", required=True, type=click.Path(dir_okay=False),
              help="CSV of measurements: a time column, then the spec's input and output names")
@click.option("--out", "out_file", type=click.Path(dir_okay=False),
              help="output CSV (default <data stem>_monitor.csv beside the data)")
@_detector_options("subtract the operating point (absolute data) or not (deviation data); auto: by the spec")
def monitor(spec, data, out_file, method, overrides, offsets, threshold, runs, seed, as_json):
    """On-line detection on recorded data: residual, evaluation, threshold and alarm columns."""

    def go():
        from fdi_cli.monitor import check_out_file, run_monitor
        from fdi_cli.report.jsonout import finite_json, jsonable
        from fdi_cli.spec import load_spec

        s = load_spec(spec)
        out = check_out_file(Path(out_file) if out_file else Path(data).with_name(Path(data).stem + "_monitor.csv"),
                             Path(data))
        summary = run_monitor(s, data, out, offsets=offsets, threshold=threshold, method=method,
                              options=_parse_overrides(overrides), runs=runs, seed=seed)
        summary = finite_json(jsonable({"spec": s.name, "data": str(data), "output": str(out), **summary}))
        if as_json:
            click.echo(json_text(summary))
        else:
            from fdi_cli.report.console import monitor_text

            click.echo(monitor_text(summary))
        return EXIT_OK

    _run(go, as_json)


@main.command()
@click.argument("spec")
@click.option("--scenario", help="fault scenario of simulation.scenarios to inject (default: fault-free)")
@click.option("--out", "out_file", type=click.Path(dir_okay=False),
              help="output CSV (default reports/<spec>_<scenario or fault-free>.csv)")
@click.option("--seed", type=click.IntRange(min=0), help="random seed (default: the spec's)")
@click.option("--offsets", type=click.Choice(["auto", "operating-point", "none"]), default="auto",
              help="write absolute values (operating point added) or deviations; auto: as fdi monitor reads them")
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def simulate(spec, scenario, out_file, seed, offsets, as_json):
    """Record one run (the first of the design's Monte Carlo) as a CSV that `fdi monitor --data` reads."""

    def go():
        from fdi_cli.simulate.record import check_recording_path, record_run, write_recording
        from fdi_cli.spec import load_spec

        s = load_spec(spec)
        p = s.plant
        out = Path(out_file) if out_file else Path("reports") / f"{s.name}_{scenario or 'fault-free'}.csv"
        check_recording_path(out, p.inputs, p.outputs)
        rec = record_run(s, scenario, seed, offsets)
        write_recording(out, rec, p.inputs, p.outputs)
        summary = {"spec": s.name, "output": str(out), "samples": int(rec["t"].size), "ts": p.ts,
                   "scenario": scenario, "seed": rec["seed"], "coordinates": rec["coordinates"]}
        if as_json:
            click.echo(json_text(summary))
        else:
            click.echo(f"{s.name}: {summary['samples']} samples ({scenario or 'fault-free'}, seed {rec['seed']}, "
                       f"{rec['coordinates']} coordinates) → {out}")
        return EXIT_OK

    _run(go, as_json)


@main.command()
@click.argument("spec")
@click.option("--lang", type=click.Choice(["c", "python"]), required=True,
              help="c: a C99 header and source (no allocation); python: a numpy module")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="folder for the generated files (created; files of the same name are replaced)")
@click.option("--name", help="identifier in file and symbol names (default: the spec name)")
@_detector_options("remove the operating point inside the code (absolute data) or not; auto: as fdi monitor")
def codegen(spec, lang, out_dir, name, method, overrides, offsets, threshold, runs, seed, as_json):
    """Deployable detector: the generator, evaluation and threshold of `fdi monitor` as C99 or Python code
    with init/step functions per sample (the same results as `fdi monitor`, sample for sample)."""

    def go():
        from fdi_cli.codegen import check_name, check_out_dir, deployable, sources, write_sources
        from fdi_cli.spec import load_spec

        if name:
            check_name(name)
        out = check_out_dir(Path(out_dir))
        s = load_spec(spec)
        dep = deployable(s, name=name, method=method, options=_parse_overrides(overrides), offsets=offsets,
                         threshold=threshold, runs=runs, seed=seed)
        paths = write_sources(sources(dep, lang), out)
        summary = {"spec": s.name, "lang": lang, "name": dep.name, "files": [str(p) for p in paths],
                   "order": dep.n, "ts": dep.ts, "function": dep.function, "discretised": dep.discretised,
                   "threshold": "table" if dep.table else float(dep.threshold)}
        if as_json:
            click.echo(json_text(summary))
        else:
            click.echo(f"{s.name}: {lang} detector '{dep.name}' (order {dep.n}, ts {dep.ts:g} s, {dep.function}) → "
                       + ", ".join(summary["files"]))
        return EXIT_OK

    _run(go, as_json)


@main.command()
@click.option("--json", "as_json", is_flag=True, help="accepted for uniformity: the output is JSON anyway")
def schema(as_json):
    """Print the JSON Schema of the spec format."""
    from fdi_cli.spec.format import json_schema

    click.echo(json_text(json_schema()))


@main.command()
@click.argument("paths", nargs=-1, required=True)
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, help="parallel processes")
@click.option("--junit", type=click.Path(dir_okay=False), help="write a JUnit XML report")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="reports", help="reports root")
@click.option("--runs", type=click.IntRange(min=1), callback=_bounded_runs, help="Monte Carlo runs (overrides every spec)")
@click.option("--timeout", type=click.FloatRange(min=0, min_open=True), metavar="SECONDS",
              help="per-spec time limit: a spec still running then is stopped and reported as failed")
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
@click.option("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP + "; on Dask each spec is a task (--jobs unused)")
def batch(paths, jobs, junit, out_dir, runs, timeout, as_json, scheduler):
    """Run `design` on many specs; summary table; exit code from the specs' requirements."""

    def go():
        from fdi_cli import progress
        from fdi_cli.batch import collect_specs, run_batch, summary_table, write_junit
        from fdi_cli.executor import from_scheduler, use

        files = collect_specs(paths)
        say = _progress(as_json)
        with use(from_scheduler(scheduler)) as ex, progress.bar("batch: specs done", total=len(files)) as done:
            def row_done(r):
                say(f"{r['spec']}: exit {r['exit_code']}")
                done.advance(note=r["spec"])

            rows = run_batch(files, jobs=jobs, out_root=Path(out_dir), runs=runs, timeout=timeout, executor=ex,
                             progress=row_done if say else None)
        if junit:
            write_junit(rows, Path(junit))
        if as_json:
            click.echo(json_text(rows))
        else:
            click.echo(summary_table(rows))
        return max((r["exit_code"] for r in rows), default=EXIT_OK)

    _run(go, as_json)


@main.command()
@click.argument("spec")
@click.option("--param", "params", multiple=True, required=True, metavar="KEY=V1,V2,...",
              help="a dotted spec key and its values (repeatable; the grid is their product), e.g. "
                   "evaluation.threshold.far=0.01,0.05 or simulation.scenarios.NAME.magnitude=0.1,0.5")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="folder for sweep.csv, sweep.json and the plots (replaced only if fdi wrote it)")
@click.option("--runs", type=click.IntRange(min=1), callback=_bounded_runs, help="Monte Carlo runs per point")
@click.option("--seed", type=click.IntRange(min=0), help="random seed (overrides the spec)")
@click.option("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP + "; each grid point is a task")
@click.option("--json", "as_json", is_flag=True, help="write only JSON to stdout")
def sweep(spec, params, out_dir, runs, seed, scheduler, as_json):
    """Design and assess SPEC over a grid of spec values; a table (CSV, JSON) and FDR/delay-vs-FAR plots."""

    def go():
        from fdi_cli.executor import from_scheduler, use
        from fdi_cli.sweep import sweep as run_sweep
        from fdi_cli.sweep import table

        with use(from_scheduler(scheduler)) as ex:
            rows = run_sweep(spec, params, out_dir, runs=runs, seed=seed, executor=ex)
        if as_json:
            click.echo(json_text(rows))
        else:
            from fdi_cli.report.console import sweep_text

            click.echo(sweep_text(*table(rows)))
            click.echo(f"sweep: {Path(out_dir) / 'sweep.csv'}")
        return max((r.get("exit_code", EXIT_OK) for r in rows), default=EXIT_OK)

    _run(go, as_json)


if __name__ == "__main__":  # pragma: no cover
    main()
