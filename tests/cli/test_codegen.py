"""`fdi codegen`: the generated C99 and Python detectors reproduce `fdi monitor` sample for sample
(fdi_cli.codegen; the detection system of Ding 2008, Sec. 9.1: generator, evaluation, decision).

For every bundled benchmark's default design a recorded run (`fdi simulate --scenario`, its first
scenario) is tiled to at least 10⁴ samples, monitored (`fdi monitor --data`), and fed to the generated
code: the C module compiled with the system compiler (`cc -std=c99 -Wall -Werror -O2`) and a small
driver, and the Python module imported. r and J agree to 1e-9 relative (to the signal's largest
magnitude), the alarms exactly.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from fdi_cli.cli import main
from fdi_cli.codegen import Deployable, from_detector, sources
from fdi_cli.spec import load_spec

BENCHMARKS = ["dc_motor", "inverted_pendulum", "three_tank", "vehicle_lateral", "ehsa"]
SAMPLES = 10_000
RTOL = 1e-9
RUNS, SEED = "20", "1"  # a simulation threshold from 20 fault-free runs, the same in monitor and codegen
CC = shutil.which("cc")

DRIVER = r"""
#include <stdio.h>
#include "fdi_NAME.h"

/* Reads rows "u_1 ... u_NU y_1 ... y_NY" from stdin; prints "r_1 ... r_NR J alarm" per row. */
int main(void)
{
    fdi_NAME_state s;
    double u[FDI_UNAME_NU + 1], y[FDI_UNAME_NY], r[FDI_UNAME_NR], J;
    int alarm, i;
    fdi_NAME_init(&s);
    for (;;) {
        for (i = 0; i < FDI_UNAME_NU; ++i) if (scanf("%lf", &u[i]) != 1) return 0;
        for (i = 0; i < FDI_UNAME_NY; ++i) if (scanf("%lf", &y[i]) != 1) return 0;
        fdi_NAME_step(&s, u, y, r, &J, &alarm);
        for (i = 0; i < FDI_UNAME_NR; ++i) printf("%.17g ", r[i]);
        printf("%.17g %d\n", J, alarm);
    }
}
"""


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


def _tiled_recording(tmp_path, bench):
    """A recording of the benchmark's first scenario, repeated to at least SAMPLES samples."""
    spec = load_spec(bench)
    scenario = spec.simulation["scenarios"][0]["name"]
    run = tmp_path / "run.csv"
    res = invoke("simulate", bench, "--scenario", scenario, "--out", run)
    assert res.exit_code == 0, res.output
    head, data = _read_csv(run)
    reps = -(-SAMPLES // data.shape[0])
    data = np.tile(data, (reps, 1))
    data[:, 0] = np.arange(data.shape[0]) * spec.plant.ts
    tiled = tmp_path / "tiled.csv"
    with open(tiled, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        w.writerows([repr(float(v)) for v in row] for row in data)
    names = list(spec.plant.inputs) + list(spec.plant.outputs)
    return spec, tiled, data[:, [head.index(c) for c in names]]


def _rel_err(got, ref):
    """Largest |got − ref| over the signal's largest magnitude (per column, the worst column)."""
    scale = np.maximum(np.abs(ref).max(axis=0), np.finfo(float).tiny)
    return float((np.abs(got - ref).max(axis=0) / scale).max())


def _check(got_r, got_J, got_alarm, ref, nr, label):
    r, J, th, alarm = ref[:, 1:1 + nr], ref[:, 1 + nr], ref[:, 2 + nr], ref[:, 3 + nr]
    assert np.abs(r).max() > 0 and J.max() > 0, f"{label}: a zero residual compares nothing"
    er, eJ = _rel_err(got_r, r), _rel_err(got_J[:, None], J[:, None])
    differ = (got_alarm != alarm) & (np.abs(J - th) > RTOL * np.abs(th))  # not a tie within round-off
    print(f"{label}: max relative error r {er:.2e}, J {eJ:.2e}, alarms differ at {int(differ.sum())} samples")
    assert er <= RTOL and eJ <= RTOL, label
    assert not differ.any(), label


#: the C and the Python test of one benchmark share its recorded run and monitor output (the module-scoped fixture):
#: one xdist group per benchmark, so that make test (--dist loadgroup) computes it once (measured: the pairs split over
#: two workers took 1.1 + 1.1 s CPU for inverted_pendulum, 2.8 + 2.8 for three_tank; dc_motor on one worker 2.2 + 0.7)
@pytest.fixture(scope="module", params=[pytest.param(b, marks=pytest.mark.xdist_group(f"codegen-{b}")) for b in BENCHMARKS])
def monitored(request, tmp_path_factory):
    bench = request.param
    tmp = tmp_path_factory.mktemp(bench)
    spec, tiled, uy = _tiled_recording(tmp, bench)
    if spec.evaluation["function"] not in ("rms", "peak", "average"):
        pytest.skip(f"{bench}: evaluation function {spec.evaluation['function']} is not supported by fdi codegen")
    out = tmp / "monitor.csv"
    res = invoke("monitor", bench, "--data", tiled, "--out", out, "--runs", RUNS, "--seed", SEED)
    assert res.exit_code == 0, res.output
    head, ref = _read_csv(out)
    assert ref.shape[0] >= SAMPLES
    return bench, spec, tmp, uy, ref, len(head) - 4


@pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
def test_c_detector_matches_fdi_monitor(monitored):
    bench, spec, tmp, uy, ref, nr = monitored
    src = tmp / "c"
    res = invoke("codegen", bench, "--lang", "c", "--out", src, "--runs", RUNS, "--seed", SEED, "--json")
    assert res.exit_code == 0, res.output
    name = json.loads(res.stdout)["name"]
    (src / "main.c").write_text(DRIVER.replace("UNAME", name.upper()).replace("NAME", name))
    exe = tmp / "detector"
    cc = subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-O2", "-o", str(exe), str(src / "main.c"),
                         str(src / f"fdi_{name}.c"), "-lm"], capture_output=True, text=True, timeout=120)
    assert cc.returncode == 0, cc.stderr
    feed = "\n".join(" ".join(repr(float(v)) for v in row) for row in uy) + "\n"
    done = subprocess.run([str(exe)], input=feed, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    out = np.array([[float(v) for v in line.split()] for line in done.stdout.splitlines()])
    assert out.shape == (ref.shape[0], nr + 2)
    _check(out[:, :nr], out[:, nr], out[:, nr + 1].astype(bool), ref, nr, f"{bench} C")


def test_python_detector_matches_fdi_monitor(monitored):
    bench, spec, tmp, uy, ref, nr = monitored
    src = tmp / "py"
    res = invoke("codegen", bench, "--lang", "python", "--out", src, "--runs", RUNS, "--seed", SEED, "--json")
    assert res.exit_code == 0, res.output
    name = json.loads(res.stdout)["name"]
    modspec = importlib.util.spec_from_file_location(f"fdi_{name}", src / f"fdi_{name}.py")
    mod = importlib.util.module_from_spec(modspec)
    modspec.loader.exec_module(mod)
    state = mod.init()
    ku = len(spec.plant.inputs)
    rows = [mod.step(state, row[:ku], row[ku:]) for row in uy]
    r = np.array([row[0] for row in rows])
    J = np.array([row[1] for row in rows])
    alarm = np.array([row[2] for row in rows])
    _check(r, J, alarm, ref, nr, f"{bench} Python")


def _toy(function, forgetting=None, threshold=0.5) -> Deployable:
    rng = np.random.default_rng(5)
    return Deployable(name="toy", A=np.diag([0.5, -0.2]), B=rng.standard_normal((2, 3)),
                      C=rng.standard_normal((2, 2)), D=rng.standard_normal((2, 3)), ts=0.1,
                      u0=np.array([0.3]), y0=np.array([1.0, -2.0]), function=function, nw=7,
                      forgetting=forgetting, normalise=True, threshold=threshold, inputs=("u",),
                      outputs=("y1", "y2"), residuals=("r1", "r2"), spec="toy", method="fdf", discretised=False)


@pytest.mark.parametrize("function,forgetting", [("rms", None), ("peak", None), ("average", None),
                                                 ("rms", 0.9), ("average", 0.8)])
@pytest.mark.parametrize("table", [False, True])
def test_generated_python_equals_the_online_detector(tmp_path, function, forgetting, table):
    """Every supported evaluation (sliding window, forgetting) and a time-varying threshold table."""
    from fdi_cli.monitor import OnlineDetector
    from fdi_cli.numerics.statespace import SS

    th = np.linspace(0.2, 2.0, 30) if table else 0.9
    dep = _toy(function, forgetting, th)
    det = OnlineDetector(SS(dep.A, dep.B, dep.C, dep.D, dep.ts), dep.ts, function, dep.nw,
                         {"forgetting": forgetting} if forgetting else {}, th, dep.u0, dep.y0, ku=1)
    path = tmp_path / "fdi_toy.py"
    path.write_text(sources(dep, "python")["fdi_toy.py"])
    modspec = importlib.util.spec_from_file_location("fdi_toy", path)
    mod = importlib.util.module_from_spec(modspec)
    modspec.loader.exec_module(mod)
    state = mod.init()
    rng = np.random.default_rng(9)
    for _ in range(60):
        u, y = rng.standard_normal(1), rng.standard_normal(2)
        ref = det.step(u, y)
        r, J, alarm = mod.step(state, u, y)
        assert np.allclose(r, ref.r[0], rtol=1e-12, atol=1e-14)
        assert J == pytest.approx(float(ref.J[0]), rel=1e-12)
        assert alarm == bool(ref.alarm[0])


@pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
@pytest.mark.parametrize("function,forgetting,table", [("average", None, True), ("rms", 0.9, False),
                                                       ("peak", None, True)])
def test_generated_c_compiles_for_every_evaluation(tmp_path, function, forgetting, table):
    dep = _toy(function, forgetting, np.linspace(0.2, 2.0, 30) if table else 0.9)
    for fname, text in sources(dep, "c").items():
        (tmp_path / fname).write_text(text)
    cc = subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-pedantic", "-O2", "-c", "-o",
                         str(tmp_path / "toy.o"), str(tmp_path / "fdi_toy.c")], capture_output=True, text=True,
                        timeout=60)
    assert cc.returncode == 0, cc.stderr


def test_unsupported_evaluation_is_refused_by_name():
    from fdi_cli.errors import MethodNotApplicable
    from fdi_cli.monitor import OnlineDetector
    from fdi_cli.numerics.statespace import SS

    det = OnlineDetector(SS(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2)), 0.1), 0.1,
                         "trend", 5, {}, 1.0, ku=1)
    with pytest.raises(MethodNotApplicable, match="'trend' is not implemented"):
        from_detector(det, name="x", spec="x", method="fdf", inputs=("u",), outputs=("y",), residuals=("r",))


def test_codegen_usage_errors(tmp_path):
    (tmp_path / "file").write_text("")
    res = invoke("codegen", "dc_motor", "--lang", "c", "--out", tmp_path / "file")
    assert res.exit_code == 2 and "is a file" in res.output
    res = invoke("codegen", "dc_motor", "--lang", "c", "--out", tmp_path / "x", "--name", "1bad")
    assert res.exit_code == 2 and "--name" in res.output


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-s", "-q"]))
