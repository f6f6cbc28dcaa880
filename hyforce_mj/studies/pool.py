"""Run independent cases in parallel: the process pool and Dask backends.

``run_tasks(fn, tasks, workers, scheduler)`` yields ``(index, result)`` as cases finish:
inline when ``workers == 1``, otherwise ``workers`` computing processes (this one and a
pool of ``workers - 1``, forked on Linux), or a Dask cluster with
``scheduler`` = an address (``dask.distributed.Client(address)``) or ``"local"``
(a ``LocalCluster`` of ``workers`` single-threaded processes), the cases sent in batches
of decreasing size (:func:`batches`). Each case is a pure function
of its task, so every backend gives the same numbers bit for bit; only the order differs.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from ..errors import InputError

T = TypeVar("T")
R = TypeVar("R")


def default_workers() -> int:
    """All cores."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def check_workers(workers: int | None, field: str = "workers") -> None:
    """``workers``: None (all cores) or a whole number >= 1; else InputError naming ``field``."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise InputError(field, f"must be a whole number >= 1, got {workers!r}")
    if workers < 1:
        raise InputError(field, f"must be >= 1, got {workers}")


def run_tasks(fn: Callable[[T], R], tasks: Sequence[T], workers: int | None = None,
              scheduler: str | None = None, what: str = "executor") -> Iterator[tuple[int, R]]:
    """Yield ``(i, fn(tasks[i]))`` in completion order. ``fn`` must be a module-level function.
    Input errors name ``<what>.workers`` or ``<what>.scheduler``."""
    if not tasks:
        return
    check_workers(workers, f"{what}.workers")
    n = default_workers() if workers is None else workers
    if scheduler:
        yield from _dask(fn, tasks, n, scheduler, what)
    elif n == 1 or len(tasks) == 1:
        for i, t in enumerate(tasks):
            yield i, fn(t)
    else:
        yield from _pool(fn, tasks, min(n, len(tasks)))


class _Dispenser:
    """Hands out task indices in order to the pool (refilled from its done-callbacks, in
    the executor's manager thread, as soon as a result arrives) and to this process."""

    def __init__(self, n_tasks: int, depth: int) -> None:
        self.lock = threading.Lock()
        self.n, self.depth = n_tasks, depth
        self.next = 0
        self.in_pool = 0  # submitted and not yet finished
        self.stop = False
        self.done: queue.SimpleQueue[tuple[int, Future[Any]]] = queue.SimpleQueue()

    def take(self, for_pool: bool) -> int | None:
        with self.lock:
            left = self.n - self.next
            # the pool gets a task only while more are left than it holds, so that the
            # last ones go to whichever process is free, not into a worker's queue
            if self.stop or left <= 0 or (for_pool and (self.in_pool >= self.depth
                                                        or left <= self.in_pool)):
                return None
            i = self.next
            self.next += 1
            if for_pool:
                self.in_pool += 1
            return i


def _pool(fn: Callable[[T], R], tasks: Sequence[T], n: int) -> Iterator[tuple[int, R]]:
    """``n`` computing processes: ``n - 1`` pool workers and this process, which would
    otherwise only wait. The pool holds up to two tasks per worker (one running, one queued),
    refilled from the result callback without waiting for this process; this process takes
    the next task itself and yields finished cases between its own. Saves one fork and one
    idle process; the same function on the same task gives the same result in either place.
    The GIL switch interval is 1 ms meanwhile, so the manager thread forwards results and
    tasks promptly while this process computes."""
    disp = _Dispenser(len(tasks), 2 * (n - 1))
    pool = ProcessPoolExecutor(max_workers=n - 1, mp_context=get_context(_start_method()),
                               initializer=die_with_parent, initargs=(os.getpid(),))

    def feed() -> None:
        while (i := disp.take(for_pool=True)) is not None:
            try:
                fut = pool.submit(fn, tasks[i])
            except RuntimeError:  # shut down after a failure
                return
            fut.add_done_callback(partial(finished, i))

    def finished(i: int, f: Future[Any]) -> None:
        with disp.lock:  # one step: the main loop never sees neither count nor result
            disp.in_pool -= 1
            disp.done.put((i, f))
        feed()

    interval = sys.getswitchinterval()
    sys.setswitchinterval(min(interval, 1e-3))
    try:
        feed()
        while True:
            while not disp.done.empty():
                j, f = disp.done.get()
                yield j, f.result()
            own = disp.take(for_pool=False)
            if own is not None:
                yield own, fn(tasks[own])
                continue
            with disp.lock:
                if disp.in_pool == 0 and disp.done.empty() and disp.next >= disp.n:
                    break
            j, f = disp.done.get()  # nothing left to take: wait for the pool
            yield j, f.result()
    finally:
        disp.stop = True
        sys.setswitchinterval(interval)
        pool.shutdown(wait=True, cancel_futures=True)


WATCH_PERIOD = 0.5  #: s between a worker's checks that its parent still lives


def die_with_parent(parent: int) -> None:
    """Pool worker initializer: end this worker when the process that made it dies, even by
    SIGKILL (which runs no clean-up there). Linux: the kernel's parent-death signal
    (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); everywhere, a daemon thread that exits the worker
    once its parent pid changes (re-parented), within ``WATCH_PERIOD`` s."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCH_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, name="hyforce-parent-watch", daemon=True).start()


def _start_method() -> str:
    """"fork" on Linux: a worker starts in ~10 ms with everything imported, where a spawned
    one re-imports numpy/scipy (~1 s, longer than the whole Table I sweep). The workers only
    run simulations (no locks shared with the parent's threads). Elsewhere "spawn", or "fork"
    when __main__ cannot be re-imported (stdin, REPL)."""
    if sys.platform.startswith("linux"):
        return "fork"
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    return "spawn" if path and Path(path).is_file() else "fork"


SINGLE_TASKS_PER_SLOT = 8  #: Dask: up to this many tasks per worker thread go one by one


def batches(n_tasks: int, slots: int) -> list[list[int]]:
    """Task indices grouped for a Dask cluster of ``slots`` worker threads, in the order
    they are sent. Up to ``SINGLE_TASKS_PER_SLOT * slots`` tasks (a sweep's cases): one per
    batch. More (a map's blocks): guided self-scheduling, each batch ``ceil(left / m)``
    tasks (``m = 2 slots``), so the first are large and the last single tasks even out the
    end; each batch takes the tasks every ``m``-th (strided), so it mixes the cheap and the
    costly parts of a study. Each Dask task pays scheduling and messages (and the worker's
    event loop takes the GIL from its computing thread for each): the 100 x 100 x 3 basin
    map, 150 blocks of ~60 ms, took 6.0 s on 2 workers one block per task and 4.8-4.9 s in
    these 15 batches (benchmarks/README.md). Results are the same either way; a batch is
    journaled when it ends."""
    m = 2 * max(1, slots)
    if n_tasks <= SINGLE_TASKS_PER_SLOT * max(1, slots):
        return [[i] for i in range(n_tasks)]
    order = [j for r in range(min(m, n_tasks)) for j in range(r, n_tasks, m)]
    out, k = [], 0
    while k < n_tasks:
        size = -(-(n_tasks - k) // m)
        out.append(order[k:k + size])
        k += size
    return out


def _run_batch(fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
    """One Dask task: ``fn`` on each of ``tasks`` in order."""
    return [fn(t) for t in tasks]


def _dask(fn: Callable[[T], R], tasks: Sequence[T], n: int, scheduler: str, what: str
          ) -> Iterator[tuple[int, R]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError(f"{what}.scheduler", "needs Dask, an optional part: "
                         "pip install 'hyforce-mj[dask]'") from None

    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout=30)
    except OSError as e:
        if cluster is not None:
            cluster.close()
        raise InputError(f"{what}.scheduler", f"cannot connect to {scheduler!r}: {e}") from None
    try:
        slots = sum(client.nthreads().values()) or n
        groups = batches(len(tasks), slots)
        futs = [client.submit(_run_batch, fn, [tasks[i] for i in g], pure=False)
                for g in groups]
        index = {f.key: g for f, g in zip(futs, groups, strict=True)}
        for f in as_completed(futs):
            yield from zip(index[f.key], f.result(), strict=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
