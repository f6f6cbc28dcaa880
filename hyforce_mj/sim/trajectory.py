"""Hybrid trajectories on a hybrid time domain (t, j) and their summary metrics.

``t`` flows [s], ``j`` counts controller jumps. A jump appears as two rows with the same
``t``: the last of ``j`` and the first of ``j + 1`` (as the HyEQ toolbox reports them).
Contact changes are not jumps (the plant's flow is piecewise affine) and are logged apart.

Definitions used in every summary (stated in result files too):

* contact: ``x1`` reaches ``>= 0`` from ``< 0``; ``contacts`` counts them.
* bounce: loss of contact after the first contact (``x1 < 0`` again).
* impact velocity: ``x2`` at the first contact [mm/s].
* switches: controller jumps (q changes); ``min_dwell``: shortest flow between two jumps.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

COLUMNS: tuple[str, ...] = ("t", "j", "x1", "x2", "fc", "fm", "q", "u")
BOUNCE_DEFINITION = "loss of contact (x1 < 0 again) after the first contact"
TERMINATIONS = ("time", "jumps", "diverged", "zeno", "stopped")  #: stopped: run(stop=...) held
FAILED = ("diverged", "zeno")  #: terminations of a failed run (CLI exit 3)


def false_detections(jumps: Any, t: np.ndarray, x1: np.ndarray, leaves: int = 0,
                     enters: int | None = 1) -> int:
    """Jumps from mode ``leaves`` into ``enters`` (None: into any other mode) taken while the
    true ``x1 < 0`` (free flight), ``x1`` read at the trace row of the jump instant."""
    n = 0
    for jp in jumps:
        if jp.q_from == leaves and (jp.q_to == enters if enters is not None
                                    else jp.q_to != leaves):
            i = min(int(np.searchsorted(t, jp.t)), len(t) - 1)
            n += bool(x1[i] < 0.0)
    return n


def time_rms(t: np.ndarray, e: np.ndarray) -> float:
    """RMS over time of ``e`` sampled at ``t`` (rows of a trajectory, t non-decreasing):
    ``sqrt(int e^2 dt / (t[-1] - t[0]))`` by the trapezoidal rule, so a jump's two rows at one
    instant weigh nothing and the exact simulation's event rows between grid points weigh
    their share of time only. One row (no time span): ``|e|``; none: NaN."""
    if len(t) == 0:
        return math.nan
    span = float(t[-1] - t[0])
    if span <= 0.0:
        return float(np.sqrt(np.mean(e**2)))
    e2 = e * e
    return float(np.sqrt(np.sum(0.5 * (e2[1:] + e2[:-1]) * np.diff(t)) / span))


@dataclass(frozen=True, slots=True)
class Jump:
    """A controller jump at time t [s] from (t, j) to (t, j + 1)."""

    t: float
    j: int
    q_from: int
    q_to: int
    signal: str  #: "fc" or "x1": what the controller measured
    value: float  #: measured value of the signal at the jump [N or mm]


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """``kind`` = "impact" (x1 reaches 0 from below) or "release" (x1 < 0 again)."""

    t: float
    kind: str
    x2: float  #: normal velocity at the event [mm/s]


class Trace:
    """Row recorder (columns ``COLUMNS``: x1 mm, x2 mm/s, fc/fm/u N) with flat memory.

    Rows are gathered in blocks of ``BLOCK`` rows; past ``keep`` rows in memory the blocks
    are spilled to an anonymous temporary file, so a long run holds at most ``keep`` rows.
    ``blocks()`` streams everything back in order; ``array()`` materialises it.
    """

    BLOCK = 4096

    def __init__(self, keep: int = 32_768) -> None:
        self._rows: list[tuple[float, ...]] = []
        self._blocks: list[np.ndarray] = []
        self._in_memory = 0
        self._keep = keep
        self._spill: Any = None
        self._spilled = 0
        self.n = 0
        self.max_x1 = -math.inf
        self.last: tuple[float, ...] | None = None

    def add(self, t: float, j: int, x1: float, x2: float, fc: float, fm: float, q: int,
            u: float) -> None:
        self._rows.append((t, float(j), x1, x2, fc, fm, float(q), u))
        if len(self._rows) >= self.BLOCK:
            self._flush_rows()

    def extend(self, block: np.ndarray) -> None:
        self._flush_rows()
        self._push(np.ascontiguousarray(block, dtype=float))

    def _flush_rows(self) -> None:
        if self._rows:
            rows, self._rows = self._rows, []
            self._push(np.asarray(rows, dtype=float))

    def _push(self, block: np.ndarray) -> None:
        if not len(block):
            return
        self.n += len(block)
        self.max_x1 = max(self.max_x1, float(np.max(block[:, 2])))
        self.last = tuple(block[-1])
        self._blocks.append(block)
        self._in_memory += len(block)
        if self._in_memory > self._keep:
            if self._spill is None:
                self._spill = tempfile.TemporaryFile()
            for b in self._blocks:
                self._spill.write(b.tobytes())
                self._spilled += len(b)
            self._blocks, self._in_memory = [], 0

    def blocks(self, rows: int = 65_536) -> Iterator[np.ndarray]:
        """All rows in order, in blocks (spilled part read back ``rows`` at a time)."""
        self._flush_rows()
        if self._spill is not None:
            self._spill.flush()
            self._spill.seek(0)
            left = self._spilled
            width = len(COLUMNS)
            while left > 0:
                k = min(rows, left)
                yield np.frombuffer(self._spill.read(k * width * 8), dtype=float).reshape(k, width)
                left -= k
            self._spill.seek(0, 2)
        yield from self._blocks

    def array(self) -> np.ndarray:
        parts = list(self.blocks())
        if not parts:
            return np.zeros((0, len(COLUMNS)))
        return np.concatenate(parts)


@dataclass
class Solution:
    """Outcome of one run of either plant."""

    trace: Trace  #: the trajectory rows (``data`` materialises them)
    jumps: list[Jump]
    contacts: list[ContactEvent]
    termination: str  #: one of TERMINATIONS
    message: str = ""  #: where and when, for failed runs
    _cache: np.ndarray | None = field(default=None, repr=False)

    @property
    def data(self) -> np.ndarray:
        """All rows as an (N, len(COLUMNS)) array (materialised once, then cached)."""
        if self._cache is None or len(self._cache) != self.trace.n:
            self._cache = self.trace.array()
        return self._cache

    def column(self, name: str) -> np.ndarray:
        """One column of ``data`` by its name in ``COLUMNS`` (a view)."""
        return self.data[:, COLUMNS.index(name)]

    @property
    def failed(self) -> bool:
        return self.termination in FAILED

    def metrics(self) -> Metrics:
        """The headline numbers (see :class:`Metrics`)."""
        impacts = [c for c in self.contacts if c.kind == "impact"]
        releases = [c for c in self.contacts if c.kind == "release"]
        first = impacts[0].t if impacts else math.inf
        bounces = sum(1 for c in releases if c.t > first)
        times = [jp.t for jp in self.jumps]
        dwell = float(np.min(np.diff(times))) if len(times) > 1 else None
        self.trace._flush_rows()
        last = self.trace.last or (math.nan,) * len(COLUMNS)
        return Metrics(
            switches=len(self.jumps),
            bounces=bounces,
            contacts=len(impacts),
            impact_velocity=impacts[0].x2 if impacts else None,
            impact_time=impacts[0].t if impacts else None,
            switch_times=tuple(times),
            final_time=float(last[0]),
            final_position=float(last[2]),
            final_velocity=float(last[3]),
            final_force=float(last[4]),
            final_mode=int(last[6]) if math.isfinite(last[6]) else None,
            max_penetration=self.trace.max_x1,
            min_dwell=dwell,
            termination=self.termination,
            message=self.message,
            bounce_definition=BOUNCE_DEFINITION,
        )


@dataclass(frozen=True, slots=True)
class Metrics:
    """The headline numbers of one solution; the first keys of ``summary.json``.
    Units: mm, mm/s, N, s (definitions in the module docstring)."""

    switches: int  #: controller jumps
    bounces: int  #: losses of contact after the first contact
    contacts: int  #: times x1 reached >= 0 from < 0
    impact_velocity: float | None  #: x2 at the first contact [mm/s]; None: no contact
    impact_time: float | None  #: [s]
    switch_times: tuple[float, ...]  #: [s]
    final_time: float  #: [s]
    final_position: float  #: x1 at the end [mm]
    final_velocity: float  #: x2 at the end [mm/s]
    final_force: float  #: true fc at the end [N]
    final_mode: int | None  #: q at the end
    max_penetration: float  #: largest x1 [mm]
    min_dwell: float | None  #: shortest flow between two jumps [s]; None: < 2 jumps
    termination: str  #: one of TERMINATIONS
    message: str  #: where and when, for a run that stopped early
    bounce_definition: str

    @property
    def failed(self) -> bool:
        """Whether the run failed (diverged or zeno)."""
        return self.termination in FAILED

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready data, keys in field order (``switch_times`` a list)."""
        d = {f.name: getattr(self, f.name) for f in fields(Metrics)}
        d["switch_times"] = list(self.switch_times)
        return d
