"""The small plant interface that the reduced model and the MuJoCo arm both implement.

Everything is expressed along the contact normal, in the paper's units (N, mm, s):
``x1`` is the penetration (x1 < 0: free, distance to the surface), ``x2 = x1'``, ``fc`` the
true normal contact force the surface exerts on the tool (>= 0 pushes the tool out).
The closed loop along the normal is the paper's reduced model ``m*x2' = u - fc`` (eq. 4).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from .trajectory import ContactEvent, Solution


@dataclass(frozen=True, slots=True)
class PlantState:
    """Normal-direction state: time t [s], x1 [mm], x2 [mm/s], true contact force fc [N]."""

    t: float
    x1: float
    x2: float
    fc: float


@dataclass(frozen=True)
class Capabilities:
    """What a plant offers beyond ``mass``, ``state`` and ``step``, declared (None: it does
    not); the run loop uses exactly these, it never probes a plant for methods.

    * ``contact_events()``: the exact contact changes since the last call (else the loop
      interpolates them between samples); the reduced plant's;
    * ``observe_mode(t, q)``: told the controller's mode at every sample (the arm's [task]
      starts its path at the first force mode);
    * ``wrist_force()``: a wrist force sensor's reading along the normal [N] (the arm's);
    * ``metrics()``: the plant's own metrics at the end of a run (the arm's inner loop:
      ``summary.ArmMetrics.from_plant``);
    * ``task_summary(solution, fd)``: a task's block of the summary (the arm's [task]:
      ``sliding``), None without a task;
    * ``blocks(controller, sensor, period, stop, refused)``: the plant's compiled closed
      loop for a run (``stop``: None or a ``core.certificate.QuadraticStop``): an object
      with ``run(q0, duration, max_jumps, penetration_limit, chatter_dwell, progress) ->
      Solution`` (the sampled loop's Solution), or None for the Python loop; ``refused`` is
      the loop's own reason not to (the arm's: arm/blocks.py).
    """

    contact_events: Callable[[], list[ContactEvent]] | None = None
    observe_mode: Callable[[float, int], None] | None = None
    wrist_force: Callable[[], float] | None = None
    metrics: Callable[[], dict[str, Any]] | None = None
    task_summary: Callable[[Solution, float], dict[str, Any] | None] | None = None
    blocks: Callable[[Any, Any, float, Any, str | None], Any] | None = None


class StepPlant(Protocol):
    """A plant driven at a fixed control period with a zero-order-held normal force u [N]."""

    mass: float  #: apparent mass along the normal [N*s^2/mm]
    capabilities: Capabilities  #: what else it offers (declared, see :class:`Capabilities`)

    def state(self) -> PlantState:
        """The current normal-direction state (true values; the sensor adds noise)."""
        ...

    def step(self, u: float, dt: float) -> None:
        """Advance by ``dt`` seconds with the normal force command ``u`` [N] held constant."""
        ...
