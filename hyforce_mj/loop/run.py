"""Running a scenario: ``run`` (the public entry) and its result, ``RunResult``.

* reduced plant, continuous noise-free measurement (``noise.sample_time = 0``):
  the exact hybrid simulation ``reduced.events.simulate_exact``;
* otherwise the sampled loop (:mod:`hyforce_mj.loop.sampled`): at each ``t_k`` measure,
  settle the logic state with the controller's own ``jump``, hold ``u`` for one period.
  The reduced plant and the MuJoCo arm go through the same loop and the same controller.
The run is resolved once before it starts (:mod:`hyforce_mj.loop.resolve`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..core.contact import HuntCrossley
from ..core.control import Controller, SampledController
from ..reduced.events import simulate_exact
from ..reduced.hunt_crossley import simulate_hc
from ..scenario import Scenario, as_scenario
from ..sim.budget import Estimate, Limits, estimate_run
from ..sim.budget import limits as make_limits
from ..sim.trajectory import ContactEvent, Jump, Metrics, Solution
from .resolve import (
    PLANTS,
    exact_capable,
    for_plant,
    make_plant,
    penetration_scale,
    resolve,
    surface_step,
)
from .sampled import Observer, Progress, Stop, _modes, run_sampled, sampled_update
from .summary import ArmMetrics, Summary, summarize

__all__ = ["PLANTS", "LoopOptions", "Observer", "Progress", "RunResult", "Stop", "exact_capable",
           "expected_penetration", "make_plant", "run", "run_sampled", "sampled_update",
           "surface_step"]

PENETRATION_LIMIT = 100.0  #: a run stops as diverged past this multiple of the expected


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
    return penetration_scale(sc)


@dataclass(frozen=True)
class LoopOptions:
    """How a run is watched and bounded (all optional): ``progress(fraction)`` as the sampled
    loop goes; ``observer(plant, t, q, measurement, u)`` at every sample, before the plant
    steps (it forces the sampled loop); ``stop(t, q, x1, x2)`` (true state) ends the run as
    "stopped"; ``limits`` (``sim.budget.Limits``, default ``Limits()``) refuse it before it
    starts; ``announce(estimate)`` once it is accepted."""

    progress: Progress | None = None
    observer: Observer | None = None
    stop: Stop | None = None
    limits: Limits | None = None
    announce: Callable[[Estimate], None] | None = None
    #: the arm's run loop: "auto" (compiled where it can run the run, :mod:`hyforce_mj.arm.
    #: blocks`), "python" (loop/sampled.py, today's path) or "native" (compiled or an
    #: InputError); None: ``HYFORCE_CLOSED_LOOP``, else "auto"
    closed_loop: str | None = None


#: run()'s keywords from before LoopOptions, still taken (scripts written for 0.1 keep
#: working): the LoopOptions fields, ``max_rows``/``max_steps`` (raise one limit) and
#: ``plant_kind`` (the former name of ``plant``)
_LEGACY = {f.name for f in fields(LoopOptions)} | {"max_rows", "max_steps", "plant_kind"}


def run(scenario: Scenario | str | Path, plant: str | None = None,
        controller: Controller | SampledController | None = None, *,
        period: float | None = None, loop: LoopOptions | None = None, **legacy: Any
        ) -> RunResult:
    """Run a scenario (a ``Scenario`` or a TOML path) and return its :class:`RunResult`.

    ``plant``: "reduced" | "arm" (default the scenario's ``plant.kind``; a reduced scenario on
    the arm gets the default ``[arm]`` section and unilateral contact). ``controller``: any
    object with the :class:`~hyforce_mj.core.control.Controller` methods (default: the
    scenario's law with its designed or given gains), used as given. ``period`` [s] forces
    the sampled loop at that period. ``loop``: :class:`LoopOptions` (progress, observer,
    stop, limits, announce); the same names are also taken as keywords, with ``max_rows=``,
    ``max_steps=`` (raise one limit) and ``plant_kind=`` (the former name of ``plant``).
    ``stop`` is checked at every sample of the sampled loop, and in the exact simulation at
    every event instant (after its jumps), where the flow between events is closed form.

    Before anything runs, the run's rows and (arm) physics steps are estimated
    (:func:`hyforce_mj.sim.budget.estimate_run`) and refused above the limits with a
    ``LimitError`` naming ``run.duration`` (exit 2); then the run is resolved once
    (:func:`hyforce_mj.loop.resolve.resolve`: the plant's facts, the design, the controller,
    the sensor). The reduced plant with continuous, noise-free measurement runs the exact
    hybrid simulation; every other case the sampled loop ``run_sampled``.
    """
    unknown = set(legacy) - _LEGACY
    if unknown:
        raise TypeError(f"run() got unexpected keyword argument(s) {', '.join(sorted(unknown))}")
    opts = loop or LoopOptions()
    fields_given = {f.name: legacy[f.name] for f in fields(LoopOptions)
                    if legacy.get(f.name) is not None}
    if fields_given:
        opts = replace(opts, **fields_given)
    sc, kind = for_plant(as_scenario(scenario), plant if plant is not None
                         else legacy.get("plant_kind"))
    law = getattr(controller, "name", None) if controller is not None else None
    limit = PENETRATION_LIMIT * expected_penetration(sc)
    est = estimate_run(sc, kind, period, sampled=True if opts.observer is not None else None)
    est.check(make_limits(opts.limits, max_rows=legacy.get("max_rows"),
                          max_steps=legacy.get("max_steps")))
    if opts.announce is not None:
        opts.announce(est)
    r = resolve(sc, kind, controller, period, observed=opts.observer is not None)
    sc, ctrl = r.scenario, r.controller
    if r.plant is None and isinstance(sc.surface, HuntCrossley):  # not affine: integrated
        sol = simulate_hc(ctrl, sc.surface, sc.plant.mass, sc.initial.x1, sc.initial.x2,
                          sc.initial.q, sc.run.duration, sc.run.output_dt, sc.run.max_jumps,
                          sc.run.chatter_dwell, opts.stop, penetration_scale(sc))
    elif r.plant is None:
        sol = simulate_exact(ctrl, sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2,
                             sc.initial.q, sc.run.duration, sc.run.output_dt, sc.run.max_jumps,
                             sc.run.chatter_dwell, opts.stop, surface_step(sc))
    if r.plant is None:
        if sol.termination in ("time", "stopped") and sol.trace.max_x1 > limit:  # tracked as rows arrive
            sol.termination = "diverged"
            sol.message = f"penetration passed {limit:.6g} mm"
        return RunResult(sc, sol, kind, 0.0, law=law, modes=_modes(ctrl))
    assert r.sensor is not None
    sol = run_sampled(r.plant, ctrl, r.sensor, sc.initial.q, sc.run.duration, r.period,
                      sc.run.max_jumps, limit, opts.progress, opts.observer,
                      sc.run.chatter_dwell, opts.stop, opts.closed_loop)
    caps = r.plant.capabilities
    arm = ArmMetrics.from_plant(caps.metrics()) if caps.metrics is not None else None
    sliding = caps.task_summary(sol, sc.fd) if caps.task_summary is not None else None
    if arm is not None and sliding is not None:
        arm = replace(arm, sliding=sliding)
    return RunResult(sc, sol, kind, r.period, arm, law, _modes(ctrl))
