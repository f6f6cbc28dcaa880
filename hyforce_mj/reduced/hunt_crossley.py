"""The reduced closed loop on a Hunt-Crossley surface (``[environment] model =
"hunt_crossley"``). Units: N, mm, s.

Plant ``m*x2' = u - fc``, ``x1' = x2`` with ``fc = max(0, ke*x1*(1 + d*x2))`` for
``x1 > 0`` (``core.contact.HuntCrossley``). The flow is not affine (the damping scales with
the penetration), so it is integrated numerically: SciPy's ``solve_ivp`` with the explicit
Runge-Kutta method DOP853 (order 8, Dormand-Prince), ``rtol = 1e-12`` and ``atol = 1e-12``
times the state's scale (``_atol``), inside one cell at a time, with event location:

* cells: ``FREE`` (x1 < 0, fc = 0), ``CONTACT`` (x1 >= 0, 1 + d*x2 >= 0,
  fc = ke*x1*(1 + d*x2)), ``RELEASED`` (x1 >= 0, 1 + d*x2 < 0: the law would pull, fc = 0);
  each cell's right-hand side is smooth, its boundaries (x1 = 0, 1 + d*x2 = 0) are events
  where the integration stops and restarts in the next cell (no step across a kink);
* the controller's guards ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``JumpGuard.coefficients``:
  the measured force, fc >= gamma2, fc <= gamma1, x1 >= 0, and any affine law's), located at
  their crossings (the continuous measurement of the exact KV simulator, ``events``), the
  jumps applied there with the same tie-break on the boundary (``_fires``).

The event times come from SciPy's root finding on the method's dense output (Brent,
``xtol = 4*eps``). ``simulate_hc`` is the continuous run (rows on the output grid and at
every event, as ``events.simulate_exact``); ``HuntCrossleyPlant`` the ``StepPlant`` of the
sampled loop (guards checked at samples by the loop, contact events exact). Not supported:
``environment.step`` (refused by the scenario). tests/test_hunt_crossley.py holds both
against a fixed-step RK4 with event bisection, against the KV simulator at d = 0 and against
the closed-form first integral of a free impact.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.contact import HuntCrossley
from ..core.control import Affine, Controller, JumpGuard
from ..errors import RunError
from ..sim.plant import Capabilities, PlantState
from ..sim.trajectory import ContactEvent, Jump, Solution, Trace
from .cells import CONTACT, FREE, RELEASED
from .grid import _grid

METHOD = "DOP853"  #: solve_ivp's method
RTOL = 1e-12  #: relative tolerance
_ATOL = 1e-12  #: absolute tolerance per unit of the state's scale (``_atol``)
_ZENO_JUMPS = 16  # jumps at one instant before the run stops as "zeno" (as events.py)
_BOUND = 1e9  # |x1| [mm] or |x2| [mm/s] beyond this is divergence (as events.py)
_STUCK = 64  # segments in a row without progress before the run stops as "zeno"


def _atol(hc: HuntCrossley, mass: float, scale: float) -> np.ndarray:
    """Absolute tolerances of (x1 [mm], x2 [mm/s]): ``1e-12`` times the penetration scale
    ``scale`` [mm] and times it over the contact's time constant ``sqrt(m/ke)``."""
    return _ATOL * np.array([scale, scale * math.sqrt(hc.ke / mass)])


def cell_of(hc: HuntCrossley, x1: float, x2: float) -> int:
    """The cell of ``(x1, x2)``: FREE, CONTACT or RELEASED (module docstring)."""
    if x1 < 0.0:
        return FREE
    return RELEASED if 1.0 + hc.dissipation * x2 < 0.0 else CONTACT


def force(hc: HuntCrossley, cell: int, x1: Any, x2: Any) -> Any:
    """The cell's contact force [N] (floats or arrays): its smooth expression, continued
    past its boundaries (the event functions need it there)."""
    if cell != CONTACT:
        return 0.0 * x1
    return hc.ke * x1 * (1.0 + hc.dissipation * x2)


def _force_rate(hc: HuntCrossley, cell: int, x1: float, x2: float, a: float) -> float:
    """``d fc/dt`` in ``cell`` at ``(x1, x2)`` with acceleration ``a`` [mm/s^2]."""
    if cell != CONTACT:
        return 0.0
    d = hc.dissipation
    return hc.ke * (x2 * (1.0 + d * x2) + x1 * d * a)


def _accel(law: Affine, hc: HuntCrossley, cell: int, mass: float, x1: float,
           x2: float) -> float:
    f = force(hc, cell, x1, x2)
    return (law.kx1 * x1 + law.kx2 * x2 + law.kfc * f + law.u0 - f) / mass


def _guard_value(g: JumpGuard, hc: HuntCrossley, cell: int, x1: Any, x2: Any) -> Any:
    w1, w2, w3, w0 = g.coefficients
    return w1 * x1 + w2 * x2 + w3 * force(hc, cell, x1, x2) + w0


def _fires(g: JumpGuard, law: Affine, hc: HuntCrossley, cell: int, mass: float, x1: float,
           x2: float) -> bool:
    """Jump-set membership with the tie-break of ``events._fires``: on the boundary a closed
    guard fires unless the flow leaves it, a strict one only if the flow enters."""
    v = float(_guard_value(g, hc, cell, x1, x2))
    tol = 1e-12 * max(1.0, abs(g.threshold))
    if v > tol:
        return True
    if v < -tol:
        return False
    a = _accel(law, hc, cell, mass, x1, x2)
    w1, w2, w3, _ = g.coefficients
    r = w1 * x2 + w2 * a + w3 * _force_rate(hc, cell, x1, x2, a)
    return r > 0.0 if g.strict else r >= 0.0


def _entered(hc: HuntCrossley, cell: int, x1: float, x2: float, a: float,
             tol: float) -> tuple[int, str] | None:
    """``(next cell, boundary)`` if ``(x1, x2)`` sits on (within ``tol`` [mm]) or past a
    boundary of ``cell`` moving out of it (velocity ``x2``, acceleration ``a``), else None.
    ``boundary``: "x1" (x1 = 0) or "x2" (1 + d*x2 = 0)."""
    d = hc.dissipation
    if cell == FREE:
        if x1 >= -tol and (x2 > 0.0 or (x2 == 0.0 and a > 0.0)):
            return CONTACT, "x1"
        return None
    if x1 <= tol and (x2 < 0.0 or (x2 == 0.0 and a < 0.0)):
        return FREE, "x1"
    if d > 0.0:
        s = 1.0 + d * x2
        if cell == CONTACT and s <= 1e-13 and a < 0.0:
            return RELEASED, "x2"
        if cell == RELEASED and s >= -1e-13 and a > 0.0:
            return CONTACT, "x2"
    return None


def _boundary_events(hc: HuntCrossley, cell: int) -> list[Callable[..., float]]:
    """The cell's boundaries as solve_ivp event functions (terminal, with direction)."""
    d = hc.dissipation

    def x1_up(t: float, y: np.ndarray) -> float:
        return float(y[0])

    def x1_down(t: float, y: np.ndarray) -> float:
        return float(y[0])

    def s_down(t: float, y: np.ndarray) -> float:
        return 1.0 + d * float(y[1])

    def s_up(t: float, y: np.ndarray) -> float:
        return 1.0 + d * float(y[1])

    x1_up.direction, x1_down.direction = 1.0, -1.0  # type: ignore[attr-defined]
    s_down.direction, s_up.direction = -1.0, 1.0  # type: ignore[attr-defined]
    if cell == FREE:
        out = [x1_up]
    elif d <= 0.0:
        out = [x1_down]
    else:
        out = [x1_down, s_down if cell == CONTACT else s_up]
    for e in out:
        e.terminal = True  # type: ignore[attr-defined]
    return out


def _bound_event(t: float, y: np.ndarray) -> float:
    return max(abs(float(y[0])), abs(float(y[1]))) - _BOUND


_bound_event.terminal = True  # type: ignore[attr-defined]
_bound_event.direction = 1.0  # type: ignore[attr-defined]


class _Segment:
    """One integration in one cell and mode from ``(t0, y0)`` towards ``t_end``: the end
    time and state, whether it stopped at an event or diverged, and the dense output."""

    __slots__ = ("t", "y", "event", "diverged", "sol", "message")

    def __init__(self, rhs: Callable[[float, np.ndarray], list[float]], t0: float,
                 y0: tuple[float, float], t_end: float, events: Sequence[Callable[..., float]],
                 atol: np.ndarray, dense: bool) -> None:
        from scipy.integrate import solve_ivp  # (lazy: ``import hyforce_mj`` stays light)

        r = solve_ivp(rhs, (t0, t_end), np.array(y0), method=METHOD, rtol=RTOL, atol=atol,
                      events=[*events, _bound_event], dense_output=dense)
        self.sol = r.sol
        self.diverged = r.status < 0
        self.message = "" if r.status >= 0 else str(r.message)
        self.event = r.status == 1
        hit = [i for i, te in enumerate(r.t_events) if len(te)]
        if self.event and hit and hit[-1] == len(events):  # the bound event
            self.diverged, self.message = True, f"|x| exceeded {_BOUND:g}"
        self.t = float(r.t[-1])
        self.y = (float(r.y[0, -1]), float(r.y[1, -1]))
        if self.event and hit:
            i = min(hit, key=lambda k: r.t_events[k][0])
            self.t = float(r.t_events[i][0])
            self.y = (float(r.y_events[i][0][0]), float(r.y_events[i][0][1]))


def simulate_hc(controller: Controller, hc: HuntCrossley, mass: float, x1: float, x2: float,
                q: int, duration: float, output_dt: float = 1e-3, max_jumps: int = 10_000,
                chatter_dwell: float = 0.0,
                stop: Callable[[float, int, float, float], bool] | None = None,
                scale: float = 1.0) -> Solution:
    """Solve the closed loop on ``hc`` from ``(x1, x2, q)`` over ``[0, duration]`` with
    continuous measurement (the jumps at the guards' crossings), as
    ``events.simulate_exact`` does on Kelvin-Voigt: rows on the grid ``k*output_dt`` and at
    every event (both sides of each jump and contact change), the same terminations
    ("time", "jumps", "zeno", "diverged", "stopped"). ``scale`` [mm]: the penetration scale
    of the absolute tolerance (``_atol``)."""
    trace = Trace()
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    termination, message = "time", ""
    t, j, q = 0.0, 0, int(q)
    y = (float(x1), float(x2))
    cell = cell_of(hc, *y)
    atol = _atol(hc, mass, scale)
    tol_x = 1e-12 * scale
    k_end = math.floor(duration / output_dt)
    laws = {}

    def law_of(m: int) -> Affine:
        if m not in laws:
            laws[m] = controller.law(m)
        return laws[m]

    def row() -> None:
        law = law_of(q)
        f = float(force(hc, cell, *y))
        u = law.kx1 * y[0] + law.kx2 * y[1] + law.kfc * f + law.u0
        trace.add(t, j, y[0], y[1], f, f, q, u)

    row()
    stuck = 0
    while True:
        n_here = 0
        while True:
            law = law_of(q)
            fired = next((g for g in controller.guards(q)
                          if _fires(g, law, hc, cell, mass, y[0], y[1])), None)
            if fired is None:
                break
            if j >= max_jumps:
                termination = "jumps"
                break
            if chatter_dwell > 0 and jumps and 0 < t - jumps[-1].t < chatter_dwell:
                termination = "zeno"
                message = (f"mode chatters: jumps {t - jumps[-1].t:.3g} s apart (< chatter_dwell"
                           f" = {chatter_dwell:g} s) at t = {t:.9g} s (j = {j})")
                break
            f = float(force(hc, cell, *y))
            jumps.append(Jump(t, j, q, fired.target, fired.signal, fired.measured(*y, f)))
            q, j = fired.target, j + 1
            row()
            n_here += 1
            if n_here > _ZENO_JUMPS:
                termination = "zeno"
                message = f"more than {_ZENO_JUMPS} jumps at t = {t:.9g} s (j = {j})"
                break
        if termination != "time":
            break
        if stop is not None and stop(t, q, y[0], y[1]):
            termination, message = "stopped", f"stop condition held at t = {t:.9g} s"
            break
        if duration - t <= 0.0:
            break
        law = law_of(q)
        seg = _Segment(_rhs(law, hc, cell, mass), t, y, duration,
                       [*_boundary_events(hc, cell),
                        *(_guard_event(g, hc, cell) for g in controller.guards(q))],
                       atol, dense=True)
        _write_grid(trace, seg, law, hc, cell, t, output_dt, k_end, j, q)
        stuck = stuck + 1 if seg.t <= t else 0
        t, y = seg.t, seg.y
        if seg.diverged:
            termination = "diverged"
            message = f"{seg.message} near t = {t:.9g} s (j = {j})"
            row()
            break
        if stuck > _STUCK:
            termination = "zeno"
            message = f"no progress on a boundary at t = {t:.9g} s (j = {j})"
            break
        change = _entered(hc, cell, y[0], y[1], _accel(law, hc, cell, mass, *y), tol_x)
        if change is not None:
            target, where = change
            y = (0.0, y[1]) if where == "x1" else (y[0], -1.0 / hc.dissipation)
            row()
            if cell == FREE:
                contacts.append(ContactEvent(t, "impact", y[1]))
            elif target == FREE:
                contacts.append(ContactEvent(t, "release", y[1]))
            cell = target
        row()
        if not seg.event:
            break
    return Solution(trace, jumps, contacts, termination, message)


def _rhs(law: Affine, hc: HuntCrossley, cell: int, mass: float
         ) -> Callable[[float, np.ndarray], list[float]]:
    """The cell's smooth right-hand side under the mode's law ``u(x1, x2, fc)``."""
    kx1, kx2, kfc, u0 = law.kx1, law.kx2, law.kfc, law.u0
    ke, d = hc.ke, hc.dissipation
    contact = cell == CONTACT

    def rhs(t: float, y: np.ndarray) -> list[float]:
        x1, x2 = float(y[0]), float(y[1])
        f = ke * x1 * (1.0 + d * x2) if contact else 0.0
        return [x2, (kx1 * x1 + kx2 * x2 + kfc * f + u0 - f) / mass]

    return rhs


def _guard_event(g: JumpGuard, hc: HuntCrossley, cell: int) -> Callable[..., float]:
    """The guard as a terminal event entering its jump set (direction +1)."""

    def event(t: float, y: np.ndarray) -> float:
        return float(_guard_value(g, hc, cell, float(y[0]), float(y[1])))

    event.terminal = True  # type: ignore[attr-defined]
    event.direction = 1.0  # type: ignore[attr-defined]
    return event


def _write_grid(trace: Trace, seg: _Segment, law: Affine, hc: HuntCrossley, cell: int,
                t0: float, dt: float, k_end: int, j: int, q: int) -> None:
    """The segment's rows at the grid times strictly inside ``(t0, seg.t)`` (dense output)."""
    if seg.sol is None or seg.t <= t0:
        return
    k0, n = _grid(t0, seg.t - t0, dt)
    n = min(n, k_end - k0 + 1)
    if n <= 0:
        return
    ts = (k0 + np.arange(n, dtype=float)) * dt
    x1, x2 = seg.sol(ts)
    f = force(hc, cell, x1, x2)
    u = law.kx1 * x1 + law.kx2 * x2 + law.kfc * f + law.u0
    trace.extend(np.column_stack((ts, np.full(n, float(j)), x1, x2, f, f,
                                  np.full(n, float(q)), u)))


class HuntCrossleyPlant:
    """The reduced plant on a Hunt-Crossley surface as a ``StepPlant`` (the sampled loop):
    the flow under a held ``u`` [N] integrated as in ``simulate_hc`` (same method and
    tolerances, stopping at the contact cells' boundaries), contact events exact."""

    def __init__(self, hc: HuntCrossley, mass: float, x1: float, x2: float,
                 scale: float = 1.0) -> None:
        self.hc, self.mass = hc, float(mass)
        self.t, self.x1, self.x2 = 0.0, float(x1), float(x2)
        self.cell = cell_of(hc, self.x1, self.x2)
        self.events: list[ContactEvent] = []
        self._atol = _atol(hc, self.mass, scale)
        self._tol = 1e-12 * scale
        self.capabilities = Capabilities(contact_events=self.drain_events)

    def state(self) -> PlantState:
        return PlantState(self.t, self.x1, self.x2,
                          float(force(self.hc, self.cell, self.x1, self.x2)))

    def drain_events(self) -> list[ContactEvent]:
        out, self.events = self.events, []
        return out

    def step(self, u: float, dt: float) -> None:
        """Advance ``dt`` [s] under the held input ``u`` [N]."""
        law = Affine(0.0, 0.0, 0.0, float(u))
        t_end = self.t + dt
        for _ in range(1000):
            if t_end - self.t <= 0.0:
                return
            seg = _Segment(_rhs(law, self.hc, self.cell, self.mass), self.t,
                           (self.x1, self.x2), t_end, _boundary_events(self.hc, self.cell),
                           self._atol, dense=False)
            if seg.diverged:
                raise RunError(f"{seg.message} near t = {seg.t:.6g} s")
            self.t, (self.x1, self.x2) = seg.t, seg.y
            if not seg.event:
                self.t = t_end
                return
            a = _accel(law, self.hc, self.cell, self.mass, self.x1, self.x2)
            change = _entered(self.hc, self.cell, self.x1, self.x2, a, self._tol)
            if change is None:
                continue
            target, where = change
            if where == "x1":
                self.x1 = 0.0
            else:
                self.x2 = -1.0 / self.hc.dissipation
            if self.cell == FREE:
                self.events.append(ContactEvent(self.t, "impact", self.x2))
            elif target == FREE:
                self.events.append(ContactEvent(self.t, "release", self.x2))
            self.cell = target
