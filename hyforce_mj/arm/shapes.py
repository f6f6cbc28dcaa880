"""The OSC and the Python inner loop for the flat tool and the curved surfaces.

(:mod:`hyforce_mj.arm.surfaces` has the geometry; today's sphere on a plane keeps
:class:`hyforce_mj.arm.osc.OSC` and both inner loops unchanged.)

**The current normal.** Each physics step :class:`ShapeOSC` takes ``e3 = -n(p)`` (the surface
normal at the tip, :meth:`Surface.contact`) as the normal task direction: the five other
directions are held in the tangent plane of ``n(p)`` (tangential position about the reference,
projected; orientation about the start, where the tool is normal to the surface), and the
shaped normal law ``m x1'' = u - f`` is imposed on the penetration ``x1`` itself: since
``x1'' = e3.p'' - n'.p'``, the normal task acceleration gets ``+ n'.p'``
(:meth:`Surface.curvature`, the centripetal term of a path on a curved surface). A moving
``[task]`` reference lies in the start's tangent plane; its feed-forward is projected on the
current tangent plane (the held point is then the radial projection of the path's point).

**Several contact rows.** The flat tool makes ``k`` frictionless contacts (MuJoCo's collider:
4 on the plane, 2 along a cylinder's axis, 1 on a sphere). The shaped torque cancels the whole
contact force, ``tau = base + tau_u (u - F) - sum_i J_i^T f_i`` with ``F = sum_i c_i f_i``
the normal force (``c_i = |n_i.n|``, n_i the rows' normals). MuJoCo's constraint problem
(Newton, frictionless rows) has the solution ``f_i = max(0, -jar_i / R_i)``; with this torque
``jar_i = J_i qacc - a_ref,i = g0_i + gu_i (u - F) - a_ref,i`` depends on the set through F
only, so the set solves one scalar piecewise-linear equation
``F = sum_i c_i max(0, (w_i + gu_i F) / R_i)``, ``w_i = a_ref,i - g0_i - gu_i u``; with
``gu_i < 0`` its right side decreases in F, and an active-set iteration from the full set
``{w_i > 0}`` reaches the exact root in at most k passes (:func:`contact_set_force`). For one
row it is the single-contact formula of :class:`~hyforce_mj.arm.osc.OSC`. Each row's
calibrated KV law is ``ke/k, be/k`` (:func:`hyforce_mj.arm.contact.set_surface_contact`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hyforce_mj.arm.inner import InnerLoop
from hyforce_mj.arm.loop import PythonLoop
from hyforce_mj.arm.loop import make_loop as make_plate_loop
from hyforce_mj.arm.model import World
from hyforce_mj.arm.native import NativeUnavailable, mode
from hyforce_mj.arm.native.step import SHAPES_REASON
from hyforce_mj.arm.osc import OSC
from hyforce_mj.arm.surfaces import Surface
from hyforce_mj.scenario.arm import ArmConfig

#: why these shapes run the Python loop (the compiled step implements the sphere on a plane)
NATIVE_REASON = SHAPES_REASON


def contact_set_force(w: np.ndarray, gu: np.ndarray, r: np.ndarray, c: np.ndarray
                      ) -> tuple[float, np.ndarray]:
    """The exact root F [N] of ``F = sum_i c_i max(0, (w_i + gu_i F) / r_i)`` and the rows'
    forces ``f_i`` (module docstring; w [m/s^2], gu [1/kg], r [1/kg], c [-])."""
    active = w > 0.0
    big_f = 0.0
    for _ in range(len(w) + 1):
        if not active.any():
            big_f = 0.0
            break
        cd = c[active] / r[active]
        big_f = float(cd @ w[active]) / (1.0 - float(cd @ gu[active]))
        nxt = w + gu * big_f > 0.0
        if np.array_equal(nxt, active):
            break
        active = nxt
    f = np.maximum(0.0, (w + gu * big_f) / r)
    return float(c @ f), f


class ShapeOSC(OSC):
    """:class:`~hyforce_mj.arm.osc.OSC` along the current contact normal with several
    frictionless contact rows (module docstring)."""

    def __init__(self, world: World, config: ArmConfig, mass_kg: float) -> None:
        super().__init__(world, config, mass_kg)
        assert world.shape is not None
        self.shape: Surface = world.shape
        self.flat = self.shape.tool == "flat"
        self.normal = world.plate_normal.copy()
        self.ff_raw = np.zeros(3)
        self.moving = True  # the feed-forward slot carries the curvature term every step
        nv = world.nv
        self.rows = np.zeros(0, dtype=int)
        self.jcs = np.zeros((0, nv))
        self.arefs = self.rs = self.cs = self.g0s = self.gus = np.zeros(0)
        self.f_rows = np.zeros(0)  #: the rows' forces of the last prediction [N]
        self.tilt = 0.0  #: largest angle between the face normal and n(p) [rad] (flat tool)

    def set_held(self, p_ref: np.ndarray, ff: np.ndarray) -> None:
        self.p_ref[:] = p_ref
        self.ff_raw[:] = ff
        self._feed_forward()
        self.fresh = False

    def _feed_forward(self) -> None:
        e3 = self.e3
        kappa = self.shape.curvature(self.p, self.pdot, self.normal)
        self.ff[:] = self.ff_raw - e3 * float(e3 @ self.ff_raw) + e3 * kappa

    def prepare(self) -> None:
        super().prepare()
        d = self.w.mj_data
        _, n = self.shape.contact(self.p)
        self.normal = n
        e3 = self.e3
        e3[:] = -n
        self.e6[:3] = e3
        np.divide(self.e6, self.mass_kg, out=self.e6m)
        self.p_t[:] = np.eye(3) - np.outer(e3, e3)
        kh, dh = self.kh, self.dh
        g = self.gain
        g[:3, :3] = -kh * self.p_t
        g[:3, 6:9] = -dh * self.p_t
        self._feed_forward()
        ncon, nefc = d.ncon, d.nefc
        self.contact = ncon > 0 and nefc > 0
        self.other_constraints = nefc > ncon
        if self.contact:
            nv = self.jc.shape[0]
            rows = self.rows = np.asarray(d.contact.efc_address[:ncon], dtype=int)
            jfull = d.efc_J.reshape(-1, nv) if nefc else np.zeros((0, nv))
            self.jcs = jfull[rows].copy()
            self.arefs = d.efc_aref[rows].copy()
            self.rs = d.efc_R[rows].copy()
            self.cs = np.abs(d.contact.frame[:ncon, :3] @ n)
        if self.flat and self._drift_on:
            cos = float(np.clip(-(self.rot[:, 2] @ n), -1.0, 1.0))
            self.tilt = max(self.tilt, math.acos(cos))

    def compute(self) -> None:
        contact = self.contact
        self.contact = False  # the base terms only; the rows' terms below
        super().compute()
        self.contact = contact
        if contact:
            b = self._jm @ self.jcs.T  # J M^-1 J_i^T (6, k)
            g0 = b.T @ self._x0
            if self.redundant:
                g0 = g0 + self.jcs @ self.y
            self.g0s = g0
            if self.shaped:
                self.gus = b.T @ self._x1
            else:  # natural: one row (the flat tool needs the shaped loop)
                self.gus = b.T @ self.e6
                self.denom = float(self.jcs[0] @ self.minv @ self.jcs[0]) + float(self.rs[0])

    def rows_force(self, u: float) -> tuple[float, np.ndarray]:
        """The normal force F [N] and the rows' forces MuJoCo will apply under u."""
        if not self.contact:
            return 0.0, np.zeros(0)
        if not self.fresh:
            self.compute()
        w = self.arefs - self.g0s - self.gus * u
        if not self.shaped:
            f = max(0.0, float(w[0]) / self.denom)
            return f * float(self.cs[0]), np.array([f])
        return contact_set_force(w, self.gus, self.rs, self.cs)

    def force(self, u: float) -> float:
        return self.rows_force(u)[0]

    def torque_into(self, out: np.ndarray, u: float) -> float:
        if not self.fresh:
            self.compute()
        mujoco.mju_addScl(out, self.base, self.tau_u, u)
        if not self.contact:
            self.f_rows = np.zeros(0)
            return 0.0
        big_f, f = self.rows_force(u)
        self.f_rows = f
        if self.shaped and big_f != 0.0:
            out -= self.tau_u * big_f + self.jcs.T @ f
        return big_f


class ShapesLoop(PythonLoop):
    """:class:`~hyforce_mj.arm.loop.PythonLoop` for :class:`ShapeOSC`: x1 from the surface
    geometry, the applied normal force summed over the contact rows, the divergence bound
    ``x1 > 0.9 offset``; ``reason``: why not the compiled step."""

    def __init__(self, world: World, osc: ShapeOSC, np_min: float, reason: str) -> None:
        super().__init__(world, osc, np_min)
        self.sosc = osc
        assert world.shape is not None
        self.shape = world.shape
        self.reason = reason

    def normal_state(self, u: float) -> tuple[float, float, float]:
        o = self.sosc
        x1, _ = self.shape.contact(o.p)
        return x1, float(o.e3 @ o.pdot), o.force(u)

    def _run(self, u: float, n: int, held: np.ndarray | None) -> int:
        w = self.world
        m, d, o, lim = w.mj_model, w.mj_data, self.sosc, w.tau_limit
        qfrc = self._qfrc
        bound = 0.9 * self.shape.offset
        for k in range(n):
            f = o.torque_into(qfrc, u)
            self._limit(qfrc, lim, o.other_constraints)
            mujoco.mj_step2(m, d)
            if o.contact and d.ncon:
                fa = d.efc_force[o.rows]
                self._applied = float(o.cs @ fa)
                err = max(abs(self._applied - f),
                          float(np.max(np.abs(fa - o.f_rows))) if len(fa) == len(o.f_rows)
                          else math.inf)
                if err > self._f_err:
                    self._f_err = err
            else:
                self._applied = 0.0
            mujoco.mj_step1(m, d)
            o.prepare()
            if held is not None:
                o.set_held(held[k, :3], held[k, 3:6])
            self._steps += 1
            x1, _ = self.shape.contact(o.p)
            x2 = float(o.e3 @ o.pdot)
            if not (x1 <= bound and math.isfinite(x1) and math.isfinite(x2)):
                return 1
        return 0


def make_loop(world: World, osc: OSC, np_min: float, which: str | None = None) -> InnerLoop:
    """:func:`hyforce_mj.arm.loop.make_loop` for any scene: the flat tool and the curved
    surfaces (``world.shape``) run :class:`ShapesLoop` (reason: :data:`NATIVE_REASON`);
    "native", or ``HYFORCE_NATIVE=1``, is refused for them (NativeUnavailable)."""
    if world.shape is None:
        return make_plate_loop(world, osc, np_min, which)
    if which == "native" or (which is None and mode() == "1"):
        raise NativeUnavailable(f"{NATIVE_REASON} (arm.tool = {world.shape.tool!r}, "
                                f"arm.surface = {world.shape.kind!r})")
    assert isinstance(osc, ShapeOSC)
    return ShapesLoop(world, osc, np_min, "" if which == "python" else NATIVE_REASON)
