"""The run folder's data: what ``hyforce run`` writes beside its figures (those are drawn by
:mod:`hyforce_mj.viz.runfolder`, which also redraws them: ``hyforce plot``).

``summary.json`` is ``RunResult.summary.to_dict()`` (keys: see ``hyforce_mj.loop.summary``);
``trajectory.csv`` the rows (columns ``trajectory.COLUMNS``), ``jumps.csv`` the jumps
(``t, j, q_from, q_to, signal, value, from_mode, to_mode``: the mode names last),
``phase.png`` and ``timeseries.png`` the figures.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..loop.run import RunResult
from ..scenario import Scenario
from ..sim.budget import Estimate, Limits, estimate_run
from ..sim.trajectory import COLUMNS, Trace
from .outfolder import claim, writing
from .results import dumps, naming, trajectory_csv

FILES = ("summary.json", "trajectory.csv", "jumps.csv", "phase.png", "timeseries.png")  #: a run's
CSV_ROWS = 4096  #: rows read back from the trace and formatted per write (256 KB, ~0.7 MB text)


def prepare_run(sc: Scenario, out: str | Path, plant: str | None = None,
                limits: Limits | None = None, *, force: bool = False) -> Estimate:
    """Before a run whose folder goes to ``out``: its estimate, refused above ``limits``
    (``budget.LimitError`` naming ``run.duration``), then ``out`` claimed (``outfolder.claim``:
    writable, room for the estimated bytes, no files of others there unless ``force``;
    ``InputError`` on ``run.out`` naming the path and the reason). Both exit 2; nothing is
    created."""
    est = estimate_run(sc, plant).check(limits)
    claim(out, "run.out", force=force, need_bytes=est.bytes, names=FILES)
    return est


#: ``draw(stage, rows, summary)``: more files of the run drawn into the stage (the figures:
#: ``viz.runfolder.draw``), from the decimated rows and the summary.json object
Draw = Callable[[Path, np.ndarray, dict[str, Any]], Any]


def write_run(res: RunResult, out: str | Path, *, force: bool = False,
              draw: Draw | None = None) -> dict[str, Any]:
    """Write the run's data files into ``out`` (``outfolder.writing``: staged, then each file
    replaces only its namesake written by hyforce; other files in ``out`` are kept, and a
    folder holding them is refused unless ``force``), with ``draw``'s files (the figures:
    ``hyforce_mj.write_run`` is this with ``viz.runfolder.draw``); return the summary.json
    object. An OS error while writing (no space left, ...) is an ``errors.OutputError``
    naming the file (as ``out/NAME``) and the reason; ``out`` is then left as it was."""
    summary = res.summary.to_dict()
    out = Path(out)
    with writing(out, "run.out", "run", force=force) as tmp:
        with naming(out / "summary.json"):
            (tmp / "summary.json").write_text(dumps(summary) + "\n")
        with naming(out / "trajectory.csv"), \
                open(tmp / "trajectory.csv", "w", encoding="utf-8") as f:
            f.write(",".join(COLUMNS) + "\n")
            for block in res.solution.trace.blocks(CSV_ROWS):
                block = block[np.all(np.isfinite(block), axis=1)]  # never present NaN rows
                for i in range(0, len(block), CSV_ROWS):  # in-memory blocks: up to 32 768 rows
                    f.write(trajectory_csv(block[i:i + CSV_ROWS], header=False))
        names = res.modes

        def name(q: int) -> str:
            return names[q] if 0 <= q < len(names) else f"q{q}"

        jl = ["t,j,q_from,q_to,signal,value,from_mode,to_mode"] + [
            f"{jp.t!r},{jp.j},{jp.q_from},{jp.q_to},{jp.signal},{jp.value!r},"
            f"{name(jp.q_from)},{name(jp.q_to)}"
            for jp in res.solution.jumps]
        with naming(out / "jumps.csv"):
            (tmp / "jumps.csv").write_text("\n".join(jl) + "\n")
        if draw is not None:
            with naming(out / "phase.png"):  # (either figure)
                draw(tmp, _decimated(res.solution.trace), summary)
    return summary


def _decimated(trace: Trace, max_rows: int = 50_000) -> np.ndarray:
    """Rows for the figures: all of a normal run; of a longer one ``max_rows`` rows evenly
    spaced in the row index (first and last included), picked block by block as the trace
    streams back. Only the picked rows are kept (copies, never views: a view of a read-back
    block keeps the whole block alive, which made the figures hold the whole trace: 64 B per
    row, 3.8 MB per simulated minute of the arm, issue 17)."""
    n = trace.n
    if n <= max_rows:
        parts = [b.copy() for b in trace.blocks()]
    else:
        pick = np.unique(np.linspace(0, n - 1, max_rows).round().astype(np.int64))
        parts, start = [], 0
        for b in trace.blocks(CSV_ROWS):
            lo, hi = np.searchsorted(pick, (start, start + len(b)))
            parts.append(b[pick[lo:hi] - start])  # fancy indexing: a copy
            start += len(b)
    data = np.concatenate(parts) if parts else np.zeros((0, len(COLUMNS)))
    return data[np.all(np.isfinite(data), axis=1)]
