"""The compiled step bound to one arm world (:class:`NativeStep`), the capture of MuJoCo's raw
model and data it binds to (:func:`_capture`), and the fallback policy (:func:`mode`,
:func:`attach`)."""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import weakref
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm.inner import LoopCounters
from hyforce_mj.arm.native.abi import HEADER, NativeUnavailable, dp, layout
from hyforce_mj.arm.native.library import load
from hyforce_mj.arm.osc import friction_force
from hyforce_mj.errors import InputError

SELF_CHECK_TOL = 1e-9  #: largest relative difference from the Python reference at the start
_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_WARNED = False
_CAPTURE_LOCK = threading.Lock()


def mode() -> str:
    """``HYFORCE_NATIVE``: "auto", "0" or "1" (also off/false/no, on/true/yes)."""
    raw = os.environ.get("HYFORCE_NATIVE", "auto")
    v = raw.strip().lower()
    v = {"": "auto", "off": "0", "false": "0", "no": "0", "on": "1", "true": "1",
         "yes": "1"}.get(v, v)
    if v not in ("auto", "0", "1"):
        raise InputError("HYFORCE_NATIVE", f"must be auto, 0 or 1, got {raw!r}")
    return v


_PASSIVE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)  # mjfGeneric


class _Relay(_PASSIVE):  # type: ignore[misc, valid-type]
    """``hy_capture`` as MuJoCo sees it (its C address), and, to the bindings' Python-callback
    trampoline of another thread that read ``mjcb_passive`` just before it was installed, the
    previous callback (so that thread's step still calls its own)."""

    _argtypes_, _restype_, _flags_ = _PASSIVE._argtypes_, _PASSIVE._restype_, _PASSIVE._flags_
    prev: Any = None

    def __call__(self, m: Any, d: Any) -> None:
        if self.prev is not None:
            self.prev(m, d)


def _capture(lib: ctypes.CDLL, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Let the library record MuJoCo's raw ``(model, data)`` through the documented physics
    callback route: ``hy_capture`` installed with ``mujoco.set_mjcb_passive`` around one
    ``mujoco.mj_passive(model, data)`` (recomputes passive forces: no state change).

    Process-global for a moment. What is global: MuJoCo's ``mjcb_passive`` (one C pointer for
    every model and thread) and the Python object the bindings keep behind it. For how long:
    the window from installing ``hy_capture`` to restoring the previous callback, two callback
    sets and one ``mj_passive`` of the arm (microseconds), once per :class:`NativeStep`;
    captures in this process take turns on a lock. What a concurrent user sees, meanwhile:
    ``mujoco.get_mjcb_passive()`` returns the library's function (a :class:`_Relay`), not
    theirs; a step of another model on another thread enters ``hy_capture``, which records
    nothing there but waits for the window to close and then calls the callback installed
    again (theirs), so every one of their steps calls their callback once, microseconds late
    (``tests/test_arm_native.py`` forces such a step into the window). Only if MuJoCo is
    stepped while holding the GIL does that wait end after 10 s, and that step goes without
    their callback. A trampoline that read ``mjcb_passive`` just before the install is handed
    theirs by the relay. The previous callback is restored unless another thread set a new one
    during the window (then that one stays).
    """
    relay = _Relay(ctypes.cast(lib.hy_capture, ctypes.c_void_p).value)
    with _CAPTURE_LOCK:
        relay.prev = prev = mujoco.get_mjcb_passive()
        lib.hy_capture_begin()
        try:
            mujoco.set_mjcb_passive(relay)
            try:
                mujoco.mj_passive(model, data)
            finally:
                if mujoco.get_mjcb_passive() is relay:
                    mujoco.set_mjcb_passive(prev)
        finally:
            lib.hy_capture_end()


#: why the flat tool and the curved surfaces (``World.shape``) run the Python loop
SHAPES_REASON = "the compiled step implements the sphere tool on a plane only"


class NativeStep:
    """The compiled step bound to one arm world and OSC (after ``OSC.set_reference``); an
    :class:`hyforce_mj.arm.loop.InnerLoop`.

    :attr:`out` is the shared output vector; :attr:`o` maps each ``HY_OUT_FIELDS`` name to
    its view (e.g. ``o["p"]`` the tip position, ``o["steps"]`` the physics step count).
    """

    name = "native"

    def __init__(self, world: Any, osc: Any, np_min: float) -> None:
        shape = getattr(world, "shape", None)
        if shape is not None:  # hystep.cpp: one contact row, the plate's fixed normal
            raise NativeUnavailable(f"{SHAPES_REASON} (arm.tool = {shape.tool!r}, "
                                    f"arm.surface = {shape.kind!r})")
        lib = load()
        pm = world.pin_model
        nj = pm.njoints - 1
        axes = []
        for i in range(1, nj + 1):
            name = pm.joints[i].shortname()
            if name not in _AXES:
                raise NativeUnavailable(f"joint {pm.names[i]} is a {name}; supported: RX, RY, RZ")
            axes.append(_AXES[name])
        if np.any(np.asarray(pm.armature) != 0.0):
            raise NativeUnavailable("models with armature are not supported")
        self.nv = nv = world.nv
        lay = layout()
        fr = pm.frames[world.tip_frame]
        values: dict[str, Any] = {
            "parent": [int(pm.parents[i]) for i in range(1, nj + 1)],
            "axis": axes,
            "placement": [np.concatenate([pm.jointPlacements[i].rotation.ravel(),
                                          pm.jointPlacements[i].translation])
                          for i in range(1, nj + 1)],
            "inertia": [np.concatenate([[pm.inertias[i].mass], pm.inertias[i].lever,
                                        pm.inertias[i].inertia.ravel()])
                        for i in range(1, nj + 1)],
            "frame_parent": int(fr.parentJoint),
            "frame_placement": np.concatenate([fr.placement.rotation.ravel(),
                                               fr.placement.translation]),
            "gravity": pm.gravity.linear, "shaped": int(osc.shaped),
            "redundant": int(osc.redundant), "kq": osc.kq, "dq": osc.dq, "e6": osc.e6,
            "e6m": osc.e6m, "p_t": osc.p_t, "gain": osc.gain, "p_ref": osc.p_ref,
            "r_ref": osc.r_ref, "q_post": osc.q_post, "lim": world.tau_limit,
            "normal": world.plate_normal, "np_min": float(np_min),
            "plate_point": world.plate_point, "tip_radius": float(world.tip_radius),
            "friction": int(osc.friction),
        }
        cfg_at = lay.offsets("config", nj, nv)
        if set(values) != set(cfg_at):
            raise NativeUnavailable(f"{HEADER.name}'s config fields {sorted(cfg_at)} are not the "
                                    f"ones this module fills {sorted(values)}")
        cfg = np.zeros(max(s.stop for s in cfg_at.values()))
        for name, sl in cfg_at.items():
            cfg[sl] = np.asarray(values[name], dtype=float).ravel()
        self.o: dict[str, np.ndarray] = {}
        out_at = lay.offsets("out", nj, nv)
        self.out = np.zeros(max(s.stop for s in out_at.values()))
        self.o = {name: self.out[sl] for name, sl in out_at.items()}
        _capture(lib, world.mj_model, world.mj_data)
        h = lib.hy_create(nj, nv, dp(cfg), dp(self.out))
        if not h:
            raise NativeUnavailable("the compiled step refused this model")
        self._lib, self._h, self._world = lib, h, world  # world keeps MjModel/MjData alive
        self._finalizer = weakref.finalize(self, lib.hy_destroy, h)
        o = self.o
        self.p, self.twist, self.peak = o["p"], o["twist"], o["peak"]
        names = ("contact", "aref", "g0", "gu", "denom", "x1", "x2", "r_n", "aref_t", "g0_t",
                 "gu_t", "r_t", "mu_r", "mu_f")
        first, last = out_at[names[0]].start, out_at[names[-1]].stop
        starts = [out_at[n].start for n in names]
        if starts != sorted(starts) or any(out_at[a].stop != out_at[b].start
                                           for a, b in zip(names, names[1:], strict=False)) \
                or out_at[names[-1]].stop != last:
            raise NativeUnavailable(f"{HEADER.name}: the contact-force fields must be adjacent")
        self._scalars = self.out[first:last]
        self.friction = bool(osc.friction)
        self.step = lambda u, n, _f=lib.hy_step, _h=h: _f(_h, u, n)  # 0 ok, 1 diverged
        self.sync()
        self.self_check_error: float | None = self._self_check(world, osc)

    def _self_check(self, world: Any, osc: Any) -> float:
        """Refuse (NativeUnavailable) a build that disagrees with the Python reference at the
        start state: tip pose and twist, contact force at u = 0, M^-1, h and J. Returns the
        largest relative difference."""
        pm, pd, q, v = world.pin_model, world.pin_data, osc.q, osc.v
        t = self.terms(q, v)
        checks = {
            "p": (self.p, osc.p), "twist": (self.twist, osc.twist),
            "force": (np.array([self.force(0.0)]), np.array([osc.force(0.0)])),
            "minv": (t["minv"], pin.computeMinverse(pm, pd, q)),
            "bias": (t["bias"], pin.nonLinearEffects(pm, pd, q, v)),
            "jac": (t["jac"], pin.computeFrameJacobian(pm, pd, q, world.tip_frame,
                                                       pin.LOCAL_WORLD_ALIGNED)),
        }
        osc.prepare()  # the calls above moved Pinocchio's data; restore the start state's
        worst = 0.0
        for name, (a, b) in checks.items():
            err = float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))), 1e-12)
            if not err <= SELF_CHECK_TOL:
                raise NativeUnavailable(f"self-check failed: {name} differs from the Python "
                                        f"reference by {err:.1e} (relative)")
            worst = max(worst, err)
        return worst

    def sync(self) -> None:
        """Recompute everything at MuJoCo's current state (after ``mj_step1``)."""
        self._lib.hy_sync(self._h)

    resync = sync

    def step_ref(self, u: float, n: int, held: np.ndarray) -> int:
        """n physics steps with the moving held reference ``held`` (n x 6, see hystep.h)."""
        h = np.ascontiguousarray(held, dtype=np.float64)
        if h.shape != (n, 6):
            raise ValueError(f"held must be ({n}, 6), got {h.shape}")
        return int(self._lib.hy_step_ref(self._h, u, n, dp(h)))

    def set_held(self, held: np.ndarray) -> None:
        """The held reference (p_ref, feed-forward) of the current state."""
        h = np.ascontiguousarray(held, dtype=np.float64)
        if h.shape != (6,):
            raise ValueError(f"held must be (6,), got {h.shape}")
        self._lib.hy_set_ref(self._h, dp(h))

    def applied_force(self) -> float:
        """Normal force [N] MuJoCo applied during the last physics step."""
        return float(self.o["f_applied"][0])

    def applied_friction(self) -> tuple[float, float]:
        """Friction rows (t1, t2) [N] MuJoCo applied during the last physics step."""
        f = self.o["ft_applied"]
        return float(f[0]), float(f[1])

    def position(self) -> np.ndarray:
        """The tip centre [m] at the current state."""
        return self.p.copy()

    def in_contact(self) -> bool:
        return bool(self.o["contact"][0])

    def counters(self) -> LoopCounters:
        """The loop's metrics so far."""
        self.compute()  # the drifts are gathered per computed state: include the last one
        o = self.o
        return LoopCounters(float(o["drift_t"][0]), float(o["drift_r"][0]), self.peak.copy(),
                            int(o["saturated"][0]), int(o["other"][0]), int(o["steps"][0]),
                            float(o["f_err"][0]), float(o["ft_err"][0]))

    def compute(self) -> None:
        """Finish the current state's terms (only needed after a divergence)."""
        self._lib.hy_compute(self._h)

    def force(self, u: float) -> float:
        """MuJoCo's contact force [N] at this state under command u (see ``OSC.force``)."""
        return self.normal_state(u)[2]

    def normal_state(self, u: float) -> tuple[float, float, float]:
        """x1 [m], x2 [m/s] and the contact force f [N] under command u, in one read."""
        c, aref, g0, gu, den, x1, x2, rn, at1, at2, g01, g02, gu1, gu2, rt, mur, muf = \
            self._scalars.tolist()
        if c == 0.0:
            return x1, x2, 0.0
        if self.friction:
            return x1, x2, friction_force(u, aref, g0, gu, rn, at1, at2, g01, g02, gu1, gu2, rt,
                                          mur, muf)[0]
        return x1, x2, max(0.0, (aref - g0 - gu * u) / den)

    def terms(self, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
        """M^-1, h = C v + g, tip Jacobian (LOCAL_WORLD_ALIGNED) and pose at (q, v) [SI]."""
        n = self.nv
        res = {"minv": np.zeros((n, n)), "bias": np.zeros(n), "jac": np.zeros((6, n)),
               "pose": np.zeros(12)}
        qc = np.ascontiguousarray(q, dtype=np.float64)
        vc = np.ascontiguousarray(v, dtype=np.float64)
        self._lib.hy_terms(self._h, dp(qc), dp(vc), *(dp(a) for a in res.values()))
        return res


def attach(world: Any, osc: Any, np_min: float) -> NativeStep | None:
    """A :class:`NativeStep`, or None for the Python loop (per ``HYFORCE_NATIVE``)."""
    global _WARNED
    m = mode()
    if m == "0":
        return None
    try:
        return NativeStep(world, osc, np_min)
    except NativeUnavailable as e:
        if m == "1":
            raise
        if not _WARNED:
            print(f"hyforce-mj: native arm step unavailable ({e}); using the Python loop",
                  file=sys.stderr)
            _WARNED = True
        return None
