"""Running a scenario: ``run`` (the public entry) and the sampled loop both plants share.

* reduced plant, continuous noise-free measurement (``noise.sample_time = 0``):
  the exact hybrid simulation ``hybrid.simulate_exact``;
* otherwise the sampled loop ``run_sampled``: at each ``t_k`` measure (sensing.Sensor),
  settle the logic state with the controller's own ``jump``, hold ``u`` for one period.
  The reduced plant and the MuJoCo arm go through the same loop and the same controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..core.contact import KelvinVoigt
from ..core.control import Controller, Measurement, SampledController
from ..errors import InputError, RunError
from ..reduced.hybrid import ReducedPlant, simulate_exact
from ..scenario import Scenario, as_scenario
from ..sim.budget import Estimate, Limits, estimate_run
from ..sim.budget import limits as make_limits
from ..sim.plant import StepPlant
from ..sim.sensing import Sensor
from ..sim.trajectory import ContactEvent, Jump, Metrics, Solution, Trace
from .summary import ArmMetrics, Summary, summarize

PENETRATION_LIMIT = 100.0  #: a run stops as diverged past this multiple of the expected
Progress = Callable[[float], None]
#: called at every sample, before the plant steps: (plant, t [s], q, measurement, u [N])
Observer = Callable[[StepPlant, float, int, Measurement, float], None]
#: the caller's stop condition on the true state: (t [s], q, x1 [mm], x2 [mm/s]) -> stop now
Stop = Callable[[float, int, float, float], bool]


@dataclass
class RunResult:
    """One run: its scenario, the solution on the hybrid time domain (t, j), named arrays.

    Arrays (length N: the output samples, plus two rows with the same ``t`` per jump, the
    HyEQ convention): ``t`` [s], ``j`` (jumps so far, int), ``x1`` [mm] penetration (< 0:
    free), ``x2`` [mm/s], ``fc`` [N] true contact force, ``fm`` [N] measured force, ``q``
    (mode, int: 0 position, 1 force), ``u`` [N] input; ``data`` is all of them as an
    (N, 8) array (columns ``trajectory.COLUMNS``). ``metrics`` and ``summary`` are the typed
    headline numbers; ``summary.to_dict()`` is ``summary.json``."""

    scenario: Scenario
    solution: Solution
    plant: str  #: "reduced" | "arm"
    sample_time: float  #: control/sensor period [s]; 0 for the exact continuous simulation
    arm: ArmMetrics | None = None  #: inner-loop metrics of an arm run
    law: str | None = None  #: the controller's name if one was given to ``run``
    #: mode names by index q (jumps.csv's from_mode, to_mode): an affine law's, a given
    #: controller's ``modes``, else ("position", "force")
    modes: tuple[str, ...] = ("position", "force")

    @property
    def data(self) -> np.ndarray:
        return self.solution.data

    @property
    def t(self) -> np.ndarray:
        return self.solution.column("t")

    @property
    def j(self) -> np.ndarray:
        return self.solution.column("j").astype(np.int64)

    @property
    def x1(self) -> np.ndarray:
        return self.solution.column("x1")

    @property
    def x2(self) -> np.ndarray:
        return self.solution.column("x2")

    @property
    def fc(self) -> np.ndarray:
        return self.solution.column("fc")

    @property
    def fm(self) -> np.ndarray:
        return self.solution.column("fm")

    @property
    def q(self) -> np.ndarray:
        return self.solution.column("q").astype(np.int64)

    @property
    def u(self) -> np.ndarray:
        return self.solution.column("u")

    @property
    def jumps(self) -> list[Jump]:
        return self.solution.jumps

    @property
    def contacts(self) -> list[ContactEvent]:
        return self.solution.contacts

    @property
    def failed(self) -> bool:
        """Diverged or stopped as Zeno (the CLI's exit 3)."""
        return self.solution.failed

    @cached_property
    def metrics(self) -> Metrics:
        """Switches, bounces, impact, final state, termination (cheap: no provenance)."""
        return self.solution.metrics()

    @cached_property
    def summary(self) -> Summary:
        """The metrics with the arm's and the run's context (design, scenario, versions)."""
        return summarize(self.metrics, self.arm, self.scenario, self.plant, self.sample_time,
                         self.law, self.solution.contacts, self.solution.jumps)


def expected_penetration(sc: Scenario) -> float:
    """Scale of the largest penetration a sound run reaches [mm]: the larger of the
    force-loop and set-point equilibria, fd/ke and x1d, and the start's magnitude."""
    return max(sc.fd / sc.environment.ke, sc.x1d, abs(sc.initial.x1), 1e-6)


def run_sampled(
    plant: StepPlant,
    controller: Controller | SampledController,
    sensor: Sensor,
    q0: int,
    duration: float,
    period: float,
    max_jumps: int = 10_000,
    penetration_limit: float = math.inf,
    progress: Progress | None = None,
    observer: Observer | None = None,
    chatter_dwell: float = 0.0,
    stop: Stop | None = None,
) -> Solution:
    """Sampled closed loop: measure, jump (controller.settle), hold u for ``period`` s.

    Stops as "stopped" at the first sample (after its jumps and trace row) where
    ``stop(t, q, x1, x2)`` is true (true state), as "diverged" (state not finite or x1
    beyond ``penetration_limit`` mm) with the time and step, as "zeno" when two jumps come
    closer than ``chatter_dwell`` s (if > 0), and as "jumps" after ``max_jumps`` switches.
    A ``RunError`` of the plant (e.g. the arm's own divergence check) ends the run as
    "diverged" with its message.
    """
    n = int(round(duration / period))
    trace = Trace()
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    q, j = int(q0), 0
    termination, message = "time", ""
    drain = getattr(plant, "drain_events", None)
    observe_mode = getattr(plant, "observe_mode", None)  # the arm's [task] start
    prev = plant.state()
    every = max(1, n // 100)
    update = sampled_update(controller)
    law: Any = controller  # a Controller when update is None
    u_held = 0.0
    for k in range(n + 1):
        s = plant.state()
        if not (math.isfinite(s.x1) and math.isfinite(s.x2) and math.isfinite(s.fc)):
            termination, message = "diverged", f"state not finite at t = {s.t:.6g} s (step {k})"
            break
        if s.x1 > penetration_limit:
            termination = "diverged"
            message = (f"penetration {s.x1:.6g} mm passed the limit {penetration_limit:.6g} mm "
                       f"at t = {s.t:.6g} s (step {k})")
            break
        if drain is not None:
            contacts.extend(drain())
        elif k > 0:
            contacts.extend(_contact_from_samples(prev, s))
        y = sensor.measure(s)
        if update is not None:  # a SampledController: one call per sample, its own state
            nq, u = update(s.t, q, y)
            nq, u = int(nq), float(u)
            chain = [nq] if nq != q else []
        else:
            chain = _chain(controller, q, y)
        for nq in chain:
            if j >= max_jumps:
                termination, message = "jumps", f"max_jumps = {max_jumps} reached at t = {s.t:.6g} s"
                break
            signal, value = _fired(controller, q, y)
            if chatter_dwell > 0 and jumps and 0 < s.t - jumps[-1].t < chatter_dwell:
                # (jumps at one instant, an affine law's chain, are not chatter: as hybrid.py)
                termination = "zeno"
                message = (f"mode chatters: jumps {s.t - jumps[-1].t:.3g} s apart "
                           f"(< chatter_dwell = {chatter_dwell:g} s) at t = {s.t:.6g} s (step {k})")
                break
            if len(chain) > _ZENO_JUMPS:
                termination = "zeno"
                message = f"more than {_ZENO_JUMPS} jumps at t = {s.t:.6g} s (step {k})"
                break
            jumps.append(Jump(s.t, j, q, nq, signal, value))
            pre = u_held if update is not None else law.output(q, y)
            trace.add(s.t, j, s.x1, s.x2, s.fc, y.fc, q, pre)  # (t, j) side
            j += 1
            q = nq
        if termination != "time":
            break
        if update is None:
            u = law.output(q, y)
        u_held = u
        trace.add(s.t, j, s.x1, s.x2, s.fc, y.fc, q, u)
        if observe_mode is not None:
            observe_mode(s.t, q)
        if observer is not None:
            observer(plant, s.t, q, y, u)
        if k == n:
            break
        if stop is not None and stop(s.t, q, s.x1, s.x2):
            termination, message = "stopped", f"stop condition held at t = {s.t:.6g} s (step {k})"
            break
        prev = s
        try:
            plant.step(u, period)
        except RunError as e:
            termination, message = "diverged", str(e)
            break
        if progress is not None and k % every == 0:
            progress(k / n)
    return Solution(trace, jumps, contacts, termination, message)


_ZENO_JUMPS = 16  # jumps at one sampling instant before the run stops as "zeno" (as hybrid.py)


def sampled_update(controller: Any) -> Callable[[float, int, Measurement], tuple[int, float]] | None:
    """The ``update`` of a :class:`~hyforce_mj.core.control.SampledController` (an object with
    ``update`` and without ``settle``), reset first if it has ``reset``; None for a
    ``Controller`` (``settle``/``output``)."""
    if hasattr(controller, "settle") or not hasattr(controller, "update"):
        return None
    reset = getattr(controller, "reset", None)
    if reset is not None:
        reset()
    update: Callable[[float, int, Measurement], tuple[int, float]] = controller.update
    return update


def _chain(controller: Any, q: int, y: Measurement) -> list[int]:
    """The modes ``controller`` jumps through at one sample from ``q`` (one jump each; at
    most _ZENO_JUMPS + 1): its ``jump`` step by step if it has one, else one ``settle``."""
    step = getattr(controller, "jump", None)
    if step is None:
        nq = controller.settle(q, y)
        return [nq] if nq != q else []
    out: list[int] = []
    for _ in range(_ZENO_JUMPS + 1):
        nq = step(q, y)
        if nq == q:
            break
        out.append(nq)
        q = nq
    return out


def _fired(controller: Any, q: int, y: Measurement) -> tuple[str, float]:
    """``(signal, value)`` of a jump from ``q`` at ``y`` (``Jump``): the first active guard's
    (its first guard's if none is; "python" and the measured fc for a controller without
    guards)."""
    guards = getattr(controller, "guards", None)
    gs = guards(q) if guards is not None else ()
    if not gs:
        return "python", y.fc
    g = next((g for g in gs if g.active(y)), gs[0])
    measured = getattr(g, "measured", None)
    if measured is None:
        return g.signal, (y.x1 if g.signal == "x1" else y.fc)
    return g.signal, float(measured(y.x1, y.x2, y.fc))


def _modes(controller: Any) -> tuple[str, ...]:
    modes = getattr(controller, "modes", None)
    return tuple(str(m) for m in modes) if modes else ("position", "force")


def exact_capable(controller: Any) -> bool:
    """Whether the exact simulator can run ``controller``: it describes its flow laws and
    jump sets (``law`` and ``guards``, the ``Controller`` protocol)."""
    return hasattr(controller, "law") and hasattr(controller, "guards")


def _contact_from_samples(a: Any, b: Any) -> list[ContactEvent]:
    """Contact changes between two samples, time and velocity interpolated linearly."""
    if (a.x1 < 0.0) == (b.x1 < 0.0):
        return []
    w = a.x1 / (a.x1 - b.x1) if a.x1 != b.x1 else 0.0
    t = a.t + w * (b.t - a.t)
    v = a.x2 + w * (b.x2 - a.x2)
    return [ContactEvent(t, "impact" if b.x1 >= 0.0 else "release", v)]


def make_plant(sc: Scenario, kind: str | None = None) -> tuple[StepPlant, float]:
    """The scenario's plant (or ``kind``) and its control period [s]."""
    kind = kind or sc.plant.kind
    if kind == "arm":
        from ..arm.plant import ArmPlant

        arm = ArmPlant(sc.arm, ke=sc.environment.ke, be=sc.environment.be, mass=sc.plant.mass,
                       x1=sc.initial.x1, x2=sc.initial.x2, mu=sc.environment.mu, task=sc.task,
                       wrist=sc.sensor.source == "wrist", tare=sc.sensor.tare,
                       surface_step=sc.environment.step)
        period = sc.noise.sample_time if sc.noise.sample_time > 0 else sc.arm.control_period
        return arm, period
    plant = ReducedPlant(sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2, surface_step(sc))
    return plant, sc.noise.sample_time


def surface_step(sc: Scenario) -> tuple[float, KelvinVoigt] | None:
    """``(t_s, surface after)`` of ``[environment] step`` (None without one)."""
    st = sc.environment.step
    if st is None:
        return None
    return st.t, KelvinVoigt(st.ke, st.be, sc.plant.contact)  # type: ignore[arg-type]


PLANTS = ("reduced", "arm")


def run(scenario: Scenario | str | Path, plant: str | None = None,
        controller: Controller | SampledController | None = None, *, period: float | None = None,
        progress: Progress | None = None, observer: Observer | None = None,
        plant_kind: str | None = None, limits: Limits | None = None,
        max_rows: float | None = None, max_steps: float | None = None,
        announce: Callable[[Estimate], None] | None = None,
        stop: Stop | None = None) -> RunResult:
    """Run a scenario (a ``Scenario`` or a TOML path) and return its :class:`RunResult`.

    ``plant``: "reduced" | "arm" (default the scenario's ``plant.kind``; a reduced scenario on
    the arm gets the default ``[arm]`` section and unilateral contact). ``controller``: any
    object with the :class:`~hyforce_mj.core.control.Controller` methods (default: the
    scenario's law with its designed or given gains), used as given. ``period`` [s] forces
    the sampled loop at that period; ``progress`` is called with the fraction done (sampled
    loop); ``observer(plant, t, q, measurement, u)`` at every sample, before the plant steps.
    ``plant_kind`` is the former name of ``plant`` (scripts written for 0.1 keep working).
    ``stop(t, q, x1, x2)`` (true state) ends the run early as termination "stopped": checked at
    every sample of the sampled loop, and in the exact simulation at every event instant
    (after its jumps), where the flow between events is closed form anyway.

    Before anything runs, the run's rows and (arm) physics steps are estimated
    (:func:`hyforce_mj.sim.budget.estimate_run`) and refused above ``limits`` (default
    ``budget.Limits()``; ``max_rows=``, ``max_steps=`` raise one) with a ``LimitError``
    naming ``run.duration`` (exit 2); else ``announce(estimate)`` is called if given.

    The reduced plant with continuous, noise-free measurement runs the exact hybrid
    simulation; every other case the sampled loop ``run_sampled``.
    """
    sc = as_scenario(scenario)
    plant = plant if plant is not None else plant_kind
    if plant is not None and plant not in PLANTS:
        raise InputError("plant", f"must be one of {', '.join(PLANTS)}, got {plant!r}")
    kind = plant or sc.plant.kind
    law = getattr(controller, "name", None) if controller is not None else None
    limit = PENETRATION_LIMIT * expected_penetration(sc)
    if kind == "arm" and sc.plant.kind != "arm":
        sc = sc.with_values(plant={"kind": "arm"})  # default [arm] section, re-validated
    if sc.sensor.active and kind == "reduced" and not (period or sc.noise.sample_time > 0):
        raise InputError("noise.sample_time", "must be > 0 when a [sensor] stage is on")
    est = estimate_run(sc, kind, period, sampled=True if observer is not None else None)
    est.check(make_limits(limits, max_rows=max_rows, max_steps=max_steps))
    if announce is not None:
        announce(est)
    exact = controller is None or exact_capable(controller)
    if kind == "reduced" and observer is None and exact and not (
            period or sc.noise.sample_time > 0):
        ctrl: Any = controller if controller is not None else sc.build_controller()
        sol = simulate_exact(ctrl, sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2,
                             sc.initial.q, sc.run.duration, sc.run.output_dt, sc.run.max_jumps,
                             sc.run.chatter_dwell, stop, surface_step(sc))
        if sol.termination in ("time", "stopped") and sol.trace.max_x1 > limit:  # tracked as rows arrive
            sol.termination = "diverged"
            sol.message = f"penetration passed {limit:.6g} mm"
        return RunResult(sc, sol, kind, 0.0, law=law, modes=_modes(ctrl))
    stepper, p = make_plant(sc, kind)
    p = period or p
    if abs(stepper.mass - sc.plant.mass) > 1e-12 * sc.plant.mass:
        # the arm without inertia shaping: its own apparent mass along the normal is the
        # plant mass; the design (if auto) is redone for it, gains scale with it
        sc = sc.with_values(plant={"mass": stepper.mass})
    ctrl = controller if controller is not None else sc.build_controller()
    if not p > 0:
        p = sc.run.output_dt  # an observed reduced run without a sensor period
    # the wrist sensor's reading on the arm; the reduced model (e.g. run(plant="reduced") of an
    # arm scenario, as hyforce compare does) has a massless tool: its wrist reads fc
    source = getattr(stepper, "wrist_force", None) if sc.sensor.source == "wrist" else None
    sensor = Sensor(sc.noise, sc.sensor, p, source)
    sol = run_sampled(stepper, ctrl, sensor, sc.initial.q, sc.run.duration, p,
                      sc.run.max_jumps, limit, progress, observer, sc.run.chatter_dwell, stop)
    metrics = getattr(stepper, "metrics", None)
    arm = ArmMetrics.from_plant(metrics()) if metrics is not None else None
    task_summary = getattr(stepper, "task_summary", None)  # the arm's [task]: "sliding" block
    sliding = task_summary(sol, sc.fd) if task_summary is not None else None
    if arm is not None and sliding is not None:
        arm = replace(arm, sliding=sliding)
    return RunResult(sc, sol, kind, p, arm, law, _modes(ctrl))
