"""The report's figures as independent jobs, run on two processes when the machine has two cores.

A job is a function without arguments that writes its figure files and returns its entries of the report's
figures dictionary. :func:`run_jobs` returns the results in the order of the jobs, whoever ran them: the
calling process takes jobs from the front of the list, a forked helper process from the back, until they
meet, so a long job placed last starts at once. A figure is drawn by the same code whichever process draws
it, so the files are the same bytes as when drawn one after the other (``tests/report/test_report_jobs.py``).

An exception of a job in the helper is raised again in the caller (the helper's traceback chained as its
cause); a helper that dies without answering is reported as such. Serial where a fork is not possible, not
useful or not safe: one core, no ``fork`` start method, inside a daemonic process (``fdi batch`` workers, which
already run several specs side by side), or a process with other threads running (a notebook kernel, a Dask
worker: a fork copies locks those threads may hold).
"""

from __future__ import annotations

import os
import pickle

from fdi_cli.errors import EXIT_NUMERICS, FdiError


class FigureProcessError(FdiError):
    """The helper process died, or failed with an exception that cannot be sent back as itself: the message says
    which, and the exit code is the original exception's (exit 3 when it had none)."""

    def __init__(self, message: str, exit_code: int = EXIT_NUMERICS):
        self.exit_code = exit_code
        super().__init__(message)


def parallel_possible() -> bool:
    """True when a second process can draw: two cores available, ``fork`` start method, not a daemon, no other
    thread running."""
    import multiprocessing as mp
    import threading

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return (cores >= 2 and "fork" in mp.get_all_start_methods() and not mp.current_process().daemon
            and threading.active_count() == 1)


def run_jobs(jobs: list, processes: int | None = None) -> list:
    """Results of ``jobs`` (functions without arguments), in their order.

    Parameters
    ----------
    jobs : list of callables
        Each writes its files and returns a (picklable) result.
    processes : int, optional
        1: run them here, one after the other; 2: the caller and one forked helper process; None: 2 when
        :func:`parallel_possible`, else 1.

    Returns
    -------
    list
        ``[job() for job in jobs]``.

    Raises
    ------
    BaseException
        The first exception of a job run here, else the exception of a job run in the helper.
    FigureProcessError
        The helper died without an answer, or its exception could not be sent back.
    """
    if processes is None:
        processes = 2 if parallel_possible() else 1
    if processes < 2 or len(jobs) < 2:
        return [job() for job in jobs]
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    bounds = ctx.Array("i", [0, len(jobs)])  # [next from the front, one past the next from the back]
    recv, send = ctx.Pipe(duplex=False)
    helper = ctx.Process(target=_helper, args=(jobs, bounds, send), name="fdi report figures")
    helper.start()
    send.close()
    try:
        results = _take(jobs, bounds, front=True)
    except BaseException:
        helper.kill()
        helper.join()
        recv.close()
        raise
    try:
        status, payload = recv.recv()
    except EOFError:
        helper.join()
        raise FigureProcessError(f"the report's figure process died (exit code {helper.exitcode}) before it "
                                 "finished its figures") from None
    finally:
        recv.close()
    helper.join()
    if status == "error":
        exc, summary, text, code = payload
        cause = FigureProcessError(f"in the report's figure process:\n{text}", code)
        raise (exc or FigureProcessError(f"in the report's figure process: {summary}", code)) from cause
    results.update(payload)
    return [results[i] for i in range(len(jobs))]


def _take(jobs: list, bounds, front: bool) -> dict:
    """Run jobs from one end of the shared ``bounds`` until the two ends meet: index → result."""
    done = {}
    while True:
        with bounds.get_lock():
            if bounds[0] >= bounds[1]:
                return done
            if front:
                i = bounds[0]
                bounds[0] = i + 1
            else:
                i = bounds[1] - 1
                bounds[1] = i
        done[i] = jobs[i]()


def _helper(jobs: list, bounds, send) -> None:
    """The forked process: jobs from the back; sends ("ok", results) or ("error", (exception or None, its class
    and message, traceback, exit code))."""
    import traceback

    try:
        message = ("ok", _take(jobs, bounds, front=False))
    except BaseException as exc:  # noqa: BLE001  # boundary: the forked process sends any exception to the caller, which raises it again
        error = [exc, f"{exc.__class__.__name__}: {exc}", traceback.format_exc(), getattr(exc, "exit_code", EXIT_NUMERICS)]
        try:
            pickle.loads(pickle.dumps(exc))
        except (pickle.PicklingError, TypeError, AttributeError):  # e.g. an __init__ with other arguments
            error[0] = None
        message = ("error", tuple(error))
    try:
        send.send(message)
    except (pickle.PicklingError, TypeError, AttributeError):
        send.send(("error", (None, "its figure entries could not be sent back", "", EXIT_NUMERICS)))
    finally:
        send.close()
