"""Run independent cases in parallel and journal finished ones (shared by sweep, montecarlo).

* ``run_tasks(fn, tasks, workers, scheduler)`` yields ``(index, result)`` as cases finish:
  inline when ``workers == 1``, otherwise ``workers`` computing processes (this one and a
  pool of ``workers - 1``, forked on Linux), or a Dask cluster with
  ``scheduler`` = an address (``dask.distributed.Client(address)``) or ``"local"``
  (a ``LocalCluster`` of ``workers`` single-threaded processes). Each case is a pure function
  of its task, so every backend gives the same numbers bit for bit; only the order differs.
* ``Journal``: append-only JSON-lines file. Line 1 is a header with a fingerprint (sha256 of the
  resolved scenario and of every result-affecting parameter); every later line is one finished
  case ``{"type": "record", "key": ..., "data": ...}``, written with one ``write`` and
  ``fsync``'d. On reopen a partial last line (a kill mid-write) is cut off, finished keys are
  skipped; a journal with another fingerprint is **refused** (InputError naming ``--out``).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from .errors import InputError, RunError

T = TypeVar("T")
R = TypeVar("R")
JOURNAL = "journal.jsonl"


def default_workers() -> int:
    """All cores."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def fingerprint(obj: Any) -> str:
    """sha256 of the canonical JSON of ``obj`` (sorted keys, floats by repr)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def run_tasks(fn: Callable[[T], R], tasks: Sequence[T], workers: int | None = None,
              scheduler: str | None = None) -> Iterator[tuple[int, R]]:
    """Yield ``(i, fn(tasks[i]))`` in completion order. ``fn`` must be a module-level function."""
    if not tasks:
        return
    n = default_workers() if workers is None else workers
    if n < 1:
        raise InputError("--workers", f"must be >= 1, got {n}")
    if scheduler:
        yield from _dask(fn, tasks, n, scheduler)
    elif n == 1 or len(tasks) == 1:
        for i, t in enumerate(tasks):
            yield i, fn(t)
    else:
        yield from _pool(fn, tasks, min(n, len(tasks)))


def _pool(fn: Callable[[T], R], tasks: Sequence[T], n: int) -> Iterator[tuple[int, R]]:
    """``n`` computing processes: ``n - 1`` pool workers and this process, which would
    otherwise only wait. Tasks are handed out in order: the pool is kept two tasks ahead per
    worker (one running, one queued), this process takes the next one itself, and a finished
    case is yielded as soon as it is seen. Saves one fork and one idle process; the same
    function on the same task gives the same result in either place."""
    ahead = n - 1
    with ProcessPoolExecutor(max_workers=ahead, mp_context=get_context(_start_method())) as pool:
        pending: dict[Any, int] = {}
        nxt = 0
        try:
            while nxt < len(tasks) or pending:
                while nxt < len(tasks) and len(pending) < 2 * ahead:
                    pending[pool.submit(fn, tasks[nxt])] = nxt
                    nxt += 1
                if nxt < len(tasks):  # our own share
                    i, nxt = nxt, nxt + 1
                    yield i, fn(tasks[i])
                    done = {f for f in pending if f.done()}
                else:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield pending.pop(f), f.result()
        finally:
            for f in pending:
                f.cancel()


def run_journaled(fn: Callable[[T], R], todo: Sequence[T], keys: Sequence[str], jr: Journal,
                  workers: int | None, scheduler: str | None, what: str, unit: str,
                  total: int, progress: bool) -> float:
    """Run ``todo`` (``fn`` per task), record each result in ``jr`` under its key as it
    finishes, with a tqdm bar on stderr; returns the elapsed seconds. A worker's failure is
    a ``RunError`` (the journal keeps what finished); input errors pass through."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=total - len(todo), desc=what, unit=unit, file=sys.stderr,
               disable=not progress)
    t0 = time.perf_counter()
    try:
        for i, rec in run_tasks(fn, todo, workers, scheduler):
            jr.add(keys[i], rec)
            bar.update()
    except (InputError, RunError):
        raise
    except Exception as e:  # noqa: BLE001 - a worker failed; the journal keeps the rest
        raise RunError(f"{what} {unit} failed: {type(e).__name__}: {e}") from e
    finally:
        bar.close()
    return time.perf_counter() - t0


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


def _dask(fn: Callable[[T], R], tasks: Sequence[T], n: int, scheduler: str
          ) -> Iterator[tuple[int, R]]:
    from distributed import Client, LocalCluster, as_completed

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
        raise InputError("--scheduler", f"cannot connect to {scheduler!r}: {e}") from None
    try:
        futs = [client.submit(fn, t, pure=False) for t in tasks]
        index = {f.key: i for i, f in enumerate(futs)}
        for f in as_completed(futs):
            yield index[f.key], f.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class Journal:
    """Append-only record of finished cases in ``DIR/journal.jsonl`` (see module docstring)."""

    def __init__(self, out: str | Path, verb: str, params: dict[str, Any]) -> None:
        self.dir = Path(out)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / JOURNAL
        self.fingerprint = fingerprint({"verb": verb, "params": params})
        self.records: dict[str, Any] = {}
        header = {"type": "header", "verb": verb, "fingerprint": self.fingerprint,
                  "params": params}
        if self.path.exists():
            self._load(verb)
        else:
            self._fd = self._open()
            self._append(header)

    def _open(self) -> int:
        return os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def _load(self, verb: str) -> None:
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
            raise InputError("--out", f"{self.dir} holds the journal of a different {verb} "
                             "(scenario hash or parameters differ); refusing to mix results: "
                             "use another --out or delete " + str(self.path))
        for line in lines[1:]:
            rec = json.loads(line)
            self.records.setdefault(rec["key"], rec["data"])
        self._fd = self._open()

    def _append(self, obj: dict[str, Any]) -> str:
        line = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True) + "\n"
        os.write(self._fd, line.encode("utf-8"))
        os.fsync(self._fd)
        return line

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, key: str, data: Any) -> None:
        """Record one finished case (durable when this returns)."""
        if key in self.records:
            return
        line = self._append({"type": "record", "key": key, "data": data})
        # keep exactly what a reader gets back from the file (key order too)
        self.records[key] = json.loads(line)["data"]

    def close(self) -> None:
        os.close(self._fd)

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
