"""Where independent work units run: in this process (``local``) or on a Dask cluster (``dask``).

A work unit is a picklable function and its arguments: a chunk of Monte Carlo runs
(:mod:`fdi_cli.simulate.chunked`), one spec of a batch (:mod:`fdi_cli.batch`), one point of a sweep. fdi does
not schedule, move data or retry itself: :class:`DaskExecutor` hands the units to ``dask.distributed``, which
does all three. The units' results never depend on where they ran (the random streams of a chunk are fixed by
the run indices, :func:`fdi_cli.simulate.montecarlo.run_block_rng`).

The scheduler is named by ``--scheduler`` or the environment variable :data:`ENV`:

* ``local`` (or nothing): this process; ``fdi batch`` keeps its process pool (``--jobs``);
* ``local:N``: a Dask ``LocalCluster`` of N single-threaded worker processes started for the command;
* ``tcp://host:8786`` (any address ``dask.distributed.Client`` accepts): an existing cluster.

Dask is an optional dependency (``pip install fdi-cli[dask]``), imported only when a Dask scheduler is named.
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager

from fdi_cli.errors import UsageError

#: environment variable naming the scheduler when ``--scheduler`` is not given
ENV = "FDI_SCHEDULER"
_LOCAL_N = re.compile(r"local:(\d+)\Z")
_UNIT = "fdi-unit"  # the worker resource of a LocalCluster: one exclusive task per worker


class LocalExecutor:
    """Every unit in this process, one after the other, in order."""

    name = "local"
    distributed = False

    def map(self, fn, *iterables) -> list:
        return [fn(*args) for args in zip(*iterables)]

    def close(self) -> None:
        return None


class DaskExecutor:
    """Units as Dask tasks on a ``dask.distributed`` client (a LocalCluster of ``workers`` processes, or the
    cluster at ``address``)."""

    distributed = True

    def __init__(self, address: str | None = None, workers: int | None = None, where: str = "--scheduler"):
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise UsageError(f"{where}: Dask is not installed; pip install 'fdi-cli[dask]'") from None
        self.cluster = None
        if workers is not None:
            # a spec that kills its worker is that spec's failure (as fdi batch's process pool), not retried
            # on the next worker; workers may fork (fdi batch --timeout runs each spec in a child process)
            with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                  "distributed.worker.daemon": False}):
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=40, resources={_UNIT: 1})
            self.client = Client(self.cluster)
            self.name = f"local:{workers}"
        else:
            try:
                self.client = Client(address, timeout=10)
            except OSError as exc:
                raise UsageError(f"{where}: cannot reach the Dask scheduler at {address}: {exc}") from None
            self.name = address

    def map(self, fn, *iterables) -> list:
        """``[fn(*args) for args in zip(*iterables)]`` as Dask tasks, results in order (an error in a task is
        raised here, as in :class:`LocalExecutor`). An argument that is one object for every task (a Monte Carlo
        task description) is sent to the workers once."""
        columns = []
        for it in iterables:
            it = list(it)
            if len(it) > 1 and all(x is it[0] for x in it):
                shared = self.client.scatter(it[0], broadcast=True, hash=False)
                it = [shared] * len(it)
            columns.append(it)
        futures = self.client.map(fn, *columns, pure=False)
        return self.client.gather(futures)

    def submit(self, fn, *args, exclusive: bool = False):
        """One task; ``exclusive``: on a LocalCluster, a worker holds no other exclusive task meanwhile (not even
        queued), so that a worker lost while running it loses that task only."""
        resources = {_UNIT: 1} if exclusive and self.cluster is not None else None
        return self.client.submit(fn, *args, pure=False, resources=resources)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def from_scheduler(scheduler: str | None, where: str = "--scheduler"):
    """The executor a ``--scheduler`` value (or, when None, :data:`ENV`) names.

    Parameters
    ----------
    scheduler : ``None``, ``"local"``, ``"local:N"`` (N ≥ 1) or a Dask scheduler address (``tcp://host:port``,
        ``tls://…``, ``inproc://…``).
    where : the option the value came from, for messages.

    Returns
    -------
    LocalExecutor or DaskExecutor (close it when done, or use :func:`use`).

    Raises
    ------
    UsageError
        (exit 2) an unreadable value, Dask not installed, or a scheduler that cannot be reached.
    """
    if scheduler is None:
        scheduler, where = os.environ.get(ENV) or None, ENV
    if scheduler is None or scheduler.strip() in ("", "local"):
        return LocalExecutor()
    text = scheduler.strip()
    m = _LOCAL_N.match(text)
    if m:
        n = int(m.group(1))
        if n < 1:
            raise UsageError(f"{where}: local:N needs N ≥ 1 workers, got {text!r}")
        return DaskExecutor(workers=n, where=where)
    if "://" not in text:
        raise UsageError(f"{where}: expected local, local:N or a Dask scheduler address such as "
                         f"tcp://host:8786, got {text!r}")
    return DaskExecutor(address=text, where=where)


_current = [LocalExecutor()]


def current():
    """The executor of the running command (:func:`use`); :class:`LocalExecutor` outside one."""
    return _current[-1]


@contextmanager
def use(executor):
    """``with use(ex):`` makes ``ex`` the :func:`current` executor inside the block (and closes it after)."""
    _current.append(executor)
    try:
        yield executor
    finally:
        _current.pop()
        executor.close()
