"""Run independent cases in parallel and journal finished ones (sweep, montecarlo, basin).

* ``run_tasks(fn, tasks, workers, scheduler)`` yields ``(index, result)`` as cases finish:
  inline when ``workers == 1``, otherwise ``workers`` computing processes (this one and a
  pool of ``workers - 1``, forked on Linux), or a Dask cluster with
  ``scheduler`` = an address (``dask.distributed.Client(address)``) or ``"local"``
  (a ``LocalCluster`` of ``workers`` single-threaded processes), the cases sent in batches
  of decreasing size (:func:`batches`). Each case is a pure function
  of its task, so every backend gives the same numbers bit for bit; only the order differs.
* ``Journal``: append-only JSON-lines file. Line 1 is a header with a fingerprint (sha256 of the
  resolved scenario and of every result-affecting parameter); every later line is one finished
  case ``{"type": "record", "key": ..., "data": ...}``, written with one ``write`` and
  ``fsync``'d. On reopen a partial last line (a kill mid-write) is cut off, finished keys are
  skipped; a journal with another fingerprint is **refused** (InputError naming
  ``<verb>.out``). ``Journal(None, ...)`` keeps the records in memory only (a study without an
  output folder), with the same JSON round trip, so its results are the same.
* ``run_study``: the whole of a study (sweep, montecarlo): journal, run what is missing, make
  the tables from every record, write ``STEM.csv``, ``.md``, ``.json`` when there is a folder.
  Its bar counts cases; a running case may report parts of itself with :func:`tick`.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from ..errors import InputError, OutputError, RunError
from ..io.results import dumps
from ..io.table import Table

T = TypeVar("T")
R = TypeVar("R")
S = TypeVar("S", bound="StudyResult")
JOURNAL = "journal.jsonl"


def default_workers() -> int:
    """All cores."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def _json(obj: Any) -> str:
    """The journal's JSON text: sorted keys, no spaces, floats by repr (NaN allowed)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def fingerprint(obj: Any) -> str:
    """sha256 of the canonical JSON of ``obj`` (:func:`_json`: sorted keys, floats by repr)."""
    return hashlib.sha256(_json(obj).encode()).hexdigest()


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


_TICKS: Any = None  #: a shared double while a study's bar is shown: parts of cases done
_ticked = 0.0  #: what this process added to _TICKS (a case's own share, see ``tick``)
TICK_PERIOD = 0.5  #: s between the bar's redraws from the running cases' ticks


def tick(cases: float) -> None:
    """A running case says ``cases`` (a fraction of one case) more of it is done, e.g. a
    sweep's run of D simulated seconds: ``D / (its bound of runs * D0)``. The study's bar
    advances by it while the case runs (this process, a forked pool worker; nothing from a
    spawned or Dask worker), and by the rest of the case when it ends. A no-op without a bar."""
    global _ticked
    if _TICKS is not None:
        with _TICKS.get_lock():
            _TICKS.value += cases
        _ticked += cases


def _with_ticks(fn: Callable[[T], Any], task: T) -> tuple[tuple[str, Any], float]:
    """``(encoded(fn, task), the ticks it added)``, where the task ran."""
    before = _ticked
    out = encoded(fn, task)
    return out, _ticked - before


def run_journaled(fn: Callable[[T], R], todo: Sequence[T], keys: Sequence[str], jr: Journal,
                  workers: int | None, scheduler: str | None, what: str, unit: str,
                  total: int, progress: bool) -> float:
    """Run ``todo`` (``fn`` per task), record each result in ``jr`` under its key as it
    finishes, with a tqdm bar on stderr; returns the elapsed seconds. The bar counts cases,
    with the parts the running ones report (:func:`tick`) redrawn every ``TICK_PERIOD``; it
    never goes back (a case past its share stalls it until the case ends). A worker's
    failure is a ``RunError`` (the journal keeps what finished); input and output errors
    pass through."""
    global _TICKS
    from tqdm import tqdm

    bar = tqdm(total=total, initial=total - len(todo), desc=what, unit=unit, file=sys.stderr,
               disable=not progress)
    base = float(total - len(todo))  # cases done, less the ticks they reported
    lock, stop = threading.Lock(), threading.Event()

    def show() -> None:
        if not progress:
            return
        with lock:
            n = min(float(total), base + (_TICKS.value if _TICKS is not None else 0.0))
            if n > bar.n:
                bar.n = round(n, 2)
                bar.refresh()

    def redraw() -> None:
        while not stop.wait(TICK_PERIOD):
            show()

    watcher, outer = None, _TICKS  # (a study run inside another's case: its own bar)
    _TICKS = None
    if progress and todo:  # before the pool forks: its workers inherit the shared value
        _TICKS = get_context(_start_method()).Value("d", 0.0)
        watcher = threading.Thread(target=redraw, name="hyforce-bar", daemon=True)
        watcher.start()
    t0 = time.perf_counter()
    try:
        for i, ((text, rec), part) in run_tasks(partial(_with_ticks, fn), todo, workers,
                                                 scheduler, what):
            jr.add_encoded(keys[i], text, rec)
            with lock:
                base += 1.0 - part
            show()
    except (InputError, RunError, OutputError):
        raise
    except Exception as e:  # noqa: BLE001 - a worker failed; the journal keeps the rest
        raise RunError(f"{what} {unit} failed: {type(e).__name__}: {e}") from e
    finally:
        stop.set()
        if watcher is not None:
            watcher.join()
        _TICKS = outer
        bar.close()
    return time.perf_counter() - t0


def encoded(fn: Callable[[T], Any], task: T) -> tuple[str, Any]:
    """``fn(task)`` as its journal text and that text read back, made where the task ran: in
    the workers, in parallel (a 200-start basin block: ~2 ms of ``dumps`` and ~1.3 ms of
    ``loads``, which the parent would otherwise spend for every worker's every task)."""
    text = _json(fn(task))
    return text, json.loads(text)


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


class Journal:
    """Append-only record of finished cases in ``DIR/journal.jsonl`` (see module docstring);
    ``out = None``: in memory only."""

    def __init__(self, out: str | Path | None, verb: str, params: dict[str, Any]) -> None:
        self.verb = verb
        self.dir = Path(out) if out is not None else None
        self.path = self.dir / JOURNAL if self.dir is not None else None
        self.fingerprint = fingerprint({"verb": verb, "params": params})
        self.records: dict[str, Any] = {}
        self._fd: int | None = None
        header = {"type": "header", "verb": verb, "fingerprint": self.fingerprint,
                  "params": params}
        if self.dir is None:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        if self.path is not None and self.path.exists():
            self._load(verb)
        else:
            from ..io.outfolder import record

            record(self.dir, [JOURNAL], verb)  # ours from its first byte (outfolder)
            self._fd = self._open()
            self._append(header)

    def _open(self) -> int:
        assert self.path is not None
        return os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def _load(self, verb: str) -> None:
        assert self.path is not None
        raw = self.path.read_bytes()
        cut = raw.rfind(b"\n") + 1
        if cut < len(raw):  # a partial last line from a kill: drop it
            with open(self.path, "r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
        lines = raw[:cut].decode("utf-8").splitlines()
        try:
            head = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            head = {}
        if head.get("fingerprint") != self.fingerprint:
            raise InputError(f"{verb}.out", f"{self.dir} holds the journal of a different {verb} "
                             "(scenario hash or parameters differ); refusing to mix results: "
                             "use another output folder or delete " + str(self.path))
        for line in lines[1:]:
            rec = json.loads(line)
            self.records.setdefault(rec["key"], rec["data"])
        self._fd = self._open()

    def _append(self, obj: dict[str, Any]) -> None:
        self._write(_json(obj) + "\n")

    def _write(self, line: str) -> None:
        if self._fd is not None:
            try:
                os.write(self._fd, line.encode("utf-8"))
                os.fsync(self._fd)
            except OSError as e:  # e.g. the disk filled: the records so far stay resumable
                raise OutputError(str(self.path), e.strerror or str(e)) from e

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, key: str, data: Any) -> None:
        """Record one finished case (durable when this returns, if journaled to a file)."""
        self.add_encoded(key, *encoded(lambda d: d, data))

    def add_encoded(self, key: str, text: str, data: Any) -> None:
        """:meth:`add` of a case already as ``(text, data) = encoded(fn, task)``: the line
        ``{"data":TEXT,"key":KEY,"type":"record"}`` (the bytes of ``_json`` of that record)
        and ``data`` kept, exactly what a reader gets back from the file."""
        if key in self.records:
            return
        self._write('{"data":' + text + ',"key":' + _json(key) + ',"type":"record"}\n')
        self.records[key] = data

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class StudyResult:
    """A finished study: ``table`` (its .csv), ``markdown`` (its .md), ``meta`` (its .json),
    and how much this call computed."""

    table: Table
    markdown: str
    meta: dict[str, Any]
    elapsed_s: float  #: wall time of the cases computed in this call [s]
    computed: int  #: cases computed in this call (the rest came from the journal)


Tables = Callable[[dict[str, Any]], tuple[Table, str, dict[str, Any]]]


def run_study(result: type[S], verb: str, unit: str, fn: Callable[[T], Any], tasks: Sequence[T],
              keys: Sequence[str], params: dict[str, Any], tables: Tables,
              out: str | Path | None, stem: str, workers: int | None, scheduler: str | None,
              progress: bool, start: Callable[[int, int], None] | None = None, *,
              force: bool = False, extra: Sequence[str] = ()) -> S:
    """Journal ``params`` in ``out`` (or memory), compute the tasks whose key is not there
    yet, build ``tables(records)`` from all of them and, with ``out``, write
    ``out/STEM.csv``, ``.md``, ``.json`` beside the folder's other files (``outfolder``: a
    folder holding files hyforce did not write is refused before any work unless ``force``;
    ``extra``: other files the study will write there, checked with them).
    Input errors name ``<verb>.workers`` etc. ``start(todo, total)`` is called once the
    journal is open, before the first task."""
    from ..io.outfolder import claim, writing

    check_workers(workers, f"{verb}.workers")
    if out is not None:
        claim(out, f"{verb}.out", force=force,  # before any work: exit 2, one line
              names=(JOURNAL, f"{stem}.csv", f"{stem}.md", f"{stem}.json", *extra))
    with Journal(out, verb, params) as jr:
        todo = [i for i, k in enumerate(keys) if k not in jr]
        if start is not None:
            start(len(todo), len(tasks))
        elapsed = run_journaled(fn, [tasks[i] for i in todo], [keys[i] for i in todo], jr,
                                workers, scheduler, verb, unit, len(tasks), progress)
        table, md, meta = tables(jr.records)
    if out is not None:
        with writing(out, f"{verb}.out", verb, force=force) as tmp:
            (tmp / f"{stem}.csv").write_text(table.to_csv())
            (tmp / f"{stem}.md").write_text(md)
            (tmp / f"{stem}.json").write_text(dumps(meta) + "\n")
    return result(table, md, meta, elapsed, len(todo))
