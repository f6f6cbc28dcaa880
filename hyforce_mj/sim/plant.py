"""The small plant interface that the reduced model and the MuJoCo arm both implement.

Everything is expressed along the contact normal, in the paper's units (N, mm, s):
``x1`` is the penetration (x1 < 0: free, distance to the surface), ``x2 = x1'``, ``fc`` the
true normal contact force the surface exerts on the tool (>= 0 pushes the tool out).
The closed loop along the normal is the paper's reduced model ``m*x2' = u - fc`` (eq. 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class PlantState:
    """Normal-direction state: time t [s], x1 [mm], x2 [mm/s], true contact force fc [N]."""

    t: float
    x1: float
    x2: float
    fc: float


class StepPlant(Protocol):
    """A plant driven at a fixed control period with a zero-order-held normal force u [N]."""

    mass: float  #: apparent mass along the normal [N*s^2/mm]

    def state(self) -> PlantState:
        """The current normal-direction state (true values; the sensor adds noise)."""
        ...

    def step(self, u: float, dt: float) -> None:
        """Advance by ``dt`` seconds with the normal force command ``u`` [N] held constant."""
        ...
