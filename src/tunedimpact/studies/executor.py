"""Executors for studies: an embedded Dask ``LocalCluster`` or an existing scheduler.

:func:`make_executor` gives a :class:`concurrent.futures.Executor` (``Client.get_executor()``)
whose cluster shuts down with its workers when the executor does — on Ctrl-C and SIGTERM too,
with SIGINT blocked in the workers so that only the driver decides what is saved.
"""

from __future__ import annotations

import contextlib
import os
from contextlib import contextmanager
from pathlib import Path

from ..outputs import hold_interrupts, interrupt_pending
from .spec import SpecError


@contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None):
    """Context manager yielding the executor for a study.

    Parameters
    ----------
    workers : int, optional
        ``1``: run serially (yields ``None``). Otherwise the number of worker processes of an
        embedded ``dask.distributed.LocalCluster`` (default: all cores).
    scheduler : str, optional
        Address of an existing ``dask.distributed`` scheduler (``tcp://host:8786``); the
        study then runs there with no other change.
    """
    if scheduler is None and workers == 1:
        yield None
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise SpecError("--scheduler", scheduler,
                            f"the address of a running dask.distributed scheduler ({exc})",
                            ) from None
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        # The worker processes inherit this process's environment when they are spawned, and
        # every earlier LocalCluster's nannies have written Dask's default pre-spawn variables
        # into it (``os.environ.update``), so the config alone does not keep them out.
        cluster = client = None
        try:
            # Ctrl-C in a terminal reaches the whole process group. SIGINT is blocked in this
            # thread while the cluster starts: Dask's IO-loop thread, created inside
            # LocalCluster(), inherits the mask, and so do the threads it starts the workers
            # from and the worker processes themselves (a signal mask survives fork and
            # exec), so the workers never react to SIGINT and the main process alone shuts
            # the cluster down: no traceback from every worker. A SIGINT sent meanwhile is
            # not lost (as it was when SIGINT was ignored here): it stays pending and reaches
            # our handler when the block is lifted, inside hold_interrupts.
            with _environ_without(_WORKER_ENV_DROP), hold_interrupts():
                with _sigint_blocked():
                    # ":0": the scheduler's HTTP endpoint on a free port (None means 8787,
                    # and a warning on stderr whenever another cluster has that port).
                    cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                           dashboard_address=":0")
                    client = Client(cluster)
                    if _start_interrupted() is None:
                        cluster.scale(n)
                        _wait_spawned(cluster, n)
                if interrupt_pending() is None:
                    _wait_connected(client, n)
            yield client.get_executor(pure=False)
        finally:
            import sys

            interrupted = sys.exc_info()[1] is not None  # an interrupt or an error
            # Shut down whatever was started, also after an interrupt; a second Ctrl-C
            # during the shutdown is ignored rather than leaving workers behind.
            with hold_interrupts(swallow=True):
                _close_cluster(cluster, client, hurry=interrupted)


@contextmanager
def _sigint_blocked():
    """SIGINT blocked inside (main thread only); threads and processes started meanwhile
    inherit that. A SIGINT that arrives inside is delivered when the block is lifted."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    # The first process multiprocessing spawns starts its resource tracker, and that start
    # *unblocks* SIGINT in the spawning thread (Dask's IO loop) afterwards, so every worker
    # spawned after it would react to SIGINT again. Started here first, it is not started
    # (and nothing unblocked) in there.
    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _start_interrupted() -> int | None:
    """The exit code of a signal held while the cluster starts, or None: one taken by the
    handler (:func:`interrupt_pending`) or a SIGINT still pending behind
    :func:`_sigint_blocked` (then the workers are not started at all)."""
    import signal

    code = interrupt_pending()
    if code is None and signal.SIGINT in signal.sigpending():
        code = 128 + int(signal.SIGINT)
    return code


def _wait_spawned(cluster, n: int, timeout: float = 60.0) -> None:
    """Wait until the cluster's ``n`` worker processes exist (not yet connected)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and _start_interrupted() is None:
        pids = [getattr(w, "pid", None) for w in list(cluster.workers.values())]
        if len(pids) >= n and all(pids):
            return
        time.sleep(0.01)


def _wait_connected(client, n: int, timeout: float = 120.0) -> None:
    """Wait until ``n`` workers are connected; return early on an interrupt (held)."""
    import time

    deadline = time.monotonic() + timeout
    while interrupt_pending() is None:
        try:
            client.wait_for_workers(n, timeout=0.5)
            return
        except TimeoutError:
            if time.monotonic() > deadline:
                raise OSError(f"the embedded Dask cluster's {n} workers did not start within "
                              f"{timeout:.0f} s") from None


#: Seconds after the cluster starts closing that the (frozen) workers of an interrupted study
#: are killed: their running block is lost anyway (it is recomputed on resume), and Dask
#: would wait up to 4 s per worker for it.
_HURRY_S = 0.5


def _close_cluster(cluster, client, *, hurry: bool) -> None:
    """Close the embedded cluster; after an interrupt quietly and within a few seconds."""
    import logging
    import signal
    import threading

    levels = {}
    timer = None
    if hurry:
        # Dask logs every cancelled task and broken heartbeat of a cluster going down;
        # after an interrupt those are expected and the user gets one line instead.
        # (Dask's logging config gives some children, such as tornado.application, levels of
        # their own, so each existing logger of these families is raised.)
        names = [n for n in list(logging.root.manager.loggerDict)
                 if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
        for name in {"distributed", "tornado", "asyncio", *names}:
            levels[name] = logging.getLogger(name).level
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        pids = [getattr(w, "pid", None) for w in getattr(cluster, "workers", {}).values()]
        pids = [p for p in pids if p]
        # The workers log from their own processes (each cancelled task, the lost
        # scheduler): frozen, they log nothing until they are killed. Killed only once the
        # cluster is closing, since a nanny whose worker dies while it runs starts a new one.
        _signal_children(pids, signal.SIGSTOP)
        timer = threading.Timer(_HURRY_S, _signal_children, args=(pids, signal.SIGKILL))
        timer.daemon = True
    try:
        # After an interrupt or an error, a slow or failing shutdown must not replace the
        # message the user gets.
        with contextlib.suppress(Exception) if hurry else contextlib.nullcontext():
            if client is not None:
                client.close(timeout=5)
            if timer is not None:
                timer.start()
            if cluster is not None:
                cluster.close(timeout=5)
    finally:
        if timer is not None:
            timer.cancel()
    # The levels stay raised after an interrupt: the client's event loop logs each released
    # future (and each broken connection) after close() has returned, while the process
    # exits. After a normal close they are restored.
    if not hurry:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


def _signal_children(pids: list[int], sig: int) -> None:
    """Send ``sig`` to the given processes, each only while it is still a child of this
    process (so never to a process that reused the pid of one that has exited)."""
    for pid in pids:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            continue  # gone already (or no /proc: then leave it to Dask)
        ppid = next((line.split()[1] for line in status.splitlines()
                     if line.startswith("PPid:")), None)
        if ppid == str(os.getpid()):
            with contextlib.suppress(OSError):
                os.kill(pid, sig)


#: Variables the embedded cluster's workers are started without (see LOCAL_CLUSTER_CONFIG).
_WORKER_ENV_DROP = ("MALLOC_TRIM_THRESHOLD_",)


@contextmanager
def _environ_without(names):
    """``os.environ`` without ``names`` inside the block; restored as it was afterwards."""
    saved = {k: os.environ.pop(k) for k in names if k in os.environ}
    try:
        yield
    finally:
        os.environ.update(saved)


#: Settings of the embedded cluster, made for CPU-bound studies that fill every core.
#:
#: * Dask starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (so that long-lived data
#:   workers hand freed memory back to the OS). For our tasks — NumPy temporaries of
#:   10–100 kB, allocated and freed thousands of times — that turns each free into pages
#:   returned and each allocation into page faults: measured on a Fig. 11 orbit task,
#:   8,600 minor faults instead of 2,400 and 20–35 % more time than the same call in a plain
#:   process. The workers here get glibc's own (adaptive) thresholds and the thread-count
#:   variables Dask sets anyway; the fault count and the time then match a plain process.
#: * The default housekeeping (statistical profiler sampling every task's stack each 10 ms,
#:   event-loop watchdog every 20 ms, memory monitors and work stealing every 100 ms, system
#:   monitor every 500 ms) costs an idle 2-worker cluster 16 % of a core here; with these
#:   settings 3 %. There is no dashboard to show profiles, and memory is still watched
#:   (every second).
#:
#: A cluster given with ``--scheduler`` keeps its own configuration.
LOCAL_CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1,
    },
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}
