"""Decision logic and assessment of fault isolation (Ding 2008, Sec. 13.1.2, Table 13.1; eqs. 13.57–13.59)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_cli.isolation.assessment import confusion, confusion_matrix, false_isolation, group_alarms
from fdi_cli.isolation.decision import (
    AMBIGUOUS,
    NO_FAULT,
    NONE,
    UNIQUE,
    SignatureTable,
    indistinguishable,
    isolable_faults,
    isolate_sequence,
    logic_in_words,
    match,
    minimal_distinguishing_columns,
)

# Example 13.1: residual i sensitive to S_i (digest §2.4)
S = [{1, 2, 3}, {1, 2, 4}, {1, 3, 4}, {2, 3, 4}, {1, 2, 5}, {1, 3, 5}, {2, 3, 5}, {1, 4, 5}, {2, 4, 5}, {3, 4, 5}]
TABLE_13_1 = np.array([
    [1, 1, 1, 0, 1, 1, 0, 1, 0, 0],
    [1, 1, 0, 1, 1, 0, 1, 0, 1, 0],
    [1, 0, 1, 1, 0, 1, 1, 0, 0, 1],
    [0, 1, 1, 1, 0, 0, 0, 1, 1, 1],
    [0, 0, 0, 0, 1, 1, 1, 1, 1, 1]])
FAULTS = tuple(f"f{i}" for i in range(1, 6))


def table131():
    return SignatureTable.from_subsets(FAULTS, [{f"f{j}" for j in s} for s in S])


def test_table_13_1_from_subsets():
    t = table131()
    assert t.matrix.tolist() == TABLE_13_1.tolist()
    assert all(isolable_faults(t).values())
    # r1..r5 alone isolate all 5 faults under the single-fault assumption (digest §2.4)
    sub = t.restricted(range(5))
    rows = ["".join(map(str, r)) for r in sub.matrix.tolist()]
    assert rows == ["11101", "11011", "10110", "01110", "00001"]
    assert all(isolable_faults(sub).values())
    cols = minimal_distinguishing_columns(t)
    assert cols is not None and len(cols) <= 5
    assert all(isolable_faults(t.restricted(cols)).values())


def test_three_simultaneous_faults_fire_everything_and_are_ambiguous():
    t = table131()
    b = np.ones(10, bool)
    d = match(b, t, max_faults=3)
    assert d.status == AMBIGUOUS
    assert ("f1", "f2", "f3") in d.candidates and ("f2", "f3", "f4") in d.candidates


def test_match_outcomes_dos_gos():
    dos = SignatureTable(("f1", "f2", "f3"), ("r1", "r2", "r3"), np.eye(3, dtype=int))
    gos = SignatureTable(("f1", "f2", "f3"), ("r1", "r2", "r3"), 1 - np.eye(3, dtype=int))
    assert match([0, 1, 0], dos).isolated == ("f2",)
    assert match([0, 0, 0], dos).status == NO_FAULT
    assert match([1, 1, 0], dos).status == NONE  # two faults: not a single-fault pattern
    assert match([1, 1, 0], dos, max_faults=2).isolated == ("f1", "f2")  # DOS separates simultaneous faults
    assert match([0, 1, 1], gos).isolated == ("f1",)
    assert match([1, 1, 1], gos, max_faults=2).status == AMBIGUOUS  # GOS: two faults fire all (13.57)
    assert any("⇒ f1" in line for line in logic_in_words(gos))


def test_identical_rows_are_never_named(rng):
    """Random tables and random alarm sequences: a unique decision never names a fault whose row
    equals another's (the table cannot distinguish them)."""
    for _ in range(300):
        k, G = rng.integers(2, 6), rng.integers(1, 5)
        M = rng.integers(0, 2, (k, G))
        if rng.random() < 0.5:
            M[1] = M[0]
        t = SignatureTable(tuple(f"f{i}" for i in range(k)), tuple(f"r{i}" for i in range(G)), M)
        bad = {f for cls in indistinguishable(t) for h in cls for f in h}
        a = rng.random((20, G)) < 0.2
        tr = isolate_sequence(a, t)
        if tr.final.status == UNIQUE:
            assert not (set(tr.final.isolated) & bad)
            # the isolated fault's row is the latched pattern
            assert t.row(tr.final.isolated[0]) == tuple(int(x) for x in np.any(a, axis=0))


def test_isolation_time_and_confusion():
    t_grid = np.arange(0, 10, 0.1)
    gos = SignatureTable(("f1", "f2", "f3"), ("r1", "r2", "r3"), 1 - np.eye(3, dtype=int))
    N = t_grid.size
    a = np.zeros((4, N, 3), bool)
    a[0, 52:, 1] = True
    a[0, 55:, 2] = True  # correct, isolated at t = 5.5
    a[1, 60:, 0] = True
    a[1, 60:, 2] = True  # wrong: f2
    a[2, 60:, :] = True  # none (all fire, single-fault)
    # run 3: missed
    st = confusion(a, gos, "f1", t_grid, 5.0)
    assert st["counts"] == {"correct": 1, "wrong": 1, "ambiguous": 0, "no_match": 1, "missed": 1}
    assert st["isolation_delay_mean"] == pytest.approx(0.5)
    assert st["detection_delay_mean"] == pytest.approx(np.mean([0.2, 1.0, 1.0]))
    cm = confusion_matrix([st], gos.faults)
    row = dict(zip(cm["columns"], cm["rates"][0]))
    assert row["f1"] == 0.25 and row["f2"] == 0.25 and row["no match"] == 0.25 and row["none fired"] == 0.25
    ff = false_isolation(np.zeros((3, N, 3), bool), gos)
    assert ff["false_alarm_rate"] == 0.0 and ff["decisions"] == {"no fault": 3}


def test_group_alarms_per_group_threshold():
    r = np.zeros((1, 5, 3))
    r[0, 3:, 0] = 2.0
    r[0, 4:, 2] = 0.5
    a = group_alarms(r, [(0,), (1, 2)], [1.0, 0.4], lambda x: np.sqrt((x ** 2).sum(axis=2)))
    assert a[0, :, 0].tolist() == [False, False, False, True, True]
    assert a[0, :, 1].tolist() == [False, False, False, False, True]


def test_plots_write_files(tmp_path):
    from fdi_cli.report.isolation_plots import estimate_plot, residual_grid, signature_heatmap, weighting_plot

    t = np.linspace(0, 1, 50)
    tab = table131()
    assert (tmp_path / "h.png").name in signature_heatmap(tmp_path / "h.png", tab)
    residual_grid(tmp_path / "g.png", t, {"f1 injected": np.ones((50, 2)), "f2 injected": np.zeros((50, 2))},
                  [0.5, 0.5], ["r1", "r2"])
    estimate_plot(tmp_path / "e.png", t, np.ones((50, 1)), np.ones((50, 1)), ["f1"])
    om = np.logspace(-1, 1, 20)
    weighting_plot(tmp_path / "w.png", om, 1 / (1j * om + 1), 0.9 / (1j * om + 1))
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("h.png", "g.png", "e.png", "w.png"))


def test_assess_bank_pipeline_hook():
    """assess_bank on the vehicle benchmark with the DOS: per-group simulation thresholds (Bonferroni),
    scenarios isolated (the spec's noise makes it stochastic; only structure and sanity are asserted)."""
    from pathlib import Path

    from fdi_cli.design.isolation.banks import BANK_OPTIONS, design_dos
    from fdi_cli.evaluation.functions import evaluate
    from fdi_cli.isolation.assessment import assess_bank, quantile_group_thresholds
    from fdi_cli.model.internal import internal_form
    from fdi_cli.model.options import validate_options
    from fdi_cli.pipeline import DesignOutcome
    from fdi_cli.simulate.montecarlo import SimulationSetup, fault_free_runs, window_samples
    from fdi_cli.spec import load_spec

    spec = load_spec(Path(__file__).resolve().parents[3] / "specs" / "benchmarks" / "vehicle_lateral.yaml")
    plant = spec.plant
    res = design_dos(plant, validate_options(BANK_OPTIONS, {"poles": [-6.0, -8.0]}, "design", None))
    outcome = DesignOutcome("dos", res, internal_form(plant, res.generator.system), plant)
    sim = dict(spec.simulation)
    setup = SimulationSetup(plant, spec.controller, res.generator.system, sim, 40, 1, plant.ts)
    base, asm, exo = fault_free_runs(setup, stream=1)
    nw = window_samples(spec.evaluation.get("window"), plant.ts)
    ind = fault_free_runs(SimulationSetup(plant, spec.controller, res.generator.system, sim, 400, 1, plant.ts), 2)[0]
    ths = quantile_group_thresholds(ind.r, res.generator.groups, lambda r: evaluate(r, "rms", nw), 0.05)
    out = assess_bank(spec, outcome, setup, base, asm, exo, lambda i, g: ths[i]["value"])
    assert out["signature_table"]["matrix"] == [[1, 0], [0, 1], [1, 1]]
    assert set(out["scenarios"]) == {sc["name"] for sc in sim["scenarios"]}
    cm = out["confusion_matrix"]
    assert cm["columns"][:3] == ["f1", "f2", "f3"]
    for row in cm["rates"]:
        assert abs(sum(row) - 1) < 1e-12
    # with the benchmark's process noise (steering, Example 7.1) the a_y offset is often missed; when
    # the logic names a fault it is mostly the right one
    st = out["scenarios"]["lat_acc_offset_2"]
    assert sum(st["counts"].values()) == st["runs"] == 40
    assert st["counts"]["correct"] > st["counts"]["wrong"]
    assert out["fault_free"]["runs"] == 40
