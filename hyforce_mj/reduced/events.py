"""The reduced closed loop H_cl, simulated exactly as a hybrid system (paper eqs. 4-7).

In each (q, cell) (``cells``) the closed loop flows exactly (``flows.Flow``); every guard
(x1 = 0, fc = 0, fc = gamma1, fc = gamma2) is located to machine precision, and jumps
are applied there (``crossing.first_crossing``: closed-form critical points, then a
bracketed Newton/Halley refinement).

``event_loop`` walks the hybrid time domain (jumps, flows to the next guard crossing,
contact changes) and hands each event row and each flow segment to a ``Sink``;
``simulate_exact`` (continuous, noise-free measurement: the paper's H_cl) samples them on
the output grid with ``grid.GridSampler``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from ..core.contact import KelvinVoigt
from ..core.control import Controller, JumpGuard
from ..sim.trajectory import ContactEvent, Jump, Solution, Trace
from .cells import CONTACT, FREE, _Cell, _cell_of
from .crossing import first_crossing
from .flows import Flow, LinearGuard
from .grid import GridSampler

_ZENO_JUMPS = 16  # jumps at one instant before the Zeno guard stops the run
_BOUND = 1e9  # |x1| [mm] or |x2| [mm/s] beyond this is divergence


def _fires(g: JumpGuard, lg: LinearGuard, flow: Flow, x1: float, x2: float) -> bool:
    """Jump-set membership with a tie-break on the boundary: there, a closed guard fires
    unless the flow leaves it (g' < 0) and a strict one fires only if the flow enters."""
    v = float(lg.value(x1, x2))
    tol = 1e-12 * max(1.0, abs(g.threshold))
    if v > tol:
        return True
    if v < -tol:
        return False
    r = float(lg.rate(flow, x1, x2))
    return r > 0.0 if g.strict else r >= 0.0


@dataclass
class _Run:
    """Mutable state of one exact simulation."""

    t: float
    j: int
    x1: float
    x2: float
    q: int
    cell: int



class Sink(Protocol):
    """Where the event loop puts the solution: rows at events, flows between them."""

    def point(self, row: tuple[float, ...]) -> None:
        """A trace row ``(t, j, x1, x2, fc, fm, q, u)`` at an event (jump or contact change)."""
        ...

    def flow(self, cell: _Cell, x1: float, x2: float, t: float, tau: float, j: int) -> None:
        """The cell's flow from ``(x1, x2)`` at time ``t`` for ``tau`` s (open interval)."""
        ...


@dataclass
class Outcome:
    """What the event loop found besides the rows: jumps, contact changes, termination."""

    jumps: list[Jump]
    contacts: list[ContactEvent]
    termination: str
    message: str


def event_loop(controller: Controller, env: KelvinVoigt, mass: float, x1: float, x2: float,
               q: int, duration: float, sink: Sink, max_jumps: int = 10_000,
               chatter_dwell: float = 0.0,
               stop: Callable[[float, int, float, float], bool] | None = None,
               surface_step: tuple[float, KelvinVoigt] | None = None) -> Outcome:
    """Solve H_cl from ``(x1, x2, q)`` over ``[0, duration]`` on its hybrid time domain.

    Applies the jumps at the current instant (jump priority, tie-break on boundaries: see
    ``_fires``), then flows in closed form to the first guard crossing (``first_crossing``),
    and so on. Hands ``sink`` a row at every event (both sides of each jump and each contact
    change, the start and the end) and each flow segment between events; the sink decides
    what to sample (``simulate_exact``: the output grid). ``stop(t, q, x1, x2)``, checked at
    every event instant after its jumps, ends the run there as "stopped". ``surface_step =
    (t_s, env2)``: the surface becomes ``env2`` at ``t_s`` (a time event: the flow stops
    there, the cells are rebuilt for the new surface, one row at t_s carries the new force,
    jumps it enables are applied at t_s)."""
    s = _Run(0.0, 0, float(x1), float(x2), int(q), _cell_of(env, x1, x2))
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    termination, message = "time", ""
    cells: dict[tuple[int, int], _Cell] = {}
    point, flow_to = sink.point, sink.flow
    t_step, env_after = surface_step if surface_step is not None else (math.inf, None)

    def cell_data() -> _Cell:
        c = cells.get((s.q, s.cell))
        if c is None:
            c = cells[(s.q, s.cell)] = _Cell(controller, env, s.q, s.cell, mass)
        return c

    def row() -> None:
        c = cell_data()
        x1, x2 = s.x1, s.x2
        f = c.f1 * x1 + c.f2 * x2
        law = c.law  # u = law(Measurement(x1, x2, f)), inlined
        u = law.kx1 * x1 + law.kx2 * x2 + law.kfc * f + law.u0
        point((s.t, float(s.j), x1, x2, f, f, float(s.q), u))

    row()
    while True:
        # jumps at the current instant (jump priority, tie-break on boundaries)
        n_here = 0
        while True:
            c = cell_data()
            fired = next((g for g, lg in c.ctrl if _fires(g, lg, c.flow, s.x1, s.x2)), None)
            if fired is None:
                break
            if s.j >= max_jumps:
                termination = "jumps"
                break
            if chatter_dwell > 0 and jumps and 0 < s.t - jumps[-1].t < chatter_dwell:
                termination = "zeno"
                message = (f"mode chatters: jumps {s.t - jumps[-1].t:.3g} s apart (< chatter_dwell"
                           f" = {chatter_dwell:g} s) at t = {s.t:.9g} s (j = {s.j})")
                break
            value = fired.measured(s.x1, s.x2, c.f1 * s.x1 + c.f2 * s.x2)
            jumps.append(Jump(s.t, s.j, s.q, fired.target, fired.signal, value))
            s.q, s.j = fired.target, s.j + 1
            row()
            n_here += 1
            if n_here > _ZENO_JUMPS:
                termination = "zeno"
                message = f"more than {_ZENO_JUMPS} jumps at t = {s.t:.9g} s (j = {s.j})"
                break
        if termination != "time":
            break
        if stop is not None and stop(s.t, s.q, s.x1, s.x2):
            termination, message = "stopped", f"stop condition held at t = {s.t:.9g} s"
            break
        remaining = duration - s.t
        if remaining <= 0.0:
            break
        c = cell_data()
        flow, cell_g = c.flow, c.cell_g
        if t_step < duration:
            remaining = t_step - s.t
        tau, idx = first_crossing(flow, s.x1, s.x2, c.guards, remaining)
        if idx == -2:
            termination = "diverged"
            message = f"state overflowed near t = {s.t + tau:.9g} s (j = {s.j})"
            break
        flow_to(c, s.x1, s.x2, s.t, tau, s.j)
        s.x1, s.x2 = flow.at(s.x1, s.x2, tau)
        s.t = s.t + tau if idx >= 0 else min(t_step, duration)
        if not (abs(s.x1) < _BOUND and abs(s.x2) < _BOUND):
            termination = "diverged"
            message = f"|x| exceeded {_BOUND:g} at t = {s.t:.9g} s (j = {s.j})"
            row()
            break
        if 0 <= idx < len(cell_g):
            target = cell_g[idx][1]
            if target == CONTACT and s.cell == FREE or target == FREE:
                s.x1 = 0.0  # the crossing coordinate, exactly
            row()
            if s.cell == FREE and target != FREE:
                contacts.append(ContactEvent(s.t, "impact", s.x2))
            elif target == FREE:
                contacts.append(ContactEvent(s.t, "release", s.x2))
            s.cell = target
        elif idx == -1 and t_step < duration and env_after is not None:
            # the time event: the new surface from t_step on (its force in the row)
            env, env_after, t_step = env_after, None, math.inf
            cells.clear()
            was_free = s.cell == FREE
            s.cell = _cell_of(env, s.x1, s.x2)
            if was_free != (s.cell == FREE):  # pragma: no cover - x1 is continuous
                raise AssertionError("a surface step cannot move x1")
            row()
            continue
        row()
        if idx == -1:
            break
    return Outcome(jumps, contacts, termination, message)



def simulate_exact(
    controller: Controller,
    env: KelvinVoigt,
    mass: float,
    x1: float,
    x2: float,
    q: int,
    duration: float,
    output_dt: float = 1e-3,
    max_jumps: int = 10_000,
    chatter_dwell: float = 0.0,
    stop: Callable[[float, int, float, float], bool] | None = None,
    surface_step: tuple[float, KelvinVoigt] | None = None,
) -> Solution:
    """Solve H_cl from ``(x1, x2, q)`` over ``[0, duration]`` with continuous measurement
    (``surface_step = (t_s, env2)``: the surface becomes env2 at t_s, see ``event_loop``).

    Rows are written on the grid ``k*output_dt`` and at every event (both sides of each
    jump and each contact change). Termination: "time", "jumps" (``max_jumps`` reached),
    "zeno" (more than 16 jumps at one instant, or two jumps closer than ``chatter_dwell`` s
    when that is > 0), "diverged" (state beyond 1e9), "stopped" (``stop`` held at an event).
    """
    trace = Trace()
    sampler = GridSampler(trace, output_dt, duration)
    o = event_loop(controller, env, mass, x1, x2, q, duration, sampler, max_jumps, chatter_dwell,
                   stop, surface_step)
    sampler.close()
    return Solution(trace, o.jumps, o.contacts, o.termination, o.message)
