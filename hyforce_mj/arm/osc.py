"""Operational-space inner loop (paper eq. 3) with Pinocchio, SI units inside.

Task coordinates at the tip-sphere centre, world-aligned: ``x = (p, theta)``, ``x' = J v`` with
``J`` the 6xN frame Jacobian (LOCAL_WORLD_ALIGNED), ``J'v`` the classical drift acceleration
(frame acceleration with ``a = 0``). With ``Lambda = (J M^-1 J^T)^-1`` and the joint bias
``h = C v + g`` the torque

    tau = J^T Lambda (a_des - J'v) + h + N^T tau_0 - J_c^T f            (shaped only: - J_c^T f)

gives ``J q'' + J'v = a_des`` exactly (``N^T = I - J^T Lambda J M^-1`` is the dynamically
consistent null-space projector; the task-space form ``F = Lambda a + mu + p`` is the same law).
``e3 = -n`` (into the plate) is the normal task direction, ``x1' = e3 . p'``.

* held directions (2 tangential positions, 3 orientations): ``a = -kh e - dh e'`` about the pose
  at construction (``kh = 400 1/s^2``, ``dh = 40 1/s``: critically damped, 20 rad/s, 10x above the
  reduced plant's fastest in-contact mode sqrt(ke/m) <= 22 rad/s for ke <= 500 N/mm, m = 1, and
  ``kh*dt^2 = 1e-4`` at dt = 5e-4 s);
* posture (Panda, 7 DoF): ``tau_0 = M (kq (q_0 - q) - dq v)``;
* normal direction, ``shaped``: ``a_n = (u - f)/m`` with m the plant mass (default the paper's
  1 N*s^2/mm = 1000 kg) and the contact's generalized force cancelled (``- J_c^T f``), so that
  ``m x1'' = u - f``. ``f`` is the contact force MuJoCo applies *in this very physics step*: the
  soft-contact force is affine in the applied torque (one frictionless row, Newton solver:
  ``f = (a_ref - J_c M^-1 (tau - h)) / (A + R)``, ``A = J_c M^-1 J_c^T``), and tau is affine in f,
  so the pair is solved in closed form (:meth:`OSC.force`). This is ideal force feedback at the
  physics rate without delay; using the previous step's force instead would act on the arm's
  *true* mass (~3 kg) and distort the 1000 kg plant beyond recognition.
* friction (condim 3, shaped only): the contact has three rows (n, t1, t2; elliptic cone) and
  the torque cancels the whole contact force, ``- tau_u f_n - J_c^T f`` (J_c the 3 rows): the
  arm feels no friction in any task direction (ideal same-step wrench feedback, as for the
  normal force). Then MuJoCo's ``jar = J_c qacc - a_ref = w(u) - q f_n`` depends on ``f_n``
  only (``w = J_c M^-1 (base + tau_u u - h) - a_ref``, ``q = J_c M^-1 tau_u``), and the
  elliptic cone's force is closed form in each of its zones (:func:`cone_force`): separated
  ``f = 0``; sticking ``f = -jar / R`` per row, ``f_n = -w_n/(R_n - q_n)``; sliding ``f_n`` the
  root of ``((1 + mu_r^2) R_n - q_n) f_n + w_n = mu |w_t - q_t f_n|`` (a quadratic) and
  ``f_t = -mu f_n jar_t/|jar_t|``.
* held directions moving (``[task]``): ``p_ref(t)`` and the feed-forward ``a_ref + dh v_ref``
  are set per physics step (:meth:`OSC.set_held`), so ``a_hold = a_ref - kh (p - p_ref) -
  dh (p' - v_ref)`` in the two tangential directions.
* ``natural`` (eq. 3 literally): ``F = Lambda (a_hold - J'v) + e3 u + mu``; then
  ``x1'' = (J M^-1 J^T)_33 (u - f)``: the apparent mass is ``1/(J M^-1 J^T)_33`` (pose dependent).

Implementation (per physics step, no allocation beyond what Pinocchio returns): one
``forwardKinematics(q, v, 0)`` + ``computeJointJacobians`` (no second FK pass), the frame
Jacobian, classical drift and placement, ``computeMinverse`` and one ``rnea(q, v, y)``
giving ``h + M y`` for the posture ``y = kq (q_0 - q) - dq v`` (no ``crba``); the null-space
term uses ``J M^-1 M y = J y``. Small dense algebra goes through MuJoCo's ``mju_*`` routines
(6x6 Cholesky ``mju_cholFactor``/``mju_cholSolve`` instead of an LU solve) on preallocated
arrays. Equal to the textbook form to rounding (see ``benchmarks/README.md``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm.model import World
from hyforce_mj.scenario.arm import ArmConfig

_LWA = pin.LOCAL_WORLD_ALIGNED


def cone_force(wn: float, w1: float, w2: float, qn: float, q1: float, q2: float, rn: float,
               rt: float, mur: float, muf: float) -> tuple[float, float, float]:
    """MuJoCo's elliptic-cone contact force ``(f_n, f_t1, f_t2)`` [N] when its constraint
    acceleration is ``jar = w - q f_n`` [m/s^2] (the shaped loop with friction, see the module
    docstring): the zone is MuJoCo's (``mj_constraintUpdate``: ``N = mu_r jar_n``,
    ``T = mu |jar_t|``; top ``N >= mu_r T``, bottom ``mu_r N + T <= 0``), ``rn``, ``rt`` the
    rows' R [1/kg], ``mur`` MuJoCo's regularised cone ``mjContact.mu``, ``muf`` the friction.
    The same arithmetic as ``cone_force`` in hystep.cpp."""
    t = muf * math.sqrt(w1 * w1 + w2 * w2)
    n = mur * wn
    if n >= mur * t or (t <= 0.0 and n >= 0.0):  # separating: no force
        return 0.0, 0.0, 0.0
    fn = -wn / (rn - qn)  # sticking: all three rows -jar/R
    jn, j1, j2 = wn - qn * fn, w1 - q1 * fn, w2 - q2 * fn
    t = muf * math.sqrt(j1 * j1 + j2 * j2)
    n = mur * jn
    if mur * n + t <= 0.0 or (t <= 0.0 and n < 0.0):
        return fn, -j1 / rt, -j2 / rt
    # sliding: (alpha fn + wn)^2 = muf^2 |w_t - q_t fn|^2, the root with alpha fn + wn >= 0
    alpha = (1.0 + mur * mur) * rn - qn
    m2 = muf * muf
    a = alpha * alpha - m2 * (q1 * q1 + q2 * q2)
    h = alpha * wn + m2 * (w1 * q1 + w2 * q2)
    c = wn * wn - m2 * (w1 * w1 + w2 * w2)
    s = math.sqrt(max(h * h - a * c, 0.0))
    fn = (s - h) / a if h <= 0.0 else -c / (h + s)
    if not fn > 0.0:
        return 0.0, 0.0, 0.0
    j1, j2 = w1 - q1 * fn, w2 - q2 * fn
    k = fn * muf / math.sqrt(j1 * j1 + j2 * j2)
    return fn, -k * j1, -k * j2


def friction_force(u: float, aref: float, g0: float, gu: float, rn: float, aref_t1: float,
                   aref_t2: float, g0_t1: float, g0_t2: float, gu_t1: float, gu_t2: float,
                   rt: float, mur: float, muf: float) -> tuple[float, float, float]:
    """:func:`cone_force` under command u [N] from the rows' terms (``w = g0 + gu u - a_ref``,
    ``q = gu``), in the order of hystep.h's output fields."""
    return cone_force(g0 + gu * u - aref, g0_t1 + gu_t1 * u - aref_t1,
                      g0_t2 + gu_t2 * u - aref_t2, gu, gu_t1, gu_t2, rn, rt, mur, muf)


class OSC:
    """Task-space controller; call :meth:`prepare` after ``mj_step1``, then :meth:`torque_into`.

    Per state the torque is affine in the command and the contact force,
    ``tau = base + tau_u u - s f`` (shaped: ``s = tau_u + J_c^T``; natural: ``s = 0``), and
    the contact force MuJoCo will apply is ``f = max(0, (a_ref - g_0 - g_u u) / denom)``.
    """

    def __init__(self, world: World, config: ArmConfig, mass_kg: float) -> None:
        self.w = world
        self.shaped = config.inertia == "shaped"
        self.mass_kg = mass_kg
        self.kh, self.dh = config.hold_stiffness, config.hold_damping
        self.kq, self.dq = config.posture_stiffness, config.posture_damping
        self.redundant = world.nv > 6
        n = world.nv
        self._pm, self._pd, self._fid = world.pin_model, world.pin_data, world.tip_frame
        d = world.mj_data
        self._qpos, self._qvel = d.qpos, d.qvel  # persistent views into MjData
        self.e3 = -world.plate_normal.copy()
        self.e6 = np.concatenate([self.e3, np.zeros(3)])
        self.e6m = self.e6 / mass_kg
        self.p_t = np.eye(3) - np.outer(self.e3, self.e3)
        p6 = np.zeros((6, 6))
        p6[:3, :3] = self.p_t
        p6[3:, 3:] = np.eye(3)
        #: a_hold = G @ [p - p_ref, log3(R R_ref^T), J v]
        self.gain = np.ascontiguousarray(np.hstack([-self.kh * p6, -self.dh * p6]))
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self._zero = np.zeros(n)
        self.y = np.zeros(n)  #: posture acceleration kq (q_0 - q) - dq v (0 without redundancy)
        self.jac = np.zeros((6, n))
        self.minv = np.zeros((n, n))
        self.jdv = np.zeros(6)
        self._z = np.zeros(12)  # [e_p, e_r, twist]
        self.twist = self._z[6:]
        self.pdot = self._z[6:9]
        self._ep, self._er = self._z[:3], self._z[3:6]
        self._rerr = np.zeros((3, 3))
        self._c0 = np.zeros(6)
        self._jy = np.zeros(6)
        self._jm = np.zeros((6, n))
        self._lam = np.zeros((6, 6))  # J M^-1 J^T, then its Cholesky factor
        self._x0 = np.zeros(6)
        self._x1 = np.zeros(6)
        self._b = np.zeros(6)
        self._mjc = np.zeros(n)
        self.jc = np.zeros(n)
        self.contact = False
        self.c_row = 0
        self.aref = 0.0
        self.r_c = 0.0
        self.base = np.zeros(n)  #: tau at u = f = 0
        self.tau_u = np.zeros(n)
        self.tau_s = np.zeros(n)
        self.g_0 = self.g_u = self.denom = 0.0
        self.fresh = False
        self.p = np.zeros(3)
        self.rot = np.eye(3)
        self.q_post = np.zeros(n)
        self.p_ref = np.zeros(3)
        self.r_ref = np.eye(3)
        self.other_constraints = False
        #: friction: the contact's rows n, t1, t2 (condim 3, elliptic; needs the shaped loop)
        self.friction = world.mu > 0.0
        self.dim = 3 if self.friction else 1
        self.jt = np.zeros((2, n))
        self.aref_t = np.zeros(2)
        self.r_t = self.mu_r = self.mu_f = 0.0
        self.g0_t = np.zeros(2)
        self.gu_t = np.zeros(2)
        self._bt = np.zeros((2, 6))
        self.ft = np.zeros(2)  #: friction rows of the last predicted force [N]
        #: the held reference moves (set_held): feed-forward a_ref + dh v_ref [m/s^2]
        self.moving = False
        self.ff = np.zeros(3)
        #: largest |p_t (p - p_ref)| [m] and |log3(R R_ref^T)| [rad] over the computed states
        self.drift_t = 0.0
        self.drift_r = 0.0
        self._drift_on = False

    def set_reference(self) -> None:
        """Hold the current tip pose and posture (call after :meth:`prepare`)."""
        self.p_ref = self.p.copy()
        self.r_ref = np.ascontiguousarray(self.rot)
        self.q_post = self.q.copy()
        self._drift_on = True
        self.fresh = False

    def set_held(self, p_ref: np.ndarray, ff: np.ndarray) -> None:
        """Move the held tangential reference: p_ref [m] and the feed-forward ``a_ref + dh
        v_ref`` [m/s^2] of the current state (the orientation and posture stay held)."""
        self.p_ref[:] = p_ref
        self.ff[:] = ff
        self.moving = True
        self.fresh = False

    def prepare(self) -> None:
        """Pinocchio terms at MuJoCo's current (q, v) and the contact row (after mj_step1)."""
        pm, pd, fid, d = self._pm, self._pd, self._fid, self.w.mj_data
        q, v = self.q, self.v
        np.copyto(q, self._qpos)
        np.copyto(v, self._qvel)
        pin.forwardKinematics(pm, pd, q, v, self._zero)
        pin.computeJointJacobians(pm, pd)  # uses the placements just computed
        self.jac = jac = pin.getFrameJacobian(pm, pd, fid, _LWA)
        self.jdv = pin.getFrameClassicalAcceleration(pm, pd, fid, _LWA).vector
        omf = pin.updateFramePlacement(pm, pd, fid)
        self.p = omf.translation
        self.rot = omf.rotation
        self.minv = pin.computeMinverse(pm, pd, q)
        mujoco.mju_mulMatVec(self.twist, jac, v)
        self.fresh = False
        nefc = d.nefc
        self.contact = d.ncon > 0 and nefc > 0  # one tip/plate contact: dim rows
        dim = self.dim
        self.other_constraints = nefc > (dim if self.contact else 0)  # e.g. joint limits
        if self.contact:
            nv = self.jc.shape[0]
            # contacts are MuJoCo's last constraint rows: the contact's first row is nefc - dim
            i = self.c_row = int(d.contact.efc_address[0]) if self.other_constraints else nefc - dim
            np.copyto(self.jc, d.efc_J[i * nv:(i + 1) * nv])  # dense, row-major
            self.aref = float(d.efc_aref[i])
            self.r_c = float(d.efc_R[i])
            if self.friction:
                np.copyto(self.jt, d.efc_J[(i + 1) * nv:(i + 3) * nv].reshape(2, nv))
                np.copyto(self.aref_t, d.efc_aref[i + 1:i + 3])
                self.r_t = float(d.efc_R[i + 1])
                self.mu_r = float(d.contact.mu[0])
                self.mu_f = float(d.contact.friction[0, 0])

    def compute(self) -> None:
        """u-independent parts: base, tau_u, tau_s and g_0, g_u, denom (see the class doc)."""
        pm, pd = self._pm, self._pd
        jac, minv, y = self.jac, self.minv, self.y
        q, v = self.q, self.v
        if self.redundant:
            mujoco.mju_sub(y, self.q_post, q)
            mujoco.mju_scl(y, y, self.kq)
            mujoco.mju_addToScl(y, v, -self.dq)
            hy = pin.rnea(pm, pd, q, v, y)  # h + M y
        else:
            hy = pin.nonLinearEffects(pm, pd, q, v)
        # held directions: a_hold = G [p - p_ref, log3(R R_ref^T), J v]
        mujoco.mju_sub(self._ep, self.p, self.p_ref)
        mujoco.mju_mulMatMatT(self._rerr, self.rot, self.r_ref)
        np.copyto(self._er, pin.log3(self._rerr))
        c0 = self._c0
        mujoco.mju_mulMatVec(c0, self.gain, self._z)
        if self.moving:
            c0[:3] += self.ff
        mujoco.mju_subFrom(c0, self.jdv)
        if self.redundant:
            mujoco.mju_mulMatVec(self._jy, jac, y)
            mujoco.mju_subFrom(c0, self._jy)  # Lambda (a - J'v - J y): N^T M y folded in
        jm, lam = self._jm, self._lam
        mujoco.mju_mulMatMat(jm, jac, minv)
        mujoco.mju_mulMatMatT(lam, jm, jac)
        mujoco.mju_cholFactor(lam, 0.0)
        x0 = self._x0
        mujoco.mju_cholSolve(x0, lam, c0)
        base = self.base
        mujoco.mju_mulMatTVec(base, jac, x0)
        mujoco.mju_addTo(base, hy)
        if self.shaped:
            mujoco.mju_cholSolve(self._x1, lam, self.e6m)
            mujoco.mju_mulMatTVec(self.tau_u, jac, self._x1)
        else:
            mujoco.mju_mulMatTVec(self.tau_u, jac, self.e6)
        if self.contact:
            b, jc = self._b, self.jc
            mujoco.mju_mulMatVec(b, jm, jc)  # J M^-1 J_c^T
            g0 = mujoco.mju_dot(b, x0)  # J_c M^-1 (tau_0 - h) = J_c (y + M^-1 J^T x0)
            self.g_0 = g0 + mujoco.mju_dot(jc, y) if self.redundant else g0
            if self.shaped:
                self.g_u = mujoco.mju_dot(b, self._x1)
                mujoco.mju_add(self.tau_s, self.tau_u, jc)
                self.denom = self.r_c - self.g_u  # A + R + J_c M^-1 (-tau_u - J_c^T)
                if self.friction:  # the tangential rows: J_t M^-1 (base - h), J_t M^-1 tau_u
                    for r in range(2):
                        bt, jt = self._bt[r], self.jt[r]
                        mujoco.mju_mulMatVec(bt, jm, jt)
                        g = mujoco.mju_dot(bt, x0)
                        self.g0_t[r] = g + mujoco.mju_dot(jt, y) if self.redundant else g
                        self.gu_t[r] = mujoco.mju_dot(bt, self._x1)
            else:
                self.g_u = mujoco.mju_dot(b, self.e6)
                mujoco.mju_mulMatVec(self._mjc, minv, jc)
                self.denom = mujoco.mju_dot(self._mjc, jc) + self.r_c
        if self._drift_on:
            et = self.p_t @ self._ep
            dt = math.sqrt(mujoco.mju_dot(et, et))
            dr = mujoco.mju_norm(self._er)
            if dt > self.drift_t:
                self.drift_t = dt
            if dr > self.drift_r:
                self.drift_r = dr
        self.fresh = True

    def force(self, u: float) -> float:
        """MuJoCo's contact force [N] at this state under command u: exact soft-contact law
        ``f = max(0, (a_ref - J_c M^-1 (tau - h)) / (A + R))`` with tau affine in f."""
        if not self.contact:
            return 0.0
        if not self.fresh:
            self.compute()
        if self.friction:
            return self.forces(u)[0]
        return max(0.0, (self.aref - self.g_0 - self.g_u * u) / self.denom)

    def forces(self, u: float) -> tuple[float, float, float]:
        """With friction: the contact force (f_n, f_t1, f_t2) [N] MuJoCo will apply under u
        (:func:`friction_force`; contact rows' frame)."""
        if not self.fresh:
            self.compute()
        g0t, gut, at = self.g0_t, self.gu_t, self.aref_t
        return friction_force(u, self.aref, self.g_0, self.g_u, self.r_c, float(at[0]),
                              float(at[1]), float(g0t[0]), float(g0t[1]), float(gut[0]),
                              float(gut[1]), self.r_t, self.mu_r, self.mu_f)

    def torque_into(self, out: np.ndarray, u: float) -> float:
        """Write the joint torques [N*m] for command u [N] into ``out``; return f [N]."""
        if not self.fresh:
            self.compute()
        mujoco.mju_addScl(out, self.base, self.tau_u, u)
        if not self.contact:
            return 0.0
        if self.friction:
            f, f1, f2 = self.forces(u)
            self.ft[0], self.ft[1] = f1, f2
            if f != 0.0:
                mujoco.mju_addToScl(out, self.tau_s, -f)
                mujoco.mju_addToScl(out, self.jt[0], -f1)
                mujoco.mju_addToScl(out, self.jt[1], -f2)
            return f
        f = max(0.0, (self.aref - self.g_0 - self.g_u * u) / self.denom)
        if self.shaped and f != 0.0:
            mujoco.mju_addToScl(out, self.tau_s, -f)
        return f

    def natural_mass(self) -> float:
        """Apparent mass along e3 of the natural variant, 1/(J M^-1 J^T)_33 [kg]."""
        row = self.jac[:3].T @ self.e3
        return 1.0 / float(row @ self.minv @ row)

    def held_mass(self) -> float:
        """Lambda_33 [kg]: mass along e3 with the five other directions held rigidly."""
        lam = np.linalg.inv(self.jac @ self.minv @ self.jac.T)
        return float(self.e6 @ lam @ self.e6)
