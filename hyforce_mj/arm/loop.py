"""The arm's inner loop behind ``ArmPlant``: one interface, two implementations.

Each physics step (``timestep`` s) under a held normal command ``u`` [N]: the OSC torques
(:class:`hyforce_mj.arm.osc.OSC`) clipped at the URDF effort limits, ``mj_step2``, the contact
force MuJoCo applied, ``mj_step1``, the next state's OSC terms, a divergence check
(``x1 > 0.9 r`` or a non-finite state). SI units inside (m, m/s, N).

With a moving held reference (``[task]``) :meth:`InnerLoop.step_ref` takes, per physics step,
the held position and feed-forward of the state after it (:meth:`hyforce_mj.arm.osc.OSC.set_held`).

* :class:`PythonLoop`: the reference, in Python over the MuJoCo and Pinocchio bindings;
* :class:`hyforce_mj.arm.native.NativeStep`: the same operations in the same order in C++
  (``hystep.cpp``), one call per control period; held to the reference by
  ``tests/test_arm_native.py``.

:func:`make_loop` picks one per ``HYFORCE_NATIVE`` (or an explicit choice).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hyforce_mj.arm.inner import LOOPS, InnerLoop, LoopCounters
from hyforce_mj.arm.model import World
from hyforce_mj.arm.osc import OSC

__all__ = ["LOOPS", "InnerLoop", "LoopCounters", "PythonLoop", "make_loop"]

class PythonLoop:
    """The reference inner loop over the bindings (see the module docstring)."""

    name = "python"
    self_check_error: float | None = None

    def __init__(self, world: World, osc: OSC, np_min: float) -> None:
        self.world, self.osc, self.np_min = world, osc, np_min
        self._qfrc = world.mj_data.qfrc_applied  # persistent view into MjData
        self._ratio = np.zeros(world.nv)
        self._peak = np.zeros(world.nv)  # running max of |tau| / tau_limit
        self._saturated = self._other = self._steps = 0
        self._f_err = self._ft_err = 0.0
        self._applied = 0.0
        self._friction = np.zeros(2)

    def normal_state(self, u: float) -> tuple[float, float, float]:
        w, o = self.world, self.osc
        x1 = w.tip_radius - float(w.plate_normal @ (o.p - w.plate_point))
        return x1, float(o.e3 @ o.pdot), o.force(u)

    def step(self, u: float, n: int) -> int:
        return self._run(u, n, None)

    def step_ref(self, u: float, n: int, held: np.ndarray) -> int:
        return self._run(u, n, held)

    def set_held(self, held: np.ndarray) -> None:
        self.osc.set_held(held[:3], held[3:6])

    def _run(self, u: float, n: int, held: np.ndarray | None) -> int:
        w = self.world
        m, d, o, lim = w.mj_model, w.mj_data, self.osc, w.tau_limit
        qfrc = self._qfrc
        normal, e6, np_min = w.plate_normal, o.e6, self.np_min
        step1, step2, dot = mujoco.mj_step1, mujoco.mj_step2, mujoco.mju_dot
        friction, fric = o.friction, self._friction
        for k in range(n):
            f = o.torque_into(qfrc, u)
            self._limit(qfrc, lim, o.other_constraints)
            step2(m, d)
            if o.contact and d.ncon:
                fa = float(d.efc_force[o.c_row])  # mj_contactForce's normal force
                self._applied = fa
                if abs(fa - f) > self._f_err:
                    self._f_err = abs(fa - f)
                if friction:  # the next two rows: mj_contactForce's friction (contact frame)
                    i = o.c_row
                    np.copyto(fric, d.efc_force[i + 1:i + 3])
                    e = max(abs(fric[0] - o.ft[0]), abs(fric[1] - o.ft[1]))
                    if e > self._ft_err:
                        self._ft_err = e
            else:
                self._applied = 0.0
                fric[:] = 0.0
            step1(m, d)
            o.prepare()
            if held is not None:
                o.set_held(held[k, :3], held[k, 3:6])
            self._steps += 1
            # divergence: x1 = r - n.(p - p_s) > 0.9 r, or a non-finite state
            n_p, x2 = dot(normal, o.p), dot(e6, o.twist)
            if not (n_p >= np_min and math.isfinite(n_p) and math.isfinite(x2)):
                return 1
        return 0

    def _limit(self, qfrc: np.ndarray, lim: np.ndarray, other_constraints: bool) -> None:
        """One physics step's torque bookkeeping before mj_step2: the running peak of
        |tau| / tau_limit, saturation at the effort limits (counted, clipped in place) and the
        steps with other active constraints."""
        ratio, peak = self._ratio, self._peak
        np.abs(qfrc, out=ratio)
        np.divide(ratio, lim, out=ratio)
        np.maximum(peak, ratio, out=peak)
        if max(ratio.tolist()) > 1.0:
            self._saturated += 1
            np.clip(qfrc, -lim, lim, out=qfrc)
        if other_constraints:
            self._other += 1

    def resync(self) -> None:
        self.osc.prepare()

    def applied_force(self) -> float:
        return self._applied

    def applied_friction(self) -> tuple[float, float]:
        return float(self._friction[0]), float(self._friction[1])

    def position(self) -> np.ndarray:
        return self.osc.p.copy()

    def in_contact(self) -> bool:
        return self.osc.contact

    def counters(self) -> LoopCounters:
        o = self.osc
        if not o.fresh:
            o.compute()
        return LoopCounters(o.drift_t, o.drift_r, self._peak.copy(), self._saturated,
                            self._other, self._steps, self._f_err, self._ft_err)


def make_loop(world: World, osc: OSC, np_min: float, which: str | None = None) -> InnerLoop:
    """The inner loop: ``which`` = "native" (compiled, or :class:`NativeUnavailable`),
    "python", or None (per ``HYFORCE_NATIVE``: auto = native if it builds and self-checks,
    else the Python loop with one warning)."""
    from hyforce_mj.arm import native

    if which == "python":
        return PythonLoop(world, osc, np_min)
    if which == "native":
        return native.NativeStep(world, osc, np_min)
    step = native.attach(world, osc, np_min)
    return step if step is not None else PythonLoop(world, osc, np_min)
