"""Reference for figure 2: the reduced closed loop H_cl integrated by ``scipy.integrate.solve_ivp``
with terminal events, on exactly the same cells, flows and guards as ``events.simulate_exact``.

Each (mode q, contact cell) is the affine flow ``x1'' = -a0 x1 - a1 x2 + b0`` (``cells._flow``);
its exits are the cell boundaries (``cells._cell_guards``) and the controller's guards
(``cells._linear``), all of the form ``g = c1 x1 + c2 x2 + d`` crossing to ``g >= 0``: here
they are solve_ivp events (direction +1, terminal). Jumps at one instant use the same
tie-break (``events._fires``). Only the integrator differs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from hyforce_mj.core.contact import KelvinVoigt
from hyforce_mj.core.control import SwitchedController
from hyforce_mj.reduced.cells import CONTACT, FREE, _cell_guards, _cell_of, _flow, _linear
from hyforce_mj.reduced.events import _fires
from hyforce_mj.reduced.flows import Flow, LinearGuard


@dataclass
class IvpResult:
    """Switch (controller jump) times [s], contact-change times, final state, output rows."""

    switch_times: list[float] = field(default_factory=list)
    contact_times: list[float] = field(default_factory=list)
    x1: float = 0.0
    x2: float = 0.0
    q: int = 0
    rows: int = 0


def _event(g: LinearGuard):  # noqa: ANN202 - solve_ivp event callable
    def ev(_t: float, z: np.ndarray) -> float:
        return g.c1 * z[0] + g.c2 * z[1] + g.d

    ev.terminal = True  # type: ignore[attr-defined]
    ev.direction = 1.0  # type: ignore[attr-defined]
    return ev


def simulate_ivp(ctrl: SwitchedController, env: KelvinVoigt, mass: float, x1: float, x2: float,
                 q: int, duration: float, output_dt: float = 1e-3, rtol: float = 1e-12,
                 atol: float = 1e-14, method: str = "DOP853") -> IvpResult:
    """H_cl from (x1, x2, q) over [0, duration], output on the grid k*output_dt."""
    res = IvpResult()
    t, cell = 0.0, _cell_of(env, x1, x2)
    while True:
        for _ in range(17):  # jumps at this instant
            flow = _flow(ctrl.law(q), env, cell, mass)
            fired = next((g for g in ctrl.guards(q)
                          if _fires(g, _linear(g, env, cell), flow, x1, x2)), None)
            if fired is None:
                break
            q = fired.target
            res.switch_times.append(t)
        if t >= duration:
            break
        cg = _cell_guards(env, cell)
        guards = [g for g, _ in cg] + [_linear(g, env, cell) for g in ctrl.guards(q)]
        fl: Flow = flow

        def rhs(_t: float, z: np.ndarray, fl: Flow = fl) -> list[float]:
            return [z[1], -fl.a0 * z[0] - fl.a1 * z[1] + fl.b0]

        k0 = int(np.floor(t / output_dt)) + 1
        grid = np.arange(k0, int(np.floor(duration / output_dt)) + 1) * output_dt
        grid = np.append(grid[(grid > t) & (grid < duration)], duration)  # end: the final state
        sol = solve_ivp(rhs, (t, duration), [x1, x2], method=method, rtol=rtol, atol=atol,
                        t_eval=grid, events=[_event(g) for g in guards])
        res.rows += len(sol.t)
        hit = [i for i, te in enumerate(sol.t_events) if len(te)]
        if not hit:
            t, x1, x2 = duration, float(sol.y[0, -1]), float(sol.y[1, -1])
            continue
        i = min(hit, key=lambda k: sol.t_events[k][0])
        t = float(sol.t_events[i][0])
        x1, x2 = (float(v) for v in sol.y_events[i][0])
        if i < len(cg):  # contact change
            target = cg[i][1]
            if target == CONTACT and cell == FREE or target == FREE:
                x1 = 0.0
            res.contact_times.append(t)
            cell = target
        else:  # controller guard: jump here (the event is its crossing)
            q = ctrl.guards(q)[i - len(cg)].target
            res.switch_times.append(t)
    res.x1, res.x2, res.q = x1, x2, q
    return res
