"""The reduced closed loop H_cl, simulated exactly as a hybrid system (paper eqs. 4-7).

Plant ``m*x2' = u - fc``, ``x1' = x2`` (N, mm, s). The state space is split in cells:
``FREE`` (x1 < 0, fc = 0), ``CONTACT`` (fc = ke*x1 + be*x2), and for the unilateral
contact ``RELEASED`` (x1 >= 0 but ke*x1 + be*x2 < 0, so fc = 0). In each (q, cell) the
closed loop is affine in companion form and flows exactly (``flows.Flow``); every guard
(x1 = 0, fc = 0, fc = gamma1, fc = gamma2) is located to machine precision, and jumps
are applied there. Two drivers:

* ``simulate_exact``: continuous, noise-free measurement (the paper's H_cl);
* ``ReducedPlant``: a ``StepPlant`` flowing exactly under a zero-order-held ``u``, used by
  the sampled/noisy loop in ``run.py`` exactly like the MuJoCo arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contact import KelvinVoigt
from .control import Affine, Guard, Measurement, SwitchedController
from .flows import Flow, LinearGuard, first_crossing
from .plant import PlantState
from .trajectory import ContactEvent, Jump, Solution, Trace

FREE, CONTACT, RELEASED = 0, 1, 2
_ZENO_JUMPS = 16  # jumps at one instant before the Zeno guard stops the run
_BOUND = 1e9  # |x1| [mm] or |x2| [mm/s] beyond this is divergence


def _cell_of(env: KelvinVoigt, x1: float, x2: float) -> int:
    if x1 < 0.0:
        return FREE
    if env.kind == "unilateral" and env.ke * x1 + env.be * x2 < 0.0:
        return RELEASED
    return CONTACT


def _fc_coeffs(env: KelvinVoigt, cell: int) -> tuple[float, float]:
    return (env.ke, env.be) if cell == CONTACT else (0.0, 0.0)


def _flow(law: Affine, env: KelvinVoigt, cell: int, mass: float) -> Flow:
    f1, f2 = _fc_coeffs(env, cell)
    k = law.kfc - 1.0
    return Flow(-(law.kx1 + k * f1) / mass, -(law.kx2 + k * f2) / mass, law.u0 / mass)


def _cell_guards(env: KelvinVoigt, cell: int) -> list[tuple[LinearGuard, int]]:
    """Cell boundaries as (guard, target cell)."""
    if cell == FREE:
        return [(LinearGuard(1.0, 0.0, 0.0), CONTACT)]
    out = [(LinearGuard(-1.0, 0.0, 0.0), FREE)]
    if env.kind == "unilateral":
        if cell == CONTACT:
            out.append((LinearGuard(-env.ke, -env.be, 0.0), RELEASED))
        else:
            out.append((LinearGuard(env.ke, env.be, 0.0), CONTACT))
    return out


def _linear(g: Guard, env: KelvinVoigt, cell: int) -> LinearGuard:
    """Controller guard as an affine function of the state in ``cell``."""
    s = float(g.sense)
    if g.signal == "x1":
        return LinearGuard(s, 0.0, -s * g.threshold)
    f1, f2 = _fc_coeffs(env, cell)
    return LinearGuard(s * f1, s * f2, -s * g.threshold)


def _fires(g: Guard, lg: LinearGuard, flow: Flow, x1: float, x2: float) -> bool:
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


def simulate_exact(
    controller: SwitchedController,
    env: KelvinVoigt,
    mass: float,
    x1: float,
    x2: float,
    q: int,
    duration: float,
    output_dt: float = 1e-3,
    max_jumps: int = 10_000,
    chatter_dwell: float = 0.0,
) -> Solution:
    """Solve H_cl from ``(x1, x2, q)`` over ``[0, duration]`` with continuous measurement.

    Rows are written on the grid ``k*output_dt`` and at every event (both sides of each
    jump and each contact change). Termination: "time", "jumps" (``max_jumps`` reached),
    "zeno" (more than 16 jumps at one instant, or two jumps closer than ``chatter_dwell`` s
    when that is > 0), "diverged" (state beyond 1e9).
    """
    s = _Run(0.0, 0, float(x1), float(x2), int(q), _cell_of(env, x1, x2))
    trace = Trace()
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    termination, message = "time", ""

    def fc_of(cell: int, a: float, b: float) -> float:
        f1, f2 = _fc_coeffs(env, cell)
        return f1 * a + f2 * b

    def row() -> None:
        f = fc_of(s.cell, s.x1, s.x2)
        u = controller.law(s.q)(Measurement(s.x1, s.x2, f))
        trace.add(s.t, s.j, s.x1, s.x2, f, f, s.q, u)

    row()
    while True:
        # jumps at the current instant (jump priority, tie-break on boundaries)
        n_here = 0
        while True:
            flow = _flow(controller.law(s.q), env, s.cell, mass)
            fired = next(
                (g for g in controller.guards(s.q) if _fires(g, _linear(g, env, s.cell), flow,
                                                             s.x1, s.x2)), None)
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
            value = s.x1 if fired.signal == "x1" else fc_of(s.cell, s.x1, s.x2)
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
        remaining = duration - s.t
        if remaining <= 0.0:
            break
        cell_g = _cell_guards(env, s.cell)
        ctrl_g = [(g, _linear(g, env, s.cell)) for g in controller.guards(s.q)]
        guards = [lg for lg, _ in cell_g] + [lg for _, lg in ctrl_g]
        tau, idx = first_crossing(flow, s.x1, s.x2, guards, remaining)
        if idx == -2:
            termination = "diverged"
            message = f"state overflowed near t = {s.t + tau:.9g} s (j = {s.j})"
            break
        # output grid strictly inside (t, t + tau)
        k0 = math.floor(s.t / output_dt) + 1
        grid = np.arange(k0, math.floor((s.t + tau) / output_dt) + 1) * output_dt
        grid = grid[(grid > s.t) & (grid < s.t + tau)]
        if grid.size:
            y1, y2 = flow.state(s.x1, s.x2, grid - s.t)
            f1, f2 = _fc_coeffs(env, s.cell)
            law = controller.law(s.q)
            fcv = f1 * y1 + f2 * y2
            uv = law.kx1 * y1 + law.kx2 * y2 + law.kfc * fcv + law.u0
            blk = np.column_stack([grid, np.full_like(grid, s.j), y1, y2, fcv, fcv,
                                   np.full_like(grid, s.q), uv])
            trace.extend(blk)
        s.x1, s.x2 = flow.at(s.x1, s.x2, tau)
        s.t = s.t + tau if idx >= 0 else duration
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
        row()
        if idx == -1:
            break
    return Solution(trace, jumps, contacts, termination, message)


class ReducedPlant:
    """The paper's 1-D plant as a ``StepPlant``: exact flow under a held input ``u`` [N]."""

    def __init__(self, env: KelvinVoigt, mass: float, x1: float, x2: float) -> None:
        self.env, self.mass = env, float(mass)
        self.t, self.x1, self.x2 = 0.0, float(x1), float(x2)
        self.cell = _cell_of(env, x1, x2)
        self.events: list[ContactEvent] = []

    def state(self) -> PlantState:
        f1, f2 = _fc_coeffs(self.env, self.cell)
        return PlantState(self.t, self.x1, self.x2, f1 * self.x1 + f2 * self.x2)

    def drain_events(self) -> list[ContactEvent]:
        out, self.events = self.events, []
        return out

    def step(self, u: float, dt: float) -> None:
        law = Affine(0.0, 0.0, 0.0, float(u))
        t_end = self.t + dt
        for _ in range(1000):
            remaining = t_end - self.t
            if remaining <= 0.0:
                break
            flow = _flow(law, self.env, self.cell, self.mass)
            cell_g = _cell_guards(self.env, self.cell)
            tau, idx = first_crossing(flow, self.x1, self.x2, [g for g, _ in cell_g], remaining)
            self.x1, self.x2 = flow.at(self.x1, self.x2, tau)
            if idx < 0:
                self.t = t_end
                break
            self.t += tau
            target = cell_g[idx][1]
            if self.cell == FREE or target == FREE:
                self.x1 = 0.0
                kind = "impact" if self.cell == FREE else "release"
                self.events.append(ContactEvent(self.t, kind, self.x2))
            self.cell = target
