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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

COLUMNS: tuple[str, ...] = ("t", "j", "x1", "x2", "fc", "fm", "q", "u")
BOUNCE_DEFINITION = "loss of contact (x1 < 0 again) after the first contact"
TERMINATIONS = ("time", "jumps", "diverged", "zeno")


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


@dataclass
class Trace:
    """Row recorder; columns as in ``COLUMNS`` (x1 mm, x2 mm/s, fc/fm/u N)."""

    rows: list[tuple[float, ...]] = field(default_factory=list)

    def add(self, t: float, j: int, x1: float, x2: float, fc: float, fm: float, q: int,
            u: float) -> None:
        self.rows.append((t, float(j), x1, x2, fc, fm, float(q), u))

    def extend(self, block: np.ndarray) -> None:
        self.rows.extend(map(tuple, block))

    def array(self) -> np.ndarray:
        if not self.rows:
            return np.zeros((0, len(COLUMNS)))
        return np.asarray(self.rows, dtype=float)


@dataclass
class Solution:
    """Outcome of one run of either plant."""

    data: np.ndarray  #: (N, len(COLUMNS)) trajectory rows
    jumps: list[Jump]
    contacts: list[ContactEvent]
    termination: str  #: one of TERMINATIONS
    message: str = ""  #: where and when, for failed runs
    extras: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]

    @property
    def failed(self) -> bool:
        return self.termination in ("diverged", "zeno")

    def summary(self) -> dict[str, Any]:
        """The headline numbers (public JSON keys; units N, mm, s)."""
        impacts = [c for c in self.contacts if c.kind == "impact"]
        releases = [c for c in self.contacts if c.kind == "release"]
        first = impacts[0].t if impacts else math.inf
        bounces = sum(1 for c in releases if c.t > first)
        times = [jp.t for jp in self.jumps]
        dwell = float(np.min(np.diff(times))) if len(times) > 1 else None
        last = self.data[-1] if len(self.data) else np.full(len(COLUMNS), math.nan)
        x1 = self.data[:, 2] if len(self.data) else np.zeros(1)
        return {
            "switches": len(self.jumps),
            "bounces": bounces,
            "contacts": len(impacts),
            "impact_velocity": impacts[0].x2 if impacts else None,
            "impact_time": impacts[0].t if impacts else None,
            "switch_times": times,
            "final_time": float(last[0]),
            "final_position": float(last[2]),
            "final_velocity": float(last[3]),
            "final_force": float(last[4]),
            "final_mode": int(last[6]) if math.isfinite(last[6]) else None,
            "max_penetration": float(np.max(x1)),
            "min_dwell": dwell,
            "termination": self.termination,
            "message": self.message,
            "bounce_definition": BOUNCE_DEFINITION,
        }
