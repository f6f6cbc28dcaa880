"""``[task]`` scenario section: a tangential path on the plate while the normal force is
regulated, and the reference it gives the OSC's held tangential directions.

Units: mm, mm/s, s, deg (user-facing); :class:`Motion` works in SI like the rest of the arm.

==============  ===========  ======  ===================================================
key             default      unit    meaning
==============  ===========  ======  ===================================================
path            "none"       -       "none" (static press) | "line" | "circle"
speed           20           mm/s    cruise speed along the path (> 0)
start           "switch"     -       "switch": ``settle`` s after the first switch to force
                                     mode; or a number: the start time [s]
settle          2.0          s       wait after the switch (start = "switch")
ramp            0.5          s       duration of each speed ramp (quintic, 0 -> speed -> 0)
direction_deg   0            deg     initial direction in the plate's tangent frame:
                                     cos(a) t1 + sin(a) t2 (arm.model.plate_rotation)
length          line 100,    mm      path length (arc length for the circle);
                circle 2 pi R        must be >= speed * ramp
radius          50           mm      circle radius; the circle turns counter-clockwise
                                     about the plate normal n and starts tangent to the
                                     direction
==============  ===========  ======  ===================================================

The path starts at the held tip position (the tip centre when the plant was built) and lies in
the plate's tangent plane, so a tilted plate needs nothing else; on a sphere or cylinder
(``arm.surface``) it is wrapped onto the surface, lengths kept (a line becomes a geodesic). The
arc length ``s(t)`` of the path follows a quintic speed ramp ``s'(t) = v S(tau/T)``, ``S(x) =
10x^3 - 15x^4 + 6x^5`` (``s''`` continuous and 0 at both ends of each ramp), a cruise at ``v``,
and the mirrored ramp down, ending at ``s = length`` at ``t0 + ramp + length/v``. The OSC's two
tangential directions then track ``p_ref(t)``: ``a_hold = a_ref - kh (p - p_ref) - dh (p' -
v_ref)``; orientation stays held. With ``path = "none"`` the tip is held (the static press); the
window of the metrics still starts per ``start``. Keys that a path does not use (e.g. ``radius``
of a line) are validated and ignored.

Why ``start = "switch"`` by default: the motion should start in force mode with the force loop
settled, whatever the approach; a fixed time would start it before the switch for a slower
approach. The force loop ``z' = A z`` decays as ``exp(-kf be t / (2 m))``: 6 1/s for the nominal
design, so 2 s of settle leave 6e-6 of the switch transient (1 s left 7 mN of the 3 N step, which
would dominate the band measured while moving).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from hyforce_mj.errors import ScenarioError
from hyforce_mj.units import m_to_mm, mm_to_m

PATHS: tuple[str, ...] = ("none", "line", "circle")
DEFAULT_LINE_LENGTH = 100.0  #: mm
MAX_SPEED = 1000.0  #: mm/s


@dataclass(frozen=True, slots=True)
class TaskConfig:
    """A validated ``[task]`` section (see the module docstring for units and meaning)."""

    path: str = "none"
    speed: float = 20.0
    start: str | float = "switch"
    settle: float = 2.0
    ramp: float = 0.5
    direction_deg: float = 0.0
    length: float | None = None  #: resolved by :func:`task_config_from_dict`
    radius: float = 50.0

    @property
    def moving(self) -> bool:
        return self.path != "none"

    @property
    def duration(self) -> float:
        """Time from the start to the end of the motion [s] (0 for the static press)."""
        if not self.moving:
            return 0.0
        assert self.length is not None
        return self.ramp + self.length / self.speed

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _number(prefix: str, name: str, value: Any, lo: float, hi: float,
            open_lo: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{prefix}.{name}", f"expected a number, got {type(value).__name__}"
                                                f" {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"{prefix}.{name}", f"must be finite, got {x}")
    if (x <= lo if open_lo else x < lo) or x > hi:
        raise ScenarioError(f"{prefix}.{name}", f"must be in {'(' if open_lo else '['}{lo:g}, "
                                                f"{hi:g}], got {x:g}")
    return x


def task_config_from_dict(d: Any, prefix: str = "task") -> TaskConfig:
    """Validate a ``[task]`` table (ScenarioError names the field)."""
    if not isinstance(d, dict):
        raise ScenarioError(prefix, f"must be a table ([{prefix}]), got {type(d).__name__}")
    valid = [f.name for f in fields(TaskConfig)]
    for key in d:
        if key not in valid:
            near = difflib.get_close_matches(str(key), valid, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid: {', '.join(valid)}"
            raise ScenarioError(f"{prefix}.{key}", f"unknown key{hint}")
    path = d.get("path", "none")
    if path not in PATHS:
        raise ScenarioError(f"{prefix}.path", f"must be one of {', '.join(map(repr, PATHS))}, "
                                              f"got {path!r}")
    speed = _number(prefix, "speed", d.get("speed", 20.0), 0.0, MAX_SPEED)
    start = d.get("start", "switch")
    if isinstance(start, str):
        if start != "switch":
            raise ScenarioError(f"{prefix}.start", f"must be 'switch' or a time [s], got "
                                                   f"{start!r}")
    else:
        start = _number(prefix, "start", start, 0.0, 1e6, open_lo=False)
    settle = _number(prefix, "settle", d.get("settle", 2.0), 0.0, 1e6, open_lo=False)
    ramp = _number(prefix, "ramp", d.get("ramp", 0.5), 0.0, 100.0)
    direction = _number(prefix, "direction_deg", d.get("direction_deg", 0.0), -1e6, 1e6)
    radius = _number(prefix, "radius", d.get("radius", 50.0), 0.0, 1e4)
    default_length = 2 * math.pi * radius if path == "circle" else DEFAULT_LINE_LENGTH
    length = _number(prefix, "length", d.get("length", default_length), 0.0, 1e5)
    if path != "none" and length < speed * ramp * (1 - 1e-12):
        raise ScenarioError(f"{prefix}.length", f"{length:g} mm is shorter than the two speed "
                                                f"ramps need: speed*ramp = {speed * ramp:g} mm "
                                                f"(lower speed or ramp, or a longer path)")
    return TaskConfig(path, speed, start, settle, ramp, direction, length, radius)


# ---------------------------------------------------------------------------- the reference
def ramp_profile(tau: np.ndarray, v: float, ramp: float, length: float) -> np.ndarray:
    """Arc length, speed, acceleration ``(3, n)`` at times ``tau`` after the start [SI].

    Ramp up (``0 < tau < T``, ``x = tau/T``): ``s' = v S(x)``, ``s'' = v S'(x)/T``,
    ``s = v T I(x)`` with ``S = 10x^3 - 15x^4 + 6x^5``, ``I = 2.5x^4 - 3x^5 + x^6``; cruise
    ``s = vT/2 + v (tau - T)``; ramp down mirrored, ``s = L`` from ``T + L/v`` on."""
    tau = np.asarray(tau, dtype=float)
    end = ramp + length / v
    out = np.zeros((3, tau.size))
    up = (tau > 0) & (tau < ramp)
    down = (tau > end - ramp) & (tau < end)
    cruise = (tau >= ramp) & (tau <= end - ramp)
    for mask, sign in ((up, 1.0), (down, -1.0)):
        x = (tau[mask] if sign > 0 else end - tau[mask]) / ramp
        x2, x3 = x * x, x * x * x
        speed = v * x3 * (10.0 - 15.0 * x + 6.0 * x2)
        accel = v * x2 * (30.0 - 60.0 * x + 30.0 * x2) / ramp
        dist = v * ramp * x2 * x2 * (2.5 - 3.0 * x + x2)
        out[0, mask] = dist if sign > 0 else length - dist
        out[1, mask] = speed
        out[2, mask] = sign * accel
    out[0, cruise] = 0.5 * v * ramp + v * (tau[cruise] - ramp)
    out[1, cruise] = v
    out[0, tau >= end] = length
    return out


class Motion:
    """The task of one plant: when it starts and the held-position reference it gives.

    ``p_hold`` [m] is the held tip position (the path's start), ``rotation`` the plate frame
    (t1, t2, n), ``dh`` [1/s] the held directions' damping (the feed-forward is
    ``a_ref + dh v_ref``). ``wrap`` (curved surfaces, ``arm.surfaces.Surface.wrapper``) maps
    points of the tangent plane at p_hold, ``(n, 3)`` [m], onto the surface through p_hold,
    preserving lengths along the path; the reference is then the wrapped path, its velocity
    and acceleration the central differences of the wrapped positions over ``WRAP_STEP`` s.
    """

    WRAP_STEP = 1e-4  #: s, the central-difference step of a wrapped path's v_ref, a_ref

    def __init__(self, cfg: TaskConfig, p_hold: np.ndarray, rotation: np.ndarray,
                 dh: float, wrap: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.cfg = cfg
        self.wrap = wrap
        self.p_hold = np.array(p_hold, dtype=float)
        self.tangent = np.ascontiguousarray(rotation[:, :2])  #: (t1, t2) columns
        n = rotation[:, 2]
        a = math.radians(cfg.direction_deg)
        self.d = math.cos(a) * rotation[:, 0] + math.sin(a) * rotation[:, 1]
        self.r_hat = np.cross(self.d, n)  # start radius direction of the circle: d = n x r
        self.dh = dh
        self.v = mm_to_m(cfg.speed)
        self.length = mm_to_m(cfg.length) if cfg.length is not None else 0.0
        self.radius = mm_to_m(cfg.radius)
        #: start time [s]: given, or set by :meth:`observe_mode` at the first switch to force
        self.t0: float | None = None if cfg.start == "switch" else float(cfg.start)
        self.t_switch: float | None = None

    @property
    def moving(self) -> bool:
        return self.cfg.moving

    @property
    def window(self) -> tuple[float, float] | None:
        """(start, end) of the motion [s] (end = inf for the static press), or None."""
        if self.t0 is None:
            return None
        return self.t0, (self.t0 + self.cfg.duration if self.moving else math.inf)

    def observe_mode(self, t: float, q: int) -> None:
        """The controller's mode q at sample time t [s]: the first q = 1 fixes the start."""
        if q == 1 and self.t_switch is None:
            self.t_switch = t
            if self.t0 is None:
                self.t0 = t + self.cfg.settle

    def active(self, t_end: float) -> bool:
        """Whether the reference moves at some time <= t_end [s]."""
        return self.moving and self.t0 is not None and t_end > self.t0

    def reference(self, times: np.ndarray) -> np.ndarray:
        """``(n, 9)``: p_ref [m], v_ref [m/s], a_ref [m/s^2] at the given times [s]."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if not self.active(float(t.max())):
            out = np.zeros((t.size, 9))
            out[:, :3] = self.p_hold
            return out
        if self.wrap is not None:
            h = self.WRAP_STEP
            pm, p0, pp = (self.wrap(self._planar(t + k * h)[:, :3]) for k in (-1.0, 0.0, 1.0))
            return np.hstack([p0, (pp - pm) / (2 * h), (pp - 2 * p0 + pm) / (h * h)])
        return self._planar(t)

    def _planar(self, t: np.ndarray) -> np.ndarray:
        """:meth:`reference` in the tangent plane at p_hold (active)."""
        assert self.t0 is not None
        s, sd, sdd = ramp_profile(t - self.t0, self.v, self.cfg.ramp, self.length)
        if self.cfg.path == "line":
            d = self.d
            p = self.p_hold + np.outer(s, d)
            v, a = np.outer(sd, d), np.outer(sdd, d)
        else:
            r, d, rad = self.r_hat, self.d, self.radius
            phi = s / rad
            c, sn = np.cos(phi), np.sin(phi)
            radial = np.outer(c, r) + np.outer(sn, d)  # (cos phi) r + (sin phi) d
            along = np.outer(-sn, r) + np.outer(c, d)
            p = self.p_hold - rad * r + rad * radial
            v = sd[:, None] * along
            a = sdd[:, None] * along - (sd * sd / rad)[:, None] * radial
        return np.hstack([p, v, a])

    def held(self, times: np.ndarray) -> np.ndarray:
        """``(n, 6)``: what the OSC holds at each time, p_ref [m] and the feed-forward
        ``a_ref + dh v_ref`` [m/s^2]."""
        ref = self.reference(times)
        return np.ascontiguousarray(np.hstack([ref[:, :3], ref[:, 6:9] + self.dh * ref[:, 3:6]]))

    def tangential(self, p: np.ndarray) -> np.ndarray:
        """Plate tangent coordinates [mm] of world points p [m] (rows) from the held point."""
        return np.atleast_2d(p - self.p_hold) @ self.tangent * m_to_mm(1.0)
