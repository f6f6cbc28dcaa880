"""Controllers: small pure objects shared by the reduced model and the MuJoCo arm.

A controller maps a measurement ``y = (x1, x2, fc)`` (mm, mm/s, N) and its logic state
``q`` (0 = position, 1 = force) to the normal force input ``u`` [N] and the next ``q``.
The same ``jump`` decides the mode on both plants. For the exact reduced simulator each
controller also exposes its flow law as an affine map and its jump set as guards. The
three laws below are instances of the one mechanism of ``hyforce_mj.core.affine`` (each runs
as its ``AffineController``, ``.machine``; their thresholds are ``Guard`` specs).

Laws (paper eqs. 6-7, mass ``m`` [N*s^2/mm]; kp [1/s^2] and kd [1/s] are per unit mass)::

    position  kP = m*(-kp*(x1 - x1d) - kd*x2)
    force     kF = fc + kf*(fd - fc)                       (measured-force feed-forward)

Switching logics (all decide on the *measured* signal only):

* ``HybridHysteresis`` (Hc, Sec. IV): q 0 -> 1 when fc >= gamma2, q 1 -> 0 when fc <= gamma1.
* ``Discontinuous`` (Sec. III): q 0 -> 1 when x1 >= 0, q 1 -> 0 when x1 < 0.
* ``Threshold``: one threshold, no hysteresis: 0 -> 1 when fc >= gamma, 1 -> 0 when fc < gamma.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Protocol

from .affine import Affine, AffineController, AffineGuard, Measurement

__all__ = ["LAWS", "Affine", "Controller", "Discontinuous", "ForceLaw", "Guard",
           "HybridHysteresis", "JumpGuard", "Measurement", "PositionPD", "SampledController",
           "SwitchedController", "Threshold"]

Signal = Literal["x1", "fc"]
LAWS: tuple[str, ...] = ("hybrid", "discontinuous", "threshold")


@dataclass(frozen=True, slots=True)
class Guard:
    """Jump set piece: jump to ``target`` when ``signal`` >= (``sense`` = +1) or <= (-1)
    ``threshold``; ``strict`` makes the inequality strict (> or <)."""

    signal: Signal
    threshold: float
    sense: int
    target: int
    strict: bool = False

    def active(self, y: Measurement) -> bool:
        v = y.x1 if self.signal == "x1" else y.fc
        d = self.sense * (v - self.threshold)
        return d > 0.0 if self.strict else d >= 0.0

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """The guard as ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``(w1, w2, w3, w0)``): the form
        the exact simulator locates (``cells._linear``), shared with ``affine.AffineGuard``."""
        s = float(self.sense)
        if self.signal == "x1":
            return (s, 0.0, 0.0, -s * self.threshold)
        return (0.0, 0.0, s, -s * self.threshold)

    def measured(self, x1: float, x2: float, fc: float) -> float:
        """The value of the guard's signal (``Jump.value``): x1 [mm] or fc [N]."""
        return x1 if self.signal == "x1" else fc


@dataclass(frozen=True, slots=True)
class PositionPD:
    """Eq. 6: ``u = m*(-kp*(x1 - x1d) - kd*x2)``; x1d [mm] lies inside the surface."""

    kp: float
    kd: float
    x1d: float
    mass: float = 1.0

    def affine(self) -> Affine:
        m = self.mass
        return Affine(-m * self.kp, -m * self.kd, 0.0, m * self.kp * self.x1d)


@dataclass(frozen=True, slots=True)
class ForceLaw:
    """Eq. 7: ``u = fc + kf*(fd - fc)`` with fd [N] and dimensionless kf."""

    kf: float
    fd: float

    def affine(self) -> Affine:
        return Affine(0.0, 0.0, 1.0 - self.kf, self.kf * self.fd)


class JumpGuard(Protocol):
    """What the simulators read from a guard (``Guard``, ``affine.AffineGuard``): it holds when
    ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``> 0`` if ``strict``), ``coefficients`` being
    ``(w1, w2, w3, w0)``, and jumps to mode ``target``."""

    @property
    def target(self) -> int: ...

    @property
    def strict(self) -> bool: ...

    @property
    def signal(self) -> str: ...

    @property
    def threshold(self) -> float: ...

    @property
    def coefficients(self) -> tuple[float, float, float, float]: ...

    def measured(self, x1: float, x2: float, fc: float) -> float: ...

    def active(self, y: Measurement) -> bool: ...


class Controller(Protocol):
    """What the run loops use from a controller (``run(..., controller=...)`` takes any
    object with these methods; the built-in laws below implement them).

    ``output`` and ``settle`` drive the sampled loop (``run.run_sampled``, either plant);
    ``law`` and ``guards`` let the exact simulator (``events.simulate_exact``) flow the
    closed loop in closed form and locate its jumps, so they must describe the same law."""

    def law(self, q: int) -> Affine:
        """The flow law of mode ``q`` as an affine map of the measurement."""
        ...

    def guards(self, q: int) -> Sequence[JumpGuard]:
        """The jump set of mode ``q`` (the first active guard's target is the next mode)."""
        ...

    def output(self, q: int, y: Measurement) -> float:
        """The input ``u`` [N] in mode ``q`` for the measurement ``y``."""
        ...

    def settle(self, q: int, y: Measurement) -> int:
        """The mode after applying the jumps ``y`` enables at one sampling instant."""
        ...


class SampledController(Protocol):
    """A controller in Python for the sampled loop (``run(scenario, controller=obj)`` on
    the reduced plant or the arm): called once at every sampling instant ``t_k``, it may
    keep any state of its own (filters, timers) and be nonlinear.

    ``update(t, q, y)`` gets the time [s], the current mode ``q`` (the scenario's
    ``initial.q`` at the first sample, then what it returned last) and the measurement
    ``y`` (x1 [mm], x2 [mm/s], fc [N], noisy as the scenario's ``[noise]`` says) and returns
    ``(q_next, u)``: the mode after this instant (a change is logged as one jump) and the
    input ``u`` [N] held until the next sample. Optional: ``reset()`` (called before each
    run, so that one object can run several times), ``name`` (the summary's ``law``),
    ``modes`` (mode names). The run uses the exact simulator only for objects that also
    describe their flow and jump sets (:class:`Controller`); a SampledController always
    runs sampled (period: ``noise.sample_time``, else ``run.output_dt`` on the reduced
    plant, ``arm.control_period`` on the arm)."""

    def update(self, t: float, q: int, y: Measurement) -> tuple[int, float]:
        """``(next mode, u [N])`` at the sampling instant ``t`` [s]."""
        ...


@dataclass(frozen=True)
class _Switched:
    """Shared machinery: two laws (q = 0 position, q = 1 force) and per-mode guards, run as
    an instance of the one mechanism, ``affine.AffineController`` (modes "position",
    "force"; each ``Guard`` of ``guard_specs`` as the ``AffineGuard`` of its coefficients)."""

    position: PositionPD
    force: ForceLaw

    @cached_property
    def machine(self) -> AffineController:
        """This law as an ``AffineController`` (the object every method below delegates to)."""
        table = tuple(tuple(AffineGuard(*g.coefficients, target=g.target, strict=g.strict)
                            for g in self.guard_specs(q)) for q in (0, 1))
        return AffineController(("position", "force"),
                                (self.position.affine(), self.force.affine()), table,
                                name=str(getattr(self, "name", "switched")))

    @property
    def modes(self) -> tuple[str, ...]:
        return self.machine.modes

    def law(self, q: int) -> Affine:
        return self.machine.laws[q]

    def guard_specs(self, q: int) -> tuple[Guard, ...]:
        """The jump set of mode ``q`` as thresholds (``Guard``)."""
        raise NotImplementedError

    def guards(self, q: int) -> tuple[AffineGuard, ...]:
        return self.machine.guard_table[q]

    def output(self, q: int, y: Measurement) -> float:
        """Input ``u`` [N] in mode ``q`` for measurement ``y``."""
        return self.machine.output(q, y)

    def jump(self, q: int, y: Measurement) -> int:
        """Next logic state: the target of the first active guard, else ``q`` (flow)."""
        return self.machine.jump(q, y)

    def settle(self, q: int, y: Measurement, max_jumps: int = 4) -> int:
        """Apply jumps until ``y`` is in the flow set of the mode (at one sampling instant)."""
        return self.machine.settle(q, y, max_jumps)


@dataclass(frozen=True)
class HybridHysteresis(_Switched):
    """The hybrid controller Hc: hysteresis on the measured contact force only."""

    gamma1: float = 0.0
    gamma2: float = 1.0
    name: str = "hybrid"

    def guard_specs(self, q: int) -> tuple[Guard, ...]:
        if q == 0:
            return (Guard("fc", self.gamma2, +1, 1),)
        return (Guard("fc", self.gamma1, -1, 0),)


@dataclass(frozen=True)
class Discontinuous(_Switched):
    """Sec. III baseline: position law out of contact (x1 < 0), force law in contact."""

    name: str = "discontinuous"

    def guard_specs(self, q: int) -> tuple[Guard, ...]:
        if q == 0:
            return (Guard("x1", 0.0, +1, 1),)
        return (Guard("x1", 0.0, -1, 0, strict=True),)


@dataclass(frozen=True)
class Threshold(_Switched):
    """Baseline: a single force threshold ``gamma`` without hysteresis."""

    gamma: float = 1.0
    name: str = "threshold"

    def guard_specs(self, q: int) -> tuple[Guard, ...]:
        if q == 0:
            return (Guard("fc", self.gamma, +1, 1),)
        return (Guard("fc", self.gamma, -1, 0, strict=True),)


SwitchedController = HybridHysteresis | Discontinuous | Threshold
