"""Run a whole study (sweep, montecarlo, basin): journal, run what is missing, tables, files.

``run_study``: the whole of a study: journal (:mod:`.journal`), run what is missing (on the
backends of :mod:`.pool`), make the tables from every record, write ``STEM.csv``, ``.md``,
``.json`` when there is a folder. Its bar counts cases; a running case may report parts of
itself with :func:`tick`.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from ..errors import InputError, OutputError, RunError
from ..io.results import dumps
from ..io.table import Table
from ..sim.reuse import shared_worlds
from .journal import JOURNAL, Journal, encoded
from .pool import _start_method, check_workers, run_tasks

T = TypeVar("T")
R = TypeVar("R")
S = TypeVar("S", bound="StudyResult")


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
    """``(encoded(fn, task), the ticks it added)``, where the task ran; its arm runs reuse
    the worker's built worlds (:func:`hyforce_mj.arm.worlds.shared_worlds`: only the start,
    gains, seed, noise or ke, be differ between a study's cases, else a rebuild)."""
    before = _ticked
    with shared_worlds():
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
        _drop_worlds()
    return time.perf_counter() - t0


def _drop_worlds() -> None:
    """Release the worlds this process's tasks cached (pool workers drop theirs on exit)."""
    mod = sys.modules.get("hyforce_mj.arm.worlds")
    if mod is not None:
        mod.clear()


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
