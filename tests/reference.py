"""An independent reference for the reduced hybrid loop: scipy's solve_ivp (DOP853) with
event location, written from the paper's equations, not from hyforce_mj.reduced (events, cells)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp


@dataclass
class Params:
    ke: float
    be: float
    kp: float
    kd: float
    x1d: float
    kf: float
    fd: float
    gamma1: float
    gamma2: float
    law: str = "hybrid"  # hybrid | discontinuous | threshold
    mass: float = 1.0
    unilateral: bool = False


def fc(p: Params, x1: float, x2: float) -> float:
    if x1 < 0:
        return 0.0
    f = p.ke * x1 + p.be * x2
    return max(f, 0.0) if p.unilateral else f


def rhs(p: Params, q: int, incontact: bool):
    def f(_t: float, x: np.ndarray) -> list[float]:
        x1, x2 = x
        F = (p.ke * x1 + p.be * x2) if incontact else 0.0
        if p.unilateral and F < 0:
            F = 0.0
        u = p.mass * (-p.kp * (x1 - p.x1d) - p.kd * x2) if q == 0 else F + p.kf * (p.fd - F)
        return [x2, (u - F) / p.mass]
    return f


def simulate(p: Params, x0: tuple[float, float], q0: int, T: float):
    """Returns (switch times, impact times, release times, final state, final q)."""
    t, x, q = 0.0, np.array(x0, float), q0
    incontact = x[0] >= 0
    switches, impacts, releases = [], [], []
    thr_lo = p.gamma2 if p.law == "threshold" else p.gamma1
    for _ in range(200):
        evs = []

        def contact_ev(_t, y):
            return y[0]
        contact_ev.terminal = True
        contact_ev.direction = 1 if not incontact else -1
        evs.append(contact_ev)
        if p.law == "discontinuous":
            pass  # the contact event is the switch
        else:
            def force_ev(_t, y, _q=q, _c=incontact):
                F = (p.ke * y[0] + p.be * y[1]) if _c else 0.0
                return F - (p.gamma2 if _q == 0 else thr_lo)
            force_ev.terminal = True
            force_ev.direction = 1 if q == 0 else -1
            evs.append(force_ev)
        sol = solve_ivp(rhs(p, q, incontact), (t, T), x, method="DOP853", rtol=1e-12,
                        atol=1e-14, events=evs)
        x = sol.y[:, -1]
        t = sol.t[-1]
        if sol.status == 0:
            break
        if sol.t_events[0].size:  # contact change
            x[0] = 0.0
            if not incontact:
                impacts.append((t, x[1]))
            else:
                releases.append((t, x[1]))
            incontact = not incontact
            if p.law == "discontinuous":
                nq = 1 if incontact else 0
                if nq != q:
                    switches.append(t)
                    q = nq
            elif not incontact and q == 1 and p.gamma1 >= 0.0:
                # fc = 0 <= gamma1 out of contact: force -> position
                if 0.0 <= thr_lo and p.law == "hybrid":
                    switches.append(t)
                    q = 0
            elif incontact and q == 0 and p.be * x[1] >= p.gamma2:
                switches.append(t)
                q = 1
        else:
            switches.append(t)
            q = 1 - q
    return switches, impacts, releases, x, q
