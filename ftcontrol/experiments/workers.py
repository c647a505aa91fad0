"""Worker processes of ``compare`` and ``campaign``: set up, watched, stopped.

* :func:`init_worker` (the pool initializer) makes SIGINT, SIGTERM and SIGHUP raise
  :class:`~ftcontrol.io.signals.Interrupted` in the worker (a run in progress then writes
  its partial files), starts the parent watcher (the worker ends when its parent dies,
  :func:`~ftcontrol.io.signals.watch_parent`) and limits BLAS/OpenMP to one thread.
* :func:`stop_pool` ends a pool at once: pending tasks are cancelled, each worker gets
  SIGTERM (it stops its run within a control step and writes what it has), and a worker
  still alive after ``grace`` seconds is killed. So an interrupted comparison or campaign
  returns within a few seconds and leaves no process behind.
"""

from __future__ import annotations

import contextlib
import time
from concurrent.futures import ProcessPoolExecutor

from threadpoolctl import threadpool_limits

from ftcontrol.io.signals import install, watch_parent

__all__ = ["init_worker", "stop_pool"]


def init_worker(parent: int | None = None) -> None:
    """Pool initializer (``initargs=(os.getpid(),)``): stop signals handled, parent
    watched, one BLAS thread."""
    install(worker=True)
    watch_parent(parent=parent)
    threadpool_limits(limits=1)


def stop_pool(pool: ProcessPoolExecutor, grace: float = 3.0) -> None:
    """Cancel the pending tasks, SIGTERM every worker, kill those alive after ``grace`` s."""
    procs = list(getattr(pool, "_processes", {}).values())  # the pool's worker processes (CPython)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.kill()
                p.join(1.0)
