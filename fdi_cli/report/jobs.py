"""The report's figures as independent jobs, run on two processes when the machine has two cores.

A job is a function without arguments that writes its figure files and returns its entries of the report's
figures dictionary. :func:`run_jobs` returns the results in the order of the jobs, whoever ran them: the
calling process takes jobs from the front of the list, a forked helper process from the back, until they
meet, so a long job placed last starts at once. A figure is drawn by the same code whichever process draws
it, so the files are the same bytes as when drawn one after the other (``tests/report/test_report_jobs.py``).
:class:`EarlyFigures` starts drawing sooner (``fdi design``: when the assessment starts): a process that imports
matplotlib and draws what needs only the design while the caller assesses it, then the rest with
:func:`run_jobs`; the caller's own CPU seconds then go to the assessment alone.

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
        message = recv.recv()
    except EOFError:
        helper.join()
        raise _died(helper) from None
    finally:
        recv.close()
    helper.join()
    results.update(_answer(message))
    return [results[i] for i in range(len(jobs))]


class EarlyFigures:
    """A forked process that draws while the caller goes on (the CLI: while the design is assessed).

    The process first calls ``prepare`` (imports the plotting library: its CPU seconds overlap the caller's work)
    and runs the jobs ``first``, what can be drawn already; :meth:`finish` sends it the payload the other jobs
    need (pickled through a pipe), and it runs the jobs ``later(payload)``, with those of ``first`` it had not
    begun when the payload was announced, by :func:`run_jobs`: on itself and a helper forked from it, which
    inherits the imports. Start only where :func:`parallel_possible`. A context manager: leaving it stops the
    process if it still runs.

    Parameters
    ----------
    prepare : callable
        Called first in the process, without arguments.
    first : list of callables
        Jobs run at once.
    later : callable
        ``later(payload)``: the list of the other jobs.
    """

    def __init__(self, prepare, first: list, later):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._conn, theirs = ctx.Pipe()
        self._proc = ctx.Process(target=_early_helper, args=(prepare, first, later, theirs),
                                 name="fdi report figures")
        self._proc.start()
        theirs.close()

    def finish(self, payload) -> tuple[list, list]:
        """Results of the jobs ``first`` and of the jobs ``later(payload)``, each in job order.

        Raises
        ------
        BaseException
            The exception of a job.
        FigureProcessError
            The process died without an answer, or its exception could not be sent back.
        """
        data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
        self._send(lambda: self._conn.send(("go", None)))  # a few bytes: never blocks; no first jobs begun after it
        message = self._receive()  # ("ready", None) when it waits for the payload: the send does not block then
        if message[0] != "ready":
            _answer(message)  # an exception before the payload: raised here
        self._send(lambda: self._conn.send_bytes(data))
        return _answer(self._receive())

    def _send(self, send) -> None:
        try:
            send()
        except ConnectionError:  # the process has ended: its answer, or its death, is read next
            pass

    def _receive(self):
        try:
            return self._conn.recv()
        except (EOFError, ConnectionError):
            self._proc.join()
            raise _died(self._proc) from None

    def close(self) -> None:
        """Stop the process (killed if it still runs) and close the pipe."""
        if self._proc.is_alive():
            self._proc.kill()
        self._proc.join()
        self._conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _early_helper(prepare, first: list, later, conn) -> None:
    """The process of :class:`EarlyFigures`: ``prepare()``, the ``first`` jobs until the caller says "go", then
    ("ready", None), the payload, and the first jobs left with the later ones on two processes; sends ("ok",
    (results of first, results of later)), or ("error", …) at the first exception."""

    def work():
        prepare()
        done = []
        for job in first:
            if conn.poll():  # the payload is announced: the jobs left go with the later ones, on two processes
                break
            done.append(job())
        conn.recv()  # ("go", None)
        conn.send(("ready", None))
        jobs = first[len(done):] + later(pickle.loads(conn.recv_bytes()))
        results = run_jobs(jobs)
        return done + results[:len(first) - len(done)], results[len(first) - len(done):]

    _send(conn, work)

def _died(helper) -> FigureProcessError:
    return FigureProcessError(f"the report's figure process died (exit code {helper.exitcode}) before it "
                              "finished its figures")


def _answer(message):
    """The payload of a helper's ("ok", payload) message; its exception raised again for ("error", …)."""
    status, payload = message
    if status == "error":
        exc, summary, text, code = payload
        cause = FigureProcessError(f"in the report's figure process:\n{text}", code)
        raise (exc or FigureProcessError(f"in the report's figure process: {summary}", code)) from cause
    return payload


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
    """The forked process of :func:`run_jobs`: jobs from the back."""
    _send(send, lambda: _take(jobs, bounds, front=False))


def _send(send, work) -> None:
    """Send ("ok", work()) or ("error", (exception or None, its class and message, traceback, exit code)) through
    the connection ``send`` and close it."""
    import traceback

    try:
        message = ("ok", work())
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
