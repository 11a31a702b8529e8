"""The report's figures drawn on two processes (fdi_cli.report.jobs): the same files as drawn one after the other,
results in job order, and a helper's failure raised in the caller."""

import os

import pytest
from conftest import small_spec

from fdi_cli.errors import NumericsError
from fdi_cli.report.jobs import EarlyFigures, FigureProcessError, parallel_possible, run_jobs

needs_fork = pytest.mark.skipif(not parallel_possible(), reason="needs two cores and the fork start method")


def _pid_job(i):
    return lambda: (i, os.getpid())


def _gate():
    """An event the forked helper shares: the caller's first job waits at it until the helper has started the last
    job, so both processes surely work whatever the machine's load (no race against a sleep)."""
    import multiprocessing as mp

    return mp.get_context("fork").Event()


def _waits(gate, job):
    def run():
        assert gate.wait(120), "the helper never started a job"
        return job()
    return run


def _opens(gate, job):
    def run():
        gate.set()
        return job()
    return run


@needs_fork
def test_results_in_job_order_with_both_processes_working():
    # a handshake both ways: the first job (the caller's: the helper starts from the back) waits for the helper's
    # last job, which waits for the first: neither process can finish all jobs alone
    front, back = _gate(), _gate()
    jobs = [_pid_job(i) for i in range(8)]
    jobs[0], jobs[-1] = _opens(front, _waits(back, jobs[0])), _opens(back, _waits(front, jobs[-1]))
    got = run_jobs(jobs, processes=2)
    assert [i for i, _ in got] == list(range(8))
    pids = {pid for _, pid in got}
    assert os.getpid() in pids and len(pids) == 2  # the caller from the front, the helper from the back
    assert got[0][1] == os.getpid() and got[-1][1] != os.getpid()


def test_one_process_runs_them_here():
    assert run_jobs([_pid_job(i) for i in range(3)], processes=1) == [(i, os.getpid()) for i in range(3)]


def _failing():
    raise NumericsError("figure: a solver failed")


def _slow():
    return "slow"


@needs_fork
def test_an_error_in_the_helper_is_raised_in_the_caller():
    gate = _gate()
    with pytest.raises(NumericsError, match="a solver failed") as info:
        run_jobs([_waits(gate, _slow), _opens(gate, _failing)], processes=2)
    assert isinstance(info.value.__cause__, FigureProcessError)
    assert "_failing" in str(info.value.__cause__)  # the helper's traceback


@needs_fork
def test_an_error_here_stops_the_helper_and_is_raised():
    with pytest.raises(NumericsError, match="a solver failed"):
        run_jobs([_failing, _pid_job(1)], processes=2)


@needs_fork
def test_a_helper_that_dies_is_reported():
    def die():
        os._exit(7)

    gate = _gate()
    with pytest.raises(FigureProcessError, match="exit code 7"):
        run_jobs([_waits(gate, _slow), _opens(gate, die)], processes=2)


def _same_files(out, tmp_path) -> list[str]:
    """Write the report of ``out`` on one and on two processes; assert every file is the same bytes; its names."""
    from fdi_cli.report.writer import write_report

    one = write_report(out, tmp_path / "one", processes=1)
    two = write_report(out, tmp_path / "two", processes=2)
    assert one.keys() == two.keys()
    return _same_folders(tmp_path / "one", tmp_path / "two")


def _same_folders(one, two) -> list[str]:
    """Assert the two report folders hold the same files, the same bytes (result.json up to its folder's name)."""
    files = sorted(p.name for p in one.iterdir())
    assert files == sorted(p.name for p in two.iterdir())
    for name in files:
        a, b = (one / name).read_bytes(), (two / name).read_bytes()
        if name == "result.json":  # it names its folder
            a = a.replace(str(one).encode(), str(two).encode())
        assert a == b, name
    return files


@needs_fork
def test_two_processes_write_the_same_report_files(tmp_path, write_spec):
    from fdi_cli.pipeline import run_design
    from fdi_cli.spec import load_spec

    out = run_design(load_spec(write_spec(small_spec("two_procs"))))
    files = _same_files(out, tmp_path)
    assert {"evaluation_01_s1.png", "frequency.png", "rates.png", "report.html"} <= set(files)


@pytest.mark.slow
@needs_fork
def test_two_processes_write_the_same_benchmark_report(tmp_path):
    """dc_motor at 20 runs: isolability, frequency, evaluation, rates, FAR curve and the sampled-plant figures."""
    from fdi_cli.pipeline import run_design
    from fdi_cli.spec import load_spec

    files = _same_files(run_design(load_spec("dc_motor"), runs=20), tmp_path)
    assert {"uncertainty_band.png", "uncertainty_gains.png", "isolability.png", "far_curve.png"} <= set(files)


def _local_error():
    from fdi_cli.errors import EXIT_SPEC, FdiError

    class LocalError(FdiError):  # a class defined in a function cannot be pickled: it cannot travel as itself
        exit_code = EXIT_SPEC

    raise LocalError("report.formats: not a format")


@needs_fork
def test_an_error_that_cannot_travel_keeps_its_message_and_exit_code():
    from fdi_cli.errors import EXIT_SPEC

    gate = _gate()
    with pytest.raises(FigureProcessError, match="LocalError: report.formats: not a format") as info:
        run_jobs([_waits(gate, _slow), _opens(gate, _local_error)], processes=2)
    assert info.value.exit_code == EXIT_SPEC
    assert "_local_error" in str(info.value.__cause__)


def test_no_fork_while_another_thread_runs():
    """A process with another thread (a notebook kernel, a Dask worker) draws serially: a fork would copy locks the
    other thread may hold."""
    import threading

    release = threading.Event()
    t = threading.Thread(target=release.wait)
    t.start()
    try:
        assert not parallel_possible()
        assert run_jobs([lambda: os.getpid(), lambda: os.getpid()]) == [os.getpid()] * 2
    finally:
        release.set()
        t.join()


@needs_fork
def test_early_figures_first_jobs_elsewhere_later_ones_on_two_processes_in_order():
    front, back = _gate(), _gate()

    def later(payload):  # made in the early process from the payload it was sent
        jobs = [lambda i=i: (payload["tag"], i, os.getpid()) for i in range(6)]
        jobs[0], jobs[-1] = _opens(front, _waits(back, jobs[0])), _opens(back, _waits(front, jobs[-1]))
        return jobs

    with EarlyFigures(lambda: None, [_pid_job(0), _pid_job(1)], later) as early:
        first, rest = early.finish({"tag": "late"})
    assert [i for i, _ in first] == [0, 1] and {pid for _, pid in first} != {os.getpid()}
    assert [(tag, i) for tag, i, _ in rest] == [("late", i) for i in range(6)]
    pids = {pid for _, _, pid in rest}
    assert len(pids) == 2 and os.getpid() not in pids  # the early process and the helper it forked
    assert first[0][1] in pids


@needs_fork
@pytest.mark.parametrize("where", ["first", "later"])
def test_early_figures_an_error_is_raised_in_the_caller(where):
    first, later = ([_failing], []) if where == "first" else ([_pid_job(0)], [_slow, _failing])
    with EarlyFigures(lambda: None, first, lambda payload: later) as early:
        with pytest.raises(NumericsError, match="a solver failed"):
            early.finish(None)


@needs_fork
def test_early_figures_a_process_that_dies_is_reported():
    def die():
        os._exit(7)

    with EarlyFigures(lambda: None, [die], lambda payload: []) as early:
        with pytest.raises(FigureProcessError, match="exit code 7"):
            early.finish(None)


def _in_fresh_process(code: str) -> None:
    """Run ``code`` in a new interpreter: :class:`~fdi_cli.report.writer.ReportDraft` forks only while no other
    thread runs (:func:`~fdi_cli.report.jobs.parallel_possible`), and an earlier test in this worker may have
    left one (a Dask client's event loop), which would turn the draft serial and the test vacuous."""
    import subprocess
    import sys
    import textwrap

    res = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]


@needs_fork
def test_a_report_begun_before_the_assessment_writes_the_same_files(tmp_path, write_spec):
    """fdi design's way (the figures of the design drawn while it is assessed) against one process."""
    spec = write_spec(small_spec("early"))
    _in_fresh_process(f"""
        from pathlib import Path
        from fdi_cli.pipeline import run_design
        from fdi_cli.report.writer import ReportDraft, write_report
        from fdi_cli.spec import load_spec

        with ReportDraft(Path({str(tmp_path / "early")!r})) as draft:
            out = run_design(load_spec({spec!r}), before_assessment=draft.begin)
            assert draft.early is not None and draft.tmp.is_dir()
            early = write_report(out, Path({str(tmp_path / "early")!r}), draft=draft)
        assert early.keys() == write_report(out, Path({str(tmp_path / "one")!r}), processes=1).keys()
        """)
    files = _same_folders(tmp_path / "one", tmp_path / "early")
    assert {"evaluation_01_s1.png", "frequency.png", "rates.png", "report.html"} <= set(files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["early", "one", "spec.yaml"]  # no temporary folder left


@needs_fork
def test_a_report_draft_left_without_a_report_removes_its_folder_and_process(tmp_path, write_spec):
    spec = write_spec(small_spec("left"))
    _in_fresh_process(f"""
        from pathlib import Path
        from fdi_cli.pipeline import run_design
        from fdi_cli.report.writer import ReportDraft
        from fdi_cli.spec import load_spec

        try:
            with ReportDraft(Path({str(tmp_path / "out")!r})) as draft:
                run_design(load_spec({spec!r}), before_assessment=draft.begin)
                assert draft.early is not None
                raise KeyboardInterrupt
        except KeyboardInterrupt:
            pass
        assert not draft.tmp.exists() and not draft.early._proc.is_alive()
        """)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]


@needs_fork
def test_early_figures_first_jobs_not_begun_when_the_payload_comes_run_with_the_later_ones():
    """The payload announced while the first job runs (it waits for an event set 2 s after finish starts): the
    other first jobs go with the later ones onto two processes; all results in job order."""
    import threading

    gate = _gate()
    first = [_waits(gate, _pid_job(0)), _pid_job(1), _pid_job(2)]
    with EarlyFigures(lambda: None, first, lambda payload: [_pid_job(10 + i) for i in range(payload)]) as early:
        timer = threading.Timer(2.0, gate.set)
        timer.start()
        got_first, got_later = early.finish(3)
        timer.join()
    assert [i for i, _ in got_first] == [0, 1, 2] and [i for i, _ in got_later] == [10, 11, 12]
    assert got_first[0][1] != os.getpid() and os.getpid() not in {pid for _, pid in got_first + got_later}
