"""Running campaign tasks on a Dask cluster, or one by one in this process.

``open_engine(workers, scheduler=None)`` gives an engine with one interface, whatever runs the
tasks: ``submit(fn, item, name)`` queues ``fn(item)``, ``completed(block)`` yields
``(item, result, error)`` as tasks finish (``error``: the exception a task raised, or that lost
it, e.g. a worker process that died; None otherwise), ``pending`` counts the unfinished ones, and
``close()`` cancels what is left. Closing is also what leaving the ``with`` block does, on a
``KeyboardInterrupt`` too, so Ctrl-C stops the cluster and keeps whatever the tasks already wrote.

* ``workers == 1`` and no scheduler: ``InProcess``, no Dask at all. Tasks run in this process in
  the order submitted, so the run is deterministic and a debugger or a profiler sees every case.
* otherwise ``DaskEngine``: a ``distributed.LocalCluster`` of ``workers`` processes with one thread
  each (the simulator and the numba kernels hold the GIL; processes are what scale), no dashboard,
  logs below CRITICAL silenced, workers that leave Ctrl-C to the client (``dask_setup``); or,
  with ``scheduler`` (an address such as ``tcp://host:8786``), a client of that existing cluster,
  which may span any number of machines. Each task is one future; results stream back through
  ``distributed.as_completed`` as they finish.

A task on another machine reads and writes the files its item names, so with a scheduler the
output folder must be at the same absolute path on every worker (a shared filesystem).
"""

from __future__ import annotations

import contextlib
import logging
import signal
import uuid
from collections import deque

from mcdpr_sim.robot.errors import InputError

#: s; how long to try reaching a scheduler before saying it is unreachable (a refused
#: connection is retried until then: a scheduler that is starting up answers within it).
CONNECT_TIMEOUT_S = 10.0


class SchedulerUnreachable(InputError):
    """No Dask scheduler answered at the address given (the message names it and the fix)."""


def _unreachable(address: str, exc: BaseException, timeout_s: float) -> SchedulerUnreachable:
    why = " ".join(str(exc).split()) or type(exc).__name__
    return SchedulerUnreachable(f"--scheduler {address!r}: no Dask scheduler answered within {timeout_s:g} s ({why}); "
                                "start a scheduler with `dask scheduler` (and workers with `dask worker ADDRESS`) "
                                "or omit --scheduler to use this machine's cores")


def connect(address: str, timeout_s: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``address``; ``SchedulerUnreachable`` if none answers
    within ``timeout_s`` (default ``CONNECT_TIMEOUT_S``)."""
    from distributed import Client

    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:   # refused, timed out, not an address
        raise _unreachable(address, exc, timeout_s) from None


def check_scheduler(address: str, timeout_s: float | None = None) -> int:
    """Reach the scheduler at ``address`` and hang up; returns its worker count (0: none yet).
    Raises ``SchedulerUnreachable`` (the command line checks before it starts anything)."""
    client = connect(address, timeout_s)
    try:
        return len(client.scheduler_info().get("workers", {}))
    finally:
        client.close()


def dask_setup(worker) -> None:
    """Preload of a LocalCluster's worker processes: they ignore SIGINT. Ctrl-C reaches every process
    of the terminal's process group; the client alone handles it, by closing the cluster, instead
    of each worker dying on its own with a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class InProcess:
    """Tasks run in this process, one at a time, in the order submitted (``completed`` runs the next)."""

    description = "in-process"

    def __init__(self):
        self._queue: deque = deque()

    @property
    def pending(self) -> int:
        return len(self._queue)

    def submit(self, fn, item, name: str = "task") -> None:
        self._queue.append((fn, item))

    def completed(self, block: bool = True):
        """Run the next task (even when ``block`` is False: this process is the only worker)."""
        if self._queue:
            fn, item = self._queue.popleft()
            yield item, fn(item), None       # fn's own exceptions propagate: in-process, a bug is a traceback

    def close(self) -> None:
        self._queue.clear()


class DaskEngine:
    """Tasks as futures on a LocalCluster of ``workers`` processes, or on the cluster at ``scheduler``."""

    def __init__(self, workers: int, scheduler: str | None = None):
        from distributed import Client, LocalCluster, as_completed

        self.cluster = None
        if scheduler is None:
            # preload: each worker process runs dask_setup below when it starts. The scheduler's HTTP
            # server (health, metrics) starts even without a dashboard: on a free port, not on 8787,
            # which another cluster on this machine may hold. Logs below CRITICAL silenced: what goes
            # wrong in a task comes back with its result, and closing a cluster mid-task (Ctrl-C) logs
            # heartbeat tracebacks at ERROR that say nothing about the campaign.
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                                        silence_logs=logging.CRITICAL, preload=[__name__])
            try:
                self.client = Client(self.cluster, set_as_default=False)
            except BaseException:
                self.cluster.close()
                raise
            self.description = f"LocalCluster of {workers} worker processes"
        else:
            self.client = connect(scheduler)
            n = len(self.client.scheduler_info().get("workers", {}))
            self.description = f"the Dask cluster at {scheduler} ({n} workers when it started)"
        self._done = as_completed(loop=self.client.loop)
        self._items: dict = {}              # future key -> (future, item)

    @property
    def pending(self) -> int:
        return len(self._items)

    def submit(self, fn, item, name: str = "task") -> None:
        # pure=False: a task is run for its side effect (the cache file) as well as its result, and
        # hashing the item to deduplicate would cost more than it saves.
        f = self.client.submit(fn, item, key=f"{name}-{uuid.uuid4().hex[:8]}", pure=False)
        self._items[f.key] = (f, item)
        self._done.add(f)

    def completed(self, block: bool = True):
        """Yield the tasks finished so far (waiting for one first if ``block``)."""
        if self._done.is_empty() and not self._done.has_ready():
            return
        for f in self._done.next_batch(block=block):
            _, item = self._items.pop(f.key)
            try:
                result, error = f.result(), None
            except Exception as exc:           # the task raised, or its worker died (KilledWorker)
                result, error = None, exc
            f.release()                        # the result is in hand: the cluster may forget it
            yield item, result, error

    def close(self) -> None:
        """Cancel the unfinished tasks, close the client and the LocalCluster (its processes end)."""
        futures = [f for f, _ in self._items.values()]
        self._items.clear()
        with contextlib.suppress(Exception):   # a scheduler already gone: nothing left to cancel
            if futures:
                self.client.cancel(futures, force=True)
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


@contextlib.contextmanager
def open_engine(workers: int, scheduler: str | None = None):
    """The engine for ``workers`` processes (module doc), closed on leaving, Ctrl-C included."""
    engine = InProcess() if workers <= 1 and scheduler is None else DaskEngine(workers, scheduler)
    try:
        yield engine
    finally:
        engine.close()
