"""The cells of the reduced model and their affine closed loop (paper eqs. 4-7).

Plant ``m*x2' = u - fc``, ``x1' = x2`` (N, mm, s). The state space is split in cells:
``FREE`` (x1 < 0, fc = 0), ``CONTACT`` (fc = ke*x1 + be*x2), and for the unilateral
contact ``RELEASED`` (x1 >= 0 but ke*x1 + be*x2 < 0, so fc = 0). In each (q, cell) the
closed loop is affine in companion form and flows exactly (``flows.Flow``); its exits are
the cell boundaries (x1 = 0, fc = 0) and the controller's guards (fc = gamma1, fc = gamma2),
all linear in the state there (``flows.LinearGuard``). Shared by the event loop
(``events``), the output grid (``grid``) and ``plant.ReducedPlant``.
"""

from __future__ import annotations

from ..core.contact import KelvinVoigt
from ..core.control import Affine, Controller, JumpGuard
from .flows import Flow, LinearGuard

FREE, CONTACT, RELEASED = 0, 1, 2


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


def _linear(g: JumpGuard, env: KelvinVoigt, cell: int) -> LinearGuard:
    """Controller guard ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``g.coefficients``) as an affine
    function of the state in ``cell``, where ``fc = f1*x1 + f2*x2``: every guard (the built-in
    laws' thresholds and ``affine.AffineGuard``) goes through this one line."""
    w1, w2, w3, w0 = g.coefficients
    if w3 == 0.0:
        return LinearGuard(w1, w2, w0)
    f1, f2 = _fc_coeffs(env, cell)
    # (w3*f1, not 0.0 + w3*f1, when w1 = 0: the same bits, signed zeros included)
    return LinearGuard(w3 * f1 if w1 == 0.0 else w1 + w3 * f1,
                       w3 * f2 if w2 == 0.0 else w2 + w3 * f2, w0)


class _Cell:
    """Constants of one (mode q, contact cell) of a run: law, flow and guards."""

    __slots__ = ("q", "law", "flow", "f1", "f2", "cell_g", "ctrl", "guards")

    def __init__(self, controller: Controller, env: KelvinVoigt, q: int, cell: int,
                 mass: float) -> None:
        self.q = q
        self.law = controller.law(q)
        self.flow = _flow(self.law, env, cell, mass)
        self.f1, self.f2 = _fc_coeffs(env, cell)
        self.cell_g = _cell_guards(env, cell)
        self.ctrl = [(g, _linear(g, env, cell)) for g in controller.guards(q)]
        self.guards = [lg for lg, _ in self.cell_g] + [lg for _, lg in self.ctrl]
