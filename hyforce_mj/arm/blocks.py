"""The arm's whole closed loop in compiled code: blocks of control periods of
:func:`hyforce_mj.loop.sampled.run_sampled` run by ``hyloop.cpp`` (sample, divergence checks,
sensor stages, the controller's guards and law, the trace rows and jumps, the compiled step),
handed back to Python a block at a time. One interface, two implementations: the same
:class:`~hyforce_mj.sim.trajectory.Solution` as the Python loop, number for number
(``tests/test_arm_closed_loop.py`` on every shipped arm scenario).

What it runs (:func:`refusal` says why not, else None): an ``AffineController`` (every
built-in law, ``law = "affine"``), the built-in sensor (noise and ``[sensor]`` stages on the
contact force), no stop condition or one given as data (``core.certificate.QuadraticStop``,
the basin map's early stop), the compiled inner loop, no ``[task]``, no ``[environment]
step``, a period that is a whole number of physics steps. The noise is drawn in Python from
the sensor's own generators, a block at a time in the order ``Sensor.measure`` draws it
(:meth:`Sensor.draw`), so a seed gives the same numbers on both paths. Observers, a stop
condition in Python and ``SampledController`` s keep the Python loop (decided in
:func:`hyforce_mj.loop.sampled.closed_loop_runner`)."""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from ..core.affine import AffineController
from ..core.certificate import QuadraticStop
from ..core.control import Discontinuous, HybridHysteresis, Threshold
from ..sim.sensing import Sensor
from ..sim.trajectory import ContactEvent, Jump, Solution, Trace
from ..units import MM

BLOCK = 512  #: samples per block (control periods handed back to Python at once)
ZENO_JUMPS = 16  #: as loop/sampled.py's _ZENO_JUMPS (tests/test_arm_closed_loop.py checks)


def machine(controller: Any) -> AffineController | None:
    """The ``AffineController`` a controller runs as: itself, or a built-in law's
    ``machine`` (exact types only: a subclass may change ``jump`` or ``output``)."""
    if type(controller) is AffineController:
        return controller
    if type(controller) in (HybridHysteresis, Discontinuous, Threshold):
        return controller.machine
    return None


def refusal(plant: Any, controller: Any, sensor: Sensor, period: float) -> str | None:
    """Why the compiled closed loop cannot run this (one short phrase), or None."""
    if machine(controller) is None:
        return f"the controller is a Python object ({type(controller).__name__})"
    if not sensor.builtin:
        return f"the force source is {sensor.sensor.source!r} (a Python reading)"
    if plant.motion is not None:
        return "a [task] moves the held reference"
    if plant.surface_step is not None:
        return "an [environment] step changes the surface mid-run"
    if plant.loop.name != "native":
        why = getattr(plant.loop, "reason", "")  # e.g. a tool/surface shape (arm.shapes)
        return f"the inner loop is Python ({why})" if why else "the inner loop is Python"
    if sensor.sensor.moving_average > 1 and sensor.sensor.lowpass_hz <= 0 \
            and sys.version_info >= (3, 12):
        return "a moving average on Python >= 3.12 (its sum() is compensated)"
    ts = plant.config.timestep
    n = round(period / ts)
    if n < 1 or abs(n * ts - period) > 1e-9 * period:
        return f"the period {period:g} s is not a multiple of the timestep {ts:g} s"
    return None


def table(ctrl: AffineController) -> np.ndarray:
    """The controller as hyloop.h's table: per mode (kx1, kx2, kfc, u0), the first guard
    of each mode (n_modes + 1), per guard (w1, w2, w3, w0, target, strict)."""
    laws = [v for a in ctrl.laws for v in (a.kx1, a.kx2, a.kfc, a.u0)]
    first: list[int] = [0]
    guards: list[float] = []
    for gs in ctrl.guard_table:
        for g in gs:
            guards.extend((g.w1, g.w2, g.w3, g.w0, float(g.target), float(g.strict)))
        first.append(first[-1] + len(gs))
    return np.array(laws + [float(f) for f in first] + guards, dtype=float)


class BlockRunner:
    """The compiled closed loop for one run of ``plant`` (after :func:`refusal` said None)."""

    def __init__(self, plant: Any, controller: Any, sensor: Sensor, period: float,
                 stop: QuadraticStop | None = None) -> None:
        self.plant, self.sensor, self.period, self.stop = plant, sensor, period, stop
        m = machine(controller)
        assert m is not None
        self.ctrl = m

    def run(self, q0: int, duration: float, max_jumps: int, penetration_limit: float,
            chatter_dwell: float, progress: Any = None) -> Solution:
        """As :func:`~hyforce_mj.loop.sampled.run_sampled` (its arguments, its Solution)."""
        from .native.block import NativeBlocks

        plant, sensor, ctrl = self.plant, self.sensor, self.ctrl
        n = int(round(duration / self.period))
        ts = plant.config.timestep
        config = {"mm": MM, "steps": round(self.period / ts), "n": n,
                  "max_jumps": max_jumps, "penetration_limit": penetration_limit,
                  "chatter_dwell": chatter_dwell, "zeno_jumps": ZENO_JUMPS,
                  "n_modes": len(ctrl.laws),
                  "n_guards": sum(len(g) for g in ctrl.guard_table), **sensor.stages(),
                  **_stop(self.stop)}
        cap = min(BLOCK, n + 1)
        nb = NativeBlocks(plant.loop, config, table(ctrl), int(q0), plant.command, cap)
        trace = Trace()
        jumps: list[Jump] = []
        contacts: list[ContactEvent] = []
        signals = [[g.signal for g in gs] for gs in ctrl.guard_table]
        prev: tuple[float, float, float] | None = None
        termination, message = "time", ""
        k, every = 0, max(1, n // 100)
        while True:
            count = min(cap, n + 1 - k)
            noise, drift = sensor.draw(count, k == 0)
            why, rows, samples, jps = nb.block(count, noise, drift)
            trace.extend(rows.copy())  # (a view of the loop's buffer)
            for t, j, qf, qt, gi, value in jps.tolist():
                jumps.append(Jump(t, int(j), int(qf), int(qt), signals[int(qf)][int(gi)], value))
            prev = _contacts(prev, samples, contacts)
            k_new = int(nb.get("k"))
            if progress is not None and n > 0 and k_new // every > k // every:
                progress(min(k_new, n) / n)
            k = k_new
            if why == "BLOCK":
                continue
            termination, message = _ending(why, nb, plant, max_jumps, penetration_limit,
                                           chatter_dwell, k)
            break
        if nb.get("stepped"):
            plant._u = nb.get("u_held")
            plant._stepped = True
        return Solution(trace, jumps, contacts, termination, message)


def _stop(stop: QuadraticStop | None) -> dict[str, float]:
    """hyloop.h's stop fields of ``stop`` (off for None)."""
    if stop is None:
        return {"stop": 0.0, "stop_mode": -1.0, "stop_x1f": 0.0, "stop_a": 0.0,
                "stop_c": 0.0, "stop_b": 0.0, "stop_level": 0.0}
    return {"stop": 1.0, "stop_mode": float(stop.mode), "stop_x1f": stop.x1F,
            "stop_a": stop.a, "stop_c": stop.c, "stop_b": stop.b, "stop_level": stop.level}


def _contacts(prev: tuple[float, float, float] | None, samples: np.ndarray,
              out: list[ContactEvent]) -> tuple[float, float, float] | None:
    """sampled._contact_from_samples over consecutive checked samples (t, x1, x2); returns
    the last one."""
    if not len(samples):
        return prev
    neg = samples[:, 1] < 0.0
    if prev is not None and (prev[1] < 0.0) != bool(neg[0]):
        out.append(_event(prev, samples[0].tolist()))
    for i in (np.flatnonzero(neg[1:] != neg[:-1]) + 1).tolist():  # only the crossings' rows
        out.append(_event(samples[i - 1].tolist(), samples[i].tolist()))
    last = samples[-1].tolist()
    return (last[0], last[1], last[2])


def _event(a: Any, b: Any) -> ContactEvent:
    """One contact change between samples a and b, as sampled._contact_from_samples."""
    w = a[1] / (a[1] - b[1]) if a[1] != b[1] else 0.0
    t = a[0] + w * (b[0] - a[0])
    v = a[2] + w * (b[2] - a[2])
    return ContactEvent(t, "impact" if b[1] >= 0.0 else "release", v)


def _ending(why: str, nb: Any, plant: Any, max_jumps: int, penetration_limit: float,
            chatter_dwell: float, k: int) -> tuple[str, str]:
    """``(termination, message)`` as run_sampled words them, from the block's info."""
    t, x1 = nb.get("t"), nb.get("x1")
    if why == "TIME":
        return "time", ""
    if why == "STOPPED":
        return "stopped", f"stop condition held at t = {t:.6g} s (step {k})"
    if why == "NOT_FINITE":
        return "diverged", f"state not finite at t = {t:.6g} s (step {k})"
    if why == "PENETRATION":
        return "diverged", (f"penetration {x1:.6g} mm passed the limit {penetration_limit:.6g} "
                            f"mm at t = {t:.6g} s (step {k})")
    if why == "JUMPS":
        return "jumps", f"max_jumps = {max_jumps} reached at t = {t:.6g} s"
    if why == "CHATTER":
        return "zeno", (f"mode chatters: jumps {nb.get('gap'):.3g} s apart "
                        f"(< chatter_dwell = {chatter_dwell:g} s) at t = {t:.6g} s (step {k})")
    if why == "ZENO":
        return "zeno", f"more than {ZENO_JUMPS} jumps at t = {t:.6g} s (step {k})"
    if why == "BAD_U":
        return "diverged", plant.bad_command(nb.get("u"))
    if why == "ARM":
        return "diverged", plant.diverged_message(nb.get("u_held"))
    raise AssertionError(f"unknown closed-loop status {why}")  # pragma: no cover

