"""The ``sliding`` block of an arm run with a ``[task]``: what the normal force, the tangential
tracking and the contact did while the tip moved (or was held) on the plate.

Units: N, mm, s. The window is the moving phase ``[t0, t0 + ramp + length/speed]`` (ramps
included; cut at the end of the run), or for ``path = "none"`` (the static press) the hold
``[t0, end of run]``, ``t0`` per the task's ``start``. The reduced model has no tangential
direction, so these numbers are compared with the same scenario at ``mu = 0`` and with
``path = "none"`` (:func:`hyforce_mj.studies.slide.study` runs all three).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hyforce_mj.scenario.task import Motion
from hyforce_mj.sim.trajectory import COLUMNS, Solution

DEFINITIONS = {
    "window": "moving phase [t0, t0 + ramp + length/speed] (ramps included, cut at the end of "
              "the run); path 'none': the hold [t0, end of run]; t0 per task.start",
    "force_band": "|fc - fd| of the true normal force at the control samples in the window [N]",
    "tracking_error": "|tangential (tip centre - p_ref(t))| in the plate's tangent plane at the "
                      "control samples in the window [mm]",
    "false_release": "a switch from force to position mode (q 1 -> 0) while the true x1 >= 0",
    "creep": "path 'none': tangential distance of the tip centre from where it was at t0, "
             "over the hold [mm]",
    "friction_ratio": "|f_t| / (mu f_n) of the force MuJoCo applied, over the cruise "
                      "[t0 + ramp, t_end - ramp] (1 = on the Coulomb cone)",
    "compare_with": "the reduced model has no tangent: compare with the same scenario at "
                    "mu = 0 (friction) and with path = 'none' (the static press)",
}


def _stats(x: np.ndarray) -> tuple[float | None, float | None]:
    if not len(x):
        return None, None
    return float(np.max(np.abs(x))), float(np.sqrt(np.mean(x * x)))


def samples(data: np.ndarray) -> np.ndarray:
    """The rows of a trajectory one per sampling instant (a jump's two rows: the last)."""
    if not len(data):
        return data
    keep = np.r_[data[1:, 0] != data[:-1, 0], True]
    return data[keep]


def false_releases(solution: Solution) -> list[float]:
    """Times [s] of the switches q 1 -> 0 while the true x1 >= 0 (see DEFINITIONS)."""
    data = solution.data
    t, x1 = data[:, COLUMNS.index("t")], data[:, COLUMNS.index("x1")]
    out = []
    for jp in solution.jumps:
        if jp.q_from == 1 and jp.q_to == 0:
            i = int(np.searchsorted(t, jp.t))
            if i < len(t) and x1[i] >= 0.0:
                out.append(float(jp.t))
    return out


def sliding_summary(solution: Solution, log: np.ndarray, motion: Motion, fd: float,
                    mu: float) -> dict[str, Any]:
    """The ``sliding`` block (keys below, DEFINITIONS included) of one run."""
    cfg = motion.cfg
    releases = false_releases(solution)
    out: dict[str, Any] = {
        "path": cfg.path, "speed": cfg.speed if cfg.moving else 0.0, "mu": mu,
        "direction_deg": cfg.direction_deg, "length": cfg.length if cfg.moving else 0.0,
        "radius": cfg.radius if cfg.path == "circle" else None,
        "start": cfg.start, "settle": cfg.settle, "ramp": cfg.ramp,
        "switch_time": motion.t_switch,
        "false_releases": len(releases), "false_release_times": releases,
    }
    win = motion.window
    data = samples(solution.data)
    t_last = float(data[-1, 0]) if len(data) else 0.0
    if win is None or win[0] > t_last:
        out.update(started=False, window=None, definitions=DEFINITIONS)
        return out
    t0, t1 = win[0], min(win[1], t_last)
    tol = 1e-9
    rows = data[(data[:, 0] >= t0 - tol) & (data[:, 0] <= t1 + tol)]
    band_max, band_rms = _stats(rows[:, COLUMNS.index("fc")] - fd)
    lg = log[(log[:, 0] >= t0 - tol) & (log[:, 0] <= t1 + tol)]
    s = motion.tangential(lg[:, 1:4]) if len(lg) else np.zeros((0, 2))
    r = motion.tangential(lg[:, 4:7]) if len(lg) else np.zeros((0, 2))
    err = np.hypot(*(s - r).T) if len(lg) else np.zeros(0)
    trk_max, trk_rms = _stats(err)
    out.update(
        started=True, window=[t0, t1],
        moving_complete=bool(win[1] <= t_last + tol) if cfg.moving else None,
        samples=int(len(rows)),
        force_band_max_n=band_max, force_band_rms_n=band_rms,
        tracking_error_max_mm=trk_max, tracking_error_rms_mm=trk_rms,
        false_releases_in_window=sum(1 for x in releases if t0 <= x <= t1),
        min_force_n=float(rows[:, COLUMNS.index("fc")].min()) if len(rows) else None,
    )
    if not cfg.moving and len(s):
        creep = np.hypot(*(s - s[0]).T)
        out.update(creep_max_mm=float(creep.max()), creep_final_mm=float(creep[-1]))
    else:
        out.update(creep_max_mm=None, creep_final_mm=None)
    ratio = None
    if cfg.moving and mu > 0 and len(lg):
        cruise = (lg[:, 0] >= t0 + cfg.ramp) & (lg[:, 0] <= win[1] - cfg.ramp) & (lg[:, 7] > 0)
        if cruise.any():
            c = lg[cruise]
            q = np.hypot(c[:, 8], c[:, 9]) / (mu * c[:, 7])
            ratio = {"min": float(q.min()), "max": float(q.max()), "mean": float(q.mean()),
                     "samples": int(len(q))}
    out["friction_ratio"] = ratio
    out["definitions"] = DEFINITIONS
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in out.items()}
