"""The sampled closed loop both plants share: at each ``t_k`` measure (sim.sensing.Sensor),
settle the logic state with the controller's own ``jump`` (one jump each, chains at one
instant allowed), hold ``u`` for one period; the plant's declared capabilities
(sim.plant.Capabilities) give the exact contact events and the mode observer."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

from ..core.certificate import QuadraticStop
from ..core.control import Controller, Measurement, SampledController
from ..errors import InputError, RunError
from ..sim.plant import StepPlant
from ..sim.sensing import Sensor
from ..sim.trajectory import ContactEvent, Jump, Solution, Trace

Progress = Callable[[float], None]
#: called at every sample, before the plant steps: (plant, t [s], q, measurement, u [N])
Observer = Callable[[StepPlant, float, int, Measurement, float], None]
#: the caller's stop condition on the true state: (t [s], q, x1 [mm], x2 [mm/s]) -> stop now
Stop = Callable[[float, int, float, float], bool]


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
    closed_loop: str | None = None,
) -> Solution:
    """Sampled closed loop: measure, jump (controller.settle), hold u for ``period`` s.

    Stops as "stopped" at the first sample (after its jumps and trace row) where
    ``stop(t, q, x1, x2)`` is true (true state), as "diverged" (state not finite or x1
    beyond ``penetration_limit`` mm) with the time and step, as "zeno" when two jumps come
    closer than ``chatter_dwell`` s (if > 0), and as "jumps" after ``max_jumps`` switches.
    A ``RunError`` of the plant (e.g. the arm's own divergence check) ends the run as
    "diverged" with its message.

    ``closed_loop`` ("auto", "python", "native"; default ``HYFORCE_CLOSED_LOOP``, else
    "auto"): where the plant offers a compiled closed loop (``capabilities.blocks``, the
    arm's) it runs whole blocks of periods there with the same numbers, unless an observer,
    a stop condition in Python or "python" asks for this loop (:func:`closed_loop_runner`).
    """
    runner = closed_loop_runner(plant, controller, sensor, period, observer, stop, closed_loop)
    if runner is not None:
        return runner.run(q0, duration, max_jumps, penetration_limit, chatter_dwell, progress)
    n = int(round(duration / period))
    trace = Trace()
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    q, j = int(q0), 0
    termination, message = "time", ""
    caps = plant.capabilities
    drain = caps.contact_events  # exact contact changes (else interpolated from samples)
    observe_mode = caps.observe_mode  # the arm's [task] start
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
                # (jumps at one instant, an affine law's chain, are not chatter: as reduced/events.py)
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


_ZENO_JUMPS = 16  # jumps at one sampling instant before the run stops as "zeno" (as reduced/events.py)
CLOSED_LOOPS = ("auto", "python", "native")


def closed_loop_mode(value: str | None = None) -> str:
    """``value``, else ``HYFORCE_CLOSED_LOOP``, else "auto" (one of :data:`CLOSED_LOOPS`)."""
    field = "closed_loop" if value is not None else "HYFORCE_CLOSED_LOOP"
    raw = value if value is not None else os.environ.get("HYFORCE_CLOSED_LOOP", "auto")
    v = raw.strip().lower() or "auto"
    if v not in CLOSED_LOOPS:
        raise InputError(field, f"must be one of {', '.join(CLOSED_LOOPS)}, got {raw!r}")
    return v


def closed_loop_runner(plant: StepPlant, controller: Any, sensor: Sensor, period: float,
                       observer: Observer | None, stop: Stop | None,
                       closed_loop: str | None = None) -> Any:
    """The one place that decides where a sampled run runs: the plant's compiled closed
    loop (``capabilities.blocks``, e.g. :class:`hyforce_mj.arm.blocks.BlockRunner`) or None
    for :func:`run_sampled`'s Python loop. This loop's own reasons come first (an observer
    or a Python stop condition watches every sample, ``closed_loop`` = "python"; a
    :class:`~hyforce_mj.core.certificate.QuadraticStop` is data and runs compiled), then the plant's
    (:func:`hyforce_mj.arm.blocks.refusal`); the plant records the choice and its reason
    (the arm's metrics ``closed_loop``, ``closed_loop_reason``). "native" makes a refusal
    an ``InputError`` naming ``closed_loop`` with the reason."""
    blocks = plant.capabilities.blocks
    mode = closed_loop_mode(closed_loop)
    if blocks is None:
        if mode == "native":
            raise InputError("closed_loop", "this plant has no compiled closed loop")
        return None
    refused = ("an observer watches every sample" if observer is not None
               else "a stop condition in Python (a core.certificate.QuadraticStop is data)"
               if stop is not None and not isinstance(stop, QuadraticStop)
               else "closed_loop = 'python' (HYFORCE_CLOSED_LOOP or LoopOptions)"
               if mode == "python" else None)
    runner = blocks(controller, sensor, period, stop, refused)
    if runner is None and mode == "native":
        raise InputError("closed_loop", "the compiled closed loop cannot run this: "
                                        f"{getattr(plant, 'closed_loop_reason', '?')}")
    return runner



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


def _contact_from_samples(a: Any, b: Any) -> list[ContactEvent]:
    """Contact changes between two samples, time and velocity interpolated linearly."""
    if (a.x1 < 0.0) == (b.x1 < 0.0):
        return []
    w = a.x1 / (a.x1 - b.x1) if a.x1 != b.x1 else 0.0
    t = a.t + w * (b.t - a.t)
    v = a.x2 + w * (b.x2 - a.x2)
    return [ContactEvent(t, "impact" if b.x1 >= 0.0 else "release", v)]
