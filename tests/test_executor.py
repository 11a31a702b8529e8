"""The executor (fdi_cli/executor.py): --scheduler / FDI_SCHEDULER parsing, and fdi design's assessment on a Dask
LocalCluster equal to the in-process one (FAR, FDR, delays, verdicts, and under uncertainty)."""

from __future__ import annotations

import pytest

from fdi_cli.errors import UsageError
from fdi_cli.executor import ENV, LocalExecutor, current, from_scheduler, use


def test_local_is_the_default_and_env_names_the_scheduler(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert isinstance(from_scheduler(None), LocalExecutor)
    assert isinstance(from_scheduler("local"), LocalExecutor)
    monkeypatch.setenv(ENV, "nonsense")
    with pytest.raises(UsageError, match=ENV):
        from_scheduler(None)


@pytest.mark.parametrize("bad", ["local:0", "host:8786", "local:x"])
def test_an_unreadable_scheduler_is_exit_2_naming_the_option(bad):
    with pytest.raises(UsageError, match="--scheduler") as exc:
        from_scheduler(bad)
    assert exc.value.exit_code == 2


def test_use_sets_the_current_executor_for_the_block():
    ex = LocalExecutor()
    with use(ex):
        assert current() is ex
    assert current() is not ex
    assert ex.map(lambda a, b: a + b, [1, 2], [3, 4]) == [4, 6]


@pytest.mark.slow  # two designs of each benchmark, one on the session's LocalCluster of 2 workers (tests/conftest.py)
@pytest.mark.xdist_group("dask-local-cluster")
@pytest.mark.parametrize("name", ["three_tank", "dc_motor"])
def test_design_on_a_local_cluster_assesses_as_in_process(name, local_cluster):
    from fdi_cli.pipeline import run_design
    from fdi_cli.spec import load_spec

    spec = load_spec(name)
    here = run_design(spec, runs=130, seed=5).assessment
    with use(local_cluster(2)):
        there = run_design(spec, runs=130, seed=5).assessment
    for key in ("far", "false_alarm_runs", "runs", "sample_alarm_rate", "fdr", "delay", "scenarios", "verdict"):
        assert there.get(key) == here.get(key), key
    # under uncertainty the chunks give the pooled statistics and the counts per sampled plant (so the per-plant
    # spreads and the verdicts over the plants agree too); the unstable sampled installations are counted in
    # process only
    in_process_only = {"unstable_plants", "growth"}

    def pooled(d):
        if isinstance(d, dict):
            return {k: pooled(v) for k, v in d.items() if k not in in_process_only}
        return d

    for key in ("far_uncertain", "uncertainty"):
        assert pooled(there.get(key)) == pooled(here.get(key)), key
