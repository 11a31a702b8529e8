"""Detection verdicts (issue #19): per fault scenario "detected" / "not detected" / "not detectable by this design".

* the verdict in result.json of every bundled benchmark equals the verdict recomputed here from the raw alarm
  arrays (simulated again with the simulation functions; counted, tested and decided without
  ``detection_statistics`` / ``detection_verdict``);
* no "met" without declared requirements;
* the verdict function on planted alarm arrays;
* a design whose threshold is forced to ~0 (FAR 1) detects nothing; a fault the design decouples is
  "not detectable by this design";
* over a declared uncertainty (issue #20, item 5): "detected" only when every sampled plant detects the fault
  (the per-plant test recomputed from raw alarm arrays for the benchmarks), and a polytope whose fast corner
  hides a fault gives "detected on k of N sampled plants", the worst plant named, in the console's, the report's
  and result.json's first lines alike.

The benchmark check is @slow: FDI_SLOW_BUDGET scales its Monte Carlo runs (60 at budget 1); its designs and reports
are shared with the tests that read them (tests/benchmark_runs.py).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml
from benchmark_runs import RUNS, pipeline_design, shared
from click.testing import CliRunner
from conftest import plant_spec_dict, random_plant, small_spec

from fdi_cli.cli import main
from fdi_cli.simulate.montecarlo import (
    DETECTED,
    NOT_DETECTABLE,
    NOT_DETECTED,
    VERDICT_LEVEL,
    detection_statistics,
    detection_verdict,
    far_statistics,
)

BENCHMARKS = ["dc_motor", "ehsa", "inverted_pendulum", "three_tank", "vehicle_lateral"]


# ---- the verdict function on planted alarms ------------------------------------------------------

def _alarms(runs: int, N: int, rows_on: dict) -> np.ndarray:
    """(runs, N) alarms, row i on from sample rows_on[i] to the end."""
    a = np.zeros((runs, N), bool)
    for i, k in rows_on.items():
        a[i, k:] = True
    return a


T = np.arange(100) * 0.1  # onset at t = 5 s: sample 50


def test_fdr_equal_to_far_is_not_detected():
    # the same 5 of 100 runs alarm in the fault-free and the faulty runs, after the onset: FDR = FAR = 0.05
    a = _alarms(100, 100, {i: 70 for i in range(5)})
    v = detection_verdict(detection_statistics(a, T, 5.0), far_statistics(a))
    assert v["fdr"] == v["far"] == 0.05 and v["verdict"] == NOT_DETECTED and v["p_value"] > VERDICT_LEVEL


def test_fdr_one_with_far_zero_is_detected():
    a = _alarms(100, 100, {i: 52 for i in range(100)})
    v = detection_verdict(detection_statistics(a, T, 5.0), far_statistics(np.zeros((100, 100), bool)))
    assert v["verdict"] == DETECTED and v["fdr"] == 1.0 and v["far"] == 0.0 and v["p_value"] < 1e-50
    assert v["median_delay"] == pytest.approx(0.2) and v["level"] == VERDICT_LEVEL
    # a structural zero overrides the statistics
    v = detection_verdict(detection_statistics(a, T, 5.0), far_statistics(np.zeros((100, 100), bool)),
                          sensitive=False)
    assert v["verdict"] == NOT_DETECTABLE


def test_a_threshold_most_fault_free_runs_cross_detects_nothing():
    """FAR 0.6 and FDR 1.0: the Fisher test alone is significant (p = 6.7e-15 for 100 of 100 against 60 of 100),
    but a threshold that most fault-free runs cross separates nothing (FAR_SEPARATION_LEVEL), as the result's
    warning says: not detected."""
    from fdi_cli.simulate.montecarlo import FAR_SEPARATION_LEVEL

    faulty = _alarms(100, 100, {i: 52 for i in range(100)})
    free = _alarms(100, 100, {i: 70 for i in range(60)})
    v = detection_verdict(detection_statistics(faulty, T, 5.0), far_statistics(free))
    assert v["far"] == 0.6 >= FAR_SEPARATION_LEVEL and v["fdr"] == 1.0 and v["p_value"] < VERDICT_LEVEL
    assert v["verdict"] == NOT_DETECTED
    free = _alarms(100, 100, {i: 70 for i in range(40)})  # FAR 0.4: the same faulty runs are detected
    assert detection_verdict(detection_statistics(faulty, T, 5.0), far_statistics(free))["verdict"] == DETECTED


def test_runs_in_alarm_at_the_onset_are_not_counted():
    # 10 runs alarm from sample 20 (before the onset, still on at it): neither detections nor delays of 0;
    # 90 runs detect with delay 1 s; one run alarmed before the onset but recovered: counted, and it detects
    on = {i: 20 for i in range(10)} | {i: 60 for i in range(10, 100)}
    a = _alarms(100, 100, on)
    a[10, 30:35] = True
    st = detection_statistics(a, T, 5.0)
    assert st["runs_in_alarm_at_onset"] == 10 and st["runs_counted"] == 90 and st["detected_runs"] == 90
    assert st["fdr"] == 1.0 and st["delay_median"] == pytest.approx(1.0) and st["delay_mean"] == pytest.approx(1.0)
    assert st["alarm_before_onset"] == pytest.approx(0.11)
    v = detection_verdict(st, far_statistics(np.zeros((100, 100), bool)))
    assert v["runs_counted"] == 90 and v["runs_in_alarm_at_onset"] == 10 and v["verdict"] == DETECTED


def test_every_run_in_alarm_at_the_onset_detects_nothing():
    a = np.ones((50, 100), bool)
    st = detection_statistics(a, T, 5.0)
    assert st["runs_counted"] == 0 and st["fdr"] == 0.0 and st["delay_median"] is None
    v = detection_verdict(st, far_statistics(a))
    assert v["verdict"] == NOT_DETECTED and v["p_value"] is None and v["far"] == 1.0


# ---- the benchmarks: result.json against an independent recomputation ------------------------------

def _fisher_greater(k1: int, n1: int, k0: int, n0: int) -> float:
    """P(X ≥ k1), X hypergeometric: k1 + k0 alarms among n1 + n0 runs, n1 of them faulty (Fisher's exact test,
    one-sided), summed from binomial coefficients."""
    from math import comb

    total, alarms = n1 + n0, k1 + k0
    den = comb(total, n1)
    return sum(comb(alarms, x) * comb(total - alarms, n1 - x) for x in range(k1, min(alarms, n1) + 1)) / den


def _recompute(spec, out, runs: int) -> dict:
    """Scenario → verdict from alarm arrays simulated again here (the pipeline's streams and seeds)."""
    from fdi_cli.evaluation.functions import evaluate, prepare_options
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, scenario_runs, window_samples

    plant, ev, sim = spec.plant, spec.evaluation, spec.simulation
    d = out.primary
    setup = SimulationSetup(plant, spec.controller, d.result.generator.system, sim, runs, int(sim["seed"]), plant.ts)
    nw = window_samples(ev.get("window"), plant.ts)
    opts = prepare_options(ev["function"], ev.get("options") or {}, d.form, plant)
    th = np.asarray(out.signals["threshold"])
    base, asm, exo = fault_free_runs(setup, stream=1)
    a0 = evaluate(base.r, ev["function"], nw, opts) > th
    k_fa, n_fa = int(a0.any(axis=1).sum()), a0.shape[0]
    rel = {f: v["relative_transfer"] for f, v in d.result.indices["faults"].items()}
    verdicts = {}
    for sc in sim["scenarios"]:
        a = evaluate(scenario_runs(setup, sc, base, asm, exo).r, ev["function"], nw, opts) > th
        k0 = int(np.searchsorted(base.t, sc["start"] - 1e-12))
        keep = ~a[:, k0 - 1] if k0 else np.ones(a.shape[0], bool)
        det = a[keep, k0:].any(axis=1)
        n1, k1 = int(keep.sum()), int(det.sum())
        p = _fisher_greater(k1, n1, k_fa, n_fa) if n1 else None
        if sc["fault"] in rel and rel[sc["fault"]] <= 1e-8:
            v = NOT_DETECTABLE
        else:
            v = DETECTED if p is not None and p < VERDICT_LEVEL else NOT_DETECTED
        verdicts[sc["name"]] = {"verdict": v, "fdr": k1 / n1 if n1 else 0.0, "far": k_fa / n_fa, "p_value": p,
                                "runs_counted": n1, "runs_in_alarm_at_onset": int((~keep).sum())}
    return verdicts


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(b, marks=shared(b)) for b in BENCHMARKS])
def test_benchmark_verdicts_match_an_independent_recomputation(name):
    # run_design + write_report at RUNS runs, shared with the tests that read it (tests/benchmark_runs.py)
    spec, out, result, folder = pipeline_design(name)
    runs = RUNS
    got = result["assessment"]["verdict"]
    want = _recompute(spec, out, runs)
    assert set(got) == set(want) == {sc["name"] for sc in spec.simulation["scenarios"]}
    for sc, w in want.items():
        g = got[sc]
        assert g["verdict"] == w["verdict"], (name, sc, g, w)
        assert (g["runs_counted"], g["runs_in_alarm_at_onset"]) == (w["runs_counted"], w["runs_in_alarm_at_onset"])
        assert g["fdr"] == pytest.approx(w["fdr"]) and g["far"] == pytest.approx(w["far"]), (name, sc)
        assert (g["p_value"] is None) == (w["p_value"] is None)
        if w["p_value"] is not None:
            assert g["p_value"] == pytest.approx(w["p_value"], rel=1e-6, abs=1e-300), (name, sc)
    # the report opens with the verdict table
    md = (folder / "report.md").read_text().splitlines()
    assert md[2].startswith("> **Requirements: ")  # the summary box
    first_table = next(line for line in md if line.startswith("|"))
    header = [c.strip() for c in first_table.strip("|").split("|")]
    assert header[:5] == ["scenario", "fault", "verdict", "FDR", "FAR"] and "median delay [s]" in header


def _sampled_alarms(spec, out, runs: int):
    """The runs on the sampled plants as the pipeline simulates them (stream 9, min(runs, 50) plants, a model set
    every model): (fault-free alarms, {scenario: alarms}, the plant of each run, the time grid)."""
    from fdi_cli.evaluation.functions import evaluate, prepare_options
    from fdi_cli.model.uncertainty import get_uncertainty
    from fdi_cli.simulate.montecarlo import SimulationSetup, window_samples
    from fdi_cli.simulate.uncertain import sampled_plant_runs

    plant, ev, sim = spec.plant, spec.evaluation, spec.simulation
    d = out.primary
    setup = SimulationSetup(plant, spec.controller, d.result.generator.system, sim, runs, int(sim["seed"]), plant.ts)
    nw = window_samples(ev.get("window"), plant.ts)
    opts = prepare_options(ev["function"], ev.get("options") or {}, d.form, plant)
    unc = get_uncertainty(plant)
    count = min(runs, unc.count if unc.kind == "multimodel" else 50)
    with np.errstate(all="ignore"):
        R = sampled_plant_runs(setup, unc, count, stream=9, scenarios=sim["scenarios"])
    th = np.asarray(out.signals["threshold"])

    def alarm(r):
        with np.errstate(all="ignore"):
            J = evaluate(r, ev["function"], nw, opts)
        return np.where(np.isfinite(J), J, np.inf) > th

    return alarm(R.r), {n: alarm(r) for n, r in R.extra["scenario_r"].items()}, R.extra["group"], R.t


def _recompute_over_plants(a0, faulty, group, t, scenarios, rel) -> dict:
    """Scenario → (verdict, plants detected, per-plant FDR, pooled verdict), counted plant by plant here."""
    plants = int(group.max()) + 1
    k_fa, n_fa = int(a0.any(axis=1).sum()), a0.shape[0]
    far_j = [float(a0[group == j].any(axis=1).mean()) for j in range(plants)]
    out = {}
    for sc in scenarios:
        a = faulty[sc["name"]]
        k0 = int(np.searchsorted(t, sc["start"] - 1e-12))
        det, fdr, n_all, k_all = [], [], 0, 0
        for j in range(plants):
            aj = a[group == j]
            keep = ~aj[:, k0 - 1] if k0 else np.ones(aj.shape[0], bool)
            n1, k1 = int(keep.sum()), int(aj[keep, k0:].any(axis=1).sum())
            n_all, k_all = n_all + n1, k_all + k1
            p = _fisher_greater(k1, n1, k_fa, n_fa) if n1 else None
            det.append(p is not None and p < VERDICT_LEVEL and far_j[j] < 0.5 and k_fa / n_fa < 0.5)
            fdr.append(k1 / n1 if n1 else 0.0)
        p = _fisher_greater(k_all, n_all, k_fa, n_fa) if n_all else None
        pooled = DETECTED if p is not None and p < VERDICT_LEVEL and k_fa / n_fa < 0.5 else NOT_DETECTED
        if sc["fault"] in rel and rel[sc["fault"]] <= 1e-8:
            out[sc["name"]] = (NOT_DETECTABLE, sum(det), fdr, NOT_DETECTABLE)
        else:
            out[sc["name"]] = (DETECTED if all(det) else NOT_DETECTED, sum(det), fdr, pooled)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(b, marks=shared(b)) for b in BENCHMARKS if b != "ehsa"])
def test_benchmark_verdicts_over_the_sampled_plants_match_an_independent_recomputation(name):
    """Every benchmark with a declared uncertainty: the verdict over the sampled plants, the plants detected, the
    worst plant's FDR and the pooled verdict equal those counted here plant by plant from the raw alarm arrays."""
    spec, out, result, folder = pipeline_design(name)
    un = result["assessment"]["uncertainty"]
    a0, faulty, group, t = _sampled_alarms(spec, out, RUNS)
    rel = {f: v["relative_transfer"] for f, v in out.primary.result.indices["faults"].items()}
    want = _recompute_over_plants(a0, faulty, group, t, spec.simulation["scenarios"], rel)
    assert un["plants"] == int(group.max()) + 1
    for sc, (verdict, k, fdr, pooled) in want.items():
        got = un["verdict"][sc]
        assert (got["verdict"], got["plants_detected"], got["pooled_verdict"]) == (verdict, k, pooled), (name, sc)
        assert got["fdr_worst"] == pytest.approx(min(fdr), abs=1e-12) and fdr[got["worst_plant"]] == min(fdr)
        assert un["fdr_min"][sc] == pytest.approx(min(fdr), abs=1e-12)
        assert (verdict == DETECTED) == got["over_plants"].startswith("detected on all"), got["over_plants"]


def test_the_verdict_over_plants_on_planted_counts():
    """Five plants of four counted runs, no fault-free alarm in 20 runs: each plant's test recomputed here."""
    from fdi_cli.simulate.uncertain import verdict_over_plants

    far = np.zeros(5)
    v = verdict_over_plants([4] * 5, [4] * 5, 20, 0, far)
    assert v["verdict"] == DETECTED and v["over_plants"] == "detected on all 5 sampled plants"
    v = verdict_over_plants([4] * 5, [4, 4, 3, 0, 4], 20, 0, far)
    assert v["verdict"] == NOT_DETECTED and v["plants_detected"] == 4 and v["worst_plant"] == 3
    assert v["over_plants"] == "detected on 4 of 5 sampled plants (worst FDR 0 at plant 3)"
    assert v["plant_p_values"] == pytest.approx([_fisher_greater(k, 4, 0, 20) for k in (4, 4, 3, 0, 4)], rel=1e-9)
    # one plant with a FAR of 0.5 (two of its four fault-free runs): its detections separate nothing
    v = verdict_over_plants([4] * 5, [4] * 5, 20, 2, [0, 0, 0.5, 0, 0])
    assert v["plants_detected"] == 4 and v["verdict"] == NOT_DETECTED
    # one run per plant against 5 fault-free runs: even a detecting run gives p = 1/6 ≥ 0.01, nothing decided
    v = verdict_over_plants([1] * 5, [1] * 5, 5, 0, far)
    assert v["verdict"] == NOT_DETECTED and v["plants_undecided"] == 5 and v["plants_detected"] == 0
    assert v["over_plants"].startswith("undecided on all 5 sampled plants: too few runs per plant")
    v = verdict_over_plants([4] * 5, [0] * 5, 20, 0, far)
    assert v["over_plants"] == "not detected on any of the 5 sampled plants" and v["fdr_worst"] == 0.0
    assert verdict_over_plants([4] * 5, [4] * 5, 20, 0, far, sensitive=False)["verdict"] == NOT_DETECTABLE


def _hidden_corner(fdr_on: str = "both") -> dict:
    """A first-order plant x' = a x + f_p, a anywhere in [−20, −1] (a 2-vertex polytope, the vertices sampled
    first): a step process fault of 4 moves y by 4/|a| in steady state, so the fast corner hides it."""
    return {"fdi": 1, "name": "hidden_corner",
            "plant": {"domain": "continuous", "ts": 0.05, "A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]]},
            "disturbances": [{"name": "d", "B": [0.0], "D": [0.1], "bound": {"l2": 1.0}}],
            "faults": [{"name": "fp", "kind": "process", "B": [1.0], "D": [0.0]}],
            "uncertainty": {"polytopic": {"vertices": [{"A": [[-1.0]]}, {"A": [[-20.0]]}]}},
            "design": {"method": "fdf", "options": {"poles": [-5.0]}},
            "evaluation": {"function": "rms", "window": 1.0, "threshold": {"method": "norm"}},
            "simulation": {"duration": 10.0, "runs": 200, "seed": 1, "scenarios": [
                {"name": "process_step", "fault": "fp", "shape": "step", "start": 5.0, "magnitude": 4.0}]},
            "requirements": {"far": 0.0, "fdr": 0.99, "fdr_on": fdr_on},
            "report": {"formats": ["md", "json"]}}


def _steady_J(generator: dict, a: float, size: float) -> float:
    """rms J of the exported generator [u; y] → r in steady state under a constant process fault ``size`` on the
    plant x' = a x + f (y = x, u = 0): y = −size / a, r = (D_y − C (A)⁻¹ B_y) y, composed here."""
    A, B, C, D = (np.atleast_2d(np.array(generator[k], float)) for k in "ABCD")
    y = -size / a
    dc = D[:, 1:] - C @ np.linalg.solve(A, B[:, 1:])  # the columns of y (after the one known input)
    return float(np.linalg.norm(dc * y))


def test_a_corner_that_hides_a_fault_is_not_detected_over_the_uncertainty(write_spec, tmp_path):
    """The pooled runs of all sampled plants show the fault far above the false alarms (the former verdict:
    "detected", the pooled test is kept as pooled_verdict), but the fast corner hides it: the exported generator
    composed here with a = −20 stays below J_th in steady state (and above it at a = −1). The verdict over the
    sampled plants is "not detected", names the worst plant (a vertex), and the console's scenario line, the
    report's summary box and result.json say the same; the FDR requirement fails on the worst sampled plant
    (exit 1), and with fdr_on: nominal it is met with the worst plant named in the status."""
    res = CliRunner().invoke(main, ["design", write_spec(_hidden_corner()), "--out", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    a = result["assessment"]
    v = a["uncertainty"]["verdict"]["process_step"]
    assert a["verdict"]["process_step"]["verdict"] == DETECTED  # on the nominal plant
    assert v["pooled_verdict"] == DETECTED and v["verdict"] == NOT_DETECTED, v
    assert v["fdr_worst"] == 0.0 and v["worst_plant"] == 1 and 0 < v["plants_detected"] < v["plants"] == 50
    assert v["over_plants"] == (f"detected on {v['plants_detected']} of 50 sampled plants (worst FDR 0 at plant 1)")
    per = a["uncertainty"]["scenarios"]["process_step"]["fdr_per_plant"]
    assert per[1] == 0.0 and per[0] == 1.0 and sum(p == 1.0 for p in per) >= v["plants_detected"]
    exported = json.loads(CliRunner().invoke(main, ["export", write_spec(_hidden_corner(), "again"), "--json"]).output)
    th = result["threshold"]["value"]
    assert _steady_J(exported, -20.0, 4.0) < th < _steady_J(exported, -1.0, 4.0), th
    line = next(x for x in res.output.splitlines() if x.strip().startswith("process_step"))
    assert v["over_plants"] in line
    box = (tmp_path / "r" / "report.md").read_text().split("\n\n")[1]
    assert f"process_step {v['over_plants']}" in box and "0 on every sampled plant" in box
    assert "**Requirements: not met: fdr[process_step][worst sampled plant] >= 0.99 (achieved 0)" in box
    assert next(i for i in result["requirements"] if i["what"] == "fdr[process_step][worst sampled plant]")["met"] \
        is False
    res = CliRunner().invoke(main, ["design", write_spec(_hidden_corner("nominal"), "nominal"), "--json"])
    assert res.exit_code == 0, res.output
    status = json.loads(res.output)["requirements_qualified"]
    assert status == [f"fdr[process_step] is checked on the nominal plant only (requirements.fdr_on: nominal): on "
                      f"the 50 plants sampled from the declared uncertainty the worst plant's FDR is 0 < 0.99 (plant 1; "
                      f"pooled FDR {a['uncertainty']['fdr']['process_step']:.3g})"]


# ---- requirement status -------------------------------------------------------------------------------

def _small_spec(**sections) -> dict:
    return small_spec("small", **sections)


def test_no_requirements_declared_is_never_met(write_spec, tmp_path):
    from fdi_cli.batch import run_one, summary_table

    path = write_spec(_small_spec())
    res = CliRunner().invoke(main, ["design", path, "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output  # nothing failed
    assert "requirements: no requirements declared" in res.output
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["requirements_declared"] is False and result["requirements_met"] is True
    md = (tmp_path / "r" / "report.md").read_text()
    assert "**Requirements: no requirements declared.**" in md and "Requirements: met" not in md
    assert "Requirements: no requirements declared" in (tmp_path / "r" / "report.html").read_text()
    assert result["assessment"]["verdict"]["s1"]["verdict"] == DETECTED
    row = run_one(path, str(tmp_path / "batch"), None)
    line = next(ln for ln in summary_table([row]).splitlines() if ln.startswith("small"))
    assert " none " in line and " ok " not in line


def test_declared_and_met_says_met(write_spec, tmp_path):
    res = CliRunner().invoke(main, ["design", write_spec(_small_spec(requirements={"fdr": 0.9})), "--out",
                                    str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "requirements: met" in res.output
    assert "**Requirements: met.**" in (tmp_path / "r" / "report.md").read_text()


def test_a_benchmark_without_its_requirements_says_so(tmp_path):
    from fdi_cli.spec import load_spec

    src = load_spec("dc_motor").file
    with open(src, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    data.pop("requirements")
    data["simulation"]["runs"] = 20
    p = tmp_path / "dc_motor.yaml"
    p.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(main, ["design", str(p), "--out", str(tmp_path / "r"), "--json"])
    result = json.loads(res.stdout)
    assert result["requirements_declared"] is False and result["requirements"] == []
    assert res.exit_code == 0


def _result_json(path, method=None) -> dict:
    """The result JSON of ``fdi design PATH [--method METHOD] --json``, built in-process as the command builds it
    (run_design, result_json, finite_json) but without the report's figures, for the checks that read only the JSON
    (the figures are most of a small design's time); the command itself runs in the other tests of this file."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.report.jsonout import finite_json, result_json
    from fdi_cli.spec import load_spec

    return json.loads(json.dumps(finite_json(result_json(run_design(load_spec(path), method=method))),
                                 allow_nan=False))


# ---- FAR 1 and structural zeros ---------------------------------------------------------------------------

def test_a_threshold_forced_to_zero_detects_nothing(write_spec):
    """Norm threshold × 1e-12: every fault-free run alarms (FAR 1), so no fault is "detected", although every
    faulty run alarms too."""
    spec = _small_spec(evaluation={"function": "rms", "window": 0.5, "threshold": {"method": "norm", "margin": 1e-12}})
    result = _result_json(write_spec(spec))
    a = result["assessment"]
    assert a["far"] == 1.0
    assert all(v["verdict"] == NOT_DETECTED for v in a["verdict"].values()), a["verdict"]
    assert any("does not separate the fault-free runs" in w for w in result["warnings"])


def test_a_decoupled_fault_is_not_detectable_by_this_design(write_spec, tmp_path):
    """A process fault entering like the disturbance, with a UIO that decouples the disturbance: the fault is
    decoupled as well, whatever a simulation shows."""
    rng = np.random.default_rng(7)
    plant = random_plant(rng, 3, 2, 1, kd=1, kf=1, domain="continuous", ts=0.05, bound_kind="l2", bound=1.0,
                         fault_kinds=["process"])
    spec = plant_spec_dict(plant, "decoupled", "uio", evaluation={"function": "rms", "window": 0.5},
                           simulation={"duration": 10.0, "runs": 20, "seed": 3, "scenarios": [
                               {"name": "s1", "fault": "f1", "shape": "step", "start": 5.0, "magnitude": 10.0}]})
    spec["faults"][0]["B"] = spec["disturbances"][0]["B"]
    spec["faults"][0]["D"] = spec["disturbances"][0]["D"]
    res = CliRunner().invoke(main, ["design", write_spec(spec), "--out", str(tmp_path / "r"), "--json"])
    result = json.loads(res.stdout)
    assert result["design"]["indices"]["sensitive_to"]["f1"] is False, res.output
    assert result["assessment"]["verdict"]["s1"]["verdict"] == NOT_DETECTABLE
    assert res.exit_code == 1  # the implicit detectable[f1] item fails
    item = next(i for i in result["requirements"] if i["what"] == "detectable[f1]")
    assert item["achieved"] is None and item["achieved_text"] == "R_f = 0"  # achieved: numbers or null, never text
    assert "| detectable[f1] | R_f != 0 | R_f = 0 | no |" in (tmp_path / "r" / "report.md").read_text()


# ---- threshold floor and --method label ----------------------------------------------------------------------

def test_declared_floor_and_rounding_level(write_spec, tmp_path):
    """An exactly decoupled noise-free design: the threshold is at rounding level (warned); a declared floor
    lifts it (the report says the floor applies) and the warning goes."""
    rng = np.random.default_rng(7)
    plant = random_plant(rng, 3, 2, 1, kd=1, kf=1, domain="continuous", ts=0.05, bound_kind="l2", bound=1.0,
                         fault_kinds=["sensor"])
    sim = {"duration": 10.0, "runs": 20, "seed": 3, "input": {"kind": "step", "value": [1.0]},
           "scenarios": [{"name": "s1", "fault": "f1", "shape": "step", "start": 5.0, "magnitude": 1.0}]}
    spec = plant_spec_dict(plant, "exact", "uio", evaluation={"function": "rms", "window": 0.5}, simulation=sim)
    res = CliRunner().invoke(main, ["design", write_spec(spec), "--out", str(tmp_path / "r"), "--json"])
    result = json.loads(res.stdout)
    th = result["threshold"]
    assert th["at_rounding_level"] is True and th["value"] < 1e-9, th
    assert any("at rounding level" in w for w in result["warnings"])
    spec["evaluation"]["threshold"] = {"method": "norm", "floor": 1e-3}
    res = CliRunner().invoke(main, ["design", write_spec(spec, "floored"), "--out", str(tmp_path / "f"), "--json"])
    result = json.loads(res.stdout)
    th = result["threshold"]
    assert th["value"] == 1e-3 and th["floor"] == {"declared": 1e-3, "applied": True}
    assert th["at_rounding_level"] is False and not any("at rounding level" in w for w in result["warnings"])
    assert "the floor applies" in (tmp_path / "f" / "report.md").read_text()


def test_method_override_relabels_the_design(write_spec):
    spec = _small_spec()
    spec["design"] = {"method": "fdf", "name": "my_fdf"}
    path = write_spec(spec)
    d = _result_json(path, method="parity")["design"]  # what --method passes on to run_design
    assert d["label"] == d["method"] == "parity", d
    assert _result_json(path)["design"]["label"] == "my_fdf"


def test_a_nominal_only_far_requirement_is_qualified_when_the_sampled_plants_exceed_it(tmp_path):
    """inverted_pendulum with the printed (3.59) read as a norm bound (σ_max(Δ) ≤ 1.7221, most sampled loops
    unstable) and far_on: nominal: its sampled plants alarm, the status must say so."""
    from click.testing import CliRunner

    from fdi_cli.cli import main
    from fdi_cli.report.status import requirement_status
    from fdi_cli.spec import BENCHMARK_DIR

    data = yaml.safe_load((BENCHMARK_DIR / "inverted_pendulum.yaml").read_text())
    data["uncertainty"] = {"norm_bounded": {"E": [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                                            "G": [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
                                            "H": [[0.0], [3.2], [0.0]], "J": [[0.0], [3.2], [0.0]], "bound": 1.7221}}
    data["requirements"]["far_on"] = "nominal"
    data["requirements"]["fdr_on"] = "nominal"  # the unstable sampled loops miss faults too: kept as qualifications
    path = tmp_path / "inverted_pendulum.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))  # the definitions are read in order
    res = CliRunner().invoke(main, ["design", str(path), "--runs", "20", "--out", str(tmp_path / "r"), "--json"])
    data = json.loads(res.stdout)
    assert data["assessment"]["far_uncertain"]["far"] > 0
    assert not any(i["what"] == "far[sampled plants]" for i in data["requirements"])
    assert data["requirements_qualified"] and "nominal plant only" in data["requirements_qualified"][0]
    status = requirement_status(data)
    assert status.startswith("met, but the FAR requirement is checked on the nominal plant only")
    assert re.search(r"on the \d+ plants sampled from the declared uncertainty the FAR is", status)
    assert status in (tmp_path / "r" / "report.md").read_text()
    plain = {**data, "requirements_qualified": []}
    assert requirement_status(plain) == "met"


def _scalar_spec(a: float) -> dict:
    return {"fdi": 1, "name": "scalar", "plant": {"domain": "continuous", "ts": 0.1, "A": [[a]], "B": [[1.0]],
                                                   "C": [[1.0]]},
            "disturbances": [{"name": "d", "B": [0.1], "D": [0.0], "bound": {"l2": 1.0}}],
            "faults": [{"name": "s", "kind": "sensor", "output": "y1"}],
            "design": {"method": "fdf", "options": {"poles": [-60.0]}},
            "evaluation": {"function": "rms", "window": 2.0, "threshold": {"method": "norm"}},
            "simulation": {"duration": 20.0, "input": {"kind": "step", "value": [1.0]}, "runs": 10,
                           "scenarios": [{"name": "offset", "fault": "s", "shape": "step", "start": 10.0,
                                          "magnitude": 0.5}]}}


def test_a_diverging_simulation_is_reported_as_such(write_spec, tmp_path):
    """An open-loop unstable plant simulated open loop (A = 50): the states overflow. The result must say that
    the simulation diverged and fail (exit 1), not present FAR 1 as a property of the design."""
    from click.testing import CliRunner

    from fdi_cli.cli import main

    res = CliRunner().invoke(main, ["design", write_spec(_scalar_spec(50.0)), "--out", str(tmp_path / "r"), "--json"])
    assert res.exit_code == 1, res.output
    data = json.loads(res.stdout)
    assert "non-finite" in data["assessment"]["divergence"]["reason"]
    assert any(i["what"] == "simulation" and not i["met"] for i in data["requirements"])
    assert any("the simulation diverges" in w for w in data["warnings"])
    assert "the simulation diverges" in (tmp_path / "r" / "report.md").read_text()
    # mildly unstable (A = 0.3): the observer-based residual stays bounded, nothing diverges
    res = CliRunner().invoke(main, ["design", write_spec(_scalar_spec(0.3), "mild"), "--out", str(tmp_path / "m"),
                                    "--json"])
    assert res.exit_code == 0, res.output
    assert "divergence" not in json.loads(res.stdout)["assessment"]


def test_divergence_by_growth_on_an_unstable_installation():
    from fdi_cli.numerics.statespace import SS
    from fdi_cli.simulate.montecarlo import Runs, divergence

    t = np.arange(100) * 0.1
    grow = np.exp(1.0 * t)[:, None]  # e^{9.9} ≈ 2e4 over the run
    unstable, stable = SS([[1.1]], [[1.0]], [[1.0]], [[0.0]], 0.1), SS([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    runs = Runs(t, grow[None], grow, np.zeros((100, 1)))
    assert "grow by" in divergence(runs, unstable)["reason"]
    assert divergence(runs, stable) is None  # growth alone, of a stable installation, is a transient
    flat = Runs(t, np.ones((1, 100, 1)), np.ones((100, 1)), np.zeros((100, 1)))
    assert divergence(flat, unstable) is None
