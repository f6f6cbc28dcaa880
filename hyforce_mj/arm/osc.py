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
* ``natural`` (eq. 3 literally): ``F = Lambda (a_hold - J'v) + e3 u + mu``; then
  ``x1'' = (J M^-1 J^T)_33 (u - f)``: the apparent mass is ``1/(J M^-1 J^T)_33`` (pose dependent).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hyforce_mj.arm.config import ArmConfig
from hyforce_mj.arm.model import World

_LWA = pin.LOCAL_WORLD_ALIGNED


class OSC:
    """Task-space controller; call :meth:`prepare` after ``mj_step1``, then :meth:`torque`."""

    def __init__(self, world: World, config: ArmConfig, mass_kg: float) -> None:
        self.w = world
        self.shaped = config.inertia == "shaped"
        self.mass_kg = mass_kg
        self.kh, self.dh = config.hold_stiffness, config.hold_damping
        self.kq, self.dq = config.posture_stiffness, config.posture_damping
        self.redundant = world.nv > 6
        n = world.nv
        self.e3 = -world.plate_normal.copy()
        self.e6 = np.concatenate([self.e3, np.zeros(3)])
        self.p_t = np.eye(3) - np.outer(self.e3, self.e3)
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.h = np.zeros(n)
        self.jac = np.zeros((6, n))
        self.minv = np.zeros((n, n))
        self.rhs = np.zeros((6, 3))
        self.a_des = np.zeros(6)
        self.jc = np.zeros(n)
        self.contact = False
        self.c_row = 0
        self.aref = 0.0
        self.r_c = 0.0
        self.tau_0 = np.zeros(n)
        self.tau_u = np.zeros(n)
        self.tau_b = np.zeros(n)
        self.g_0 = self.g_u = self.denom = 0.0
        self.fresh = False
        self.p = np.zeros(3)
        self.pdot = np.zeros(3)
        self.q_post = np.zeros(n)
        self.p_ref = np.zeros(3)
        self.r_ref = np.eye(3)
        self.other_constraints = False

    def set_reference(self) -> None:
        """Hold the current tip pose and posture (call after :meth:`prepare`)."""
        self.p_ref = self.p.copy()
        self.r_ref = self.w.pin_data.oMf[self.w.tip_frame].rotation.copy()
        self.q_post = self.q.copy()

    def prepare(self) -> None:
        """Pinocchio terms at MuJoCo's current (q, v) and the contact row (after mj_step1)."""
        w, pm, pd, d = self.w, self.w.pin_model, self.w.pin_data, self.w.mj_data
        self.q[:] = d.qpos
        self.v[:] = d.qvel
        q, v = self.q, self.v
        pin.computeJointJacobians(pm, pd, q)
        pin.forwardKinematics(pm, pd, q, v, np.zeros_like(v))
        pin.updateFramePlacement(pm, pd, w.tip_frame)
        self.jac[:] = pin.getFrameJacobian(pm, pd, w.tip_frame, _LWA)
        self.jdv = pin.getFrameClassicalAcceleration(pm, pd, w.tip_frame, _LWA).vector
        self.h[:] = pin.nonLinearEffects(pm, pd, q, v)
        self.minv[:] = pin.computeMinverse(pm, pd, q)
        if self.redundant:
            pin.crba(pm, pd, q)
        self.p[:] = pd.oMf[w.tip_frame].translation
        self.twist = self.jac @ v
        self.pdot[:] = self.twist[:3]
        self.fresh = False
        nefc = d.nefc
        self.contact = d.ncon > 0 and nefc > 0  # one tip/plate contact, condim 1: one row
        self.other_constraints = nefc > (1 if self.contact else 0)  # e.g. joint limits
        if self.contact:
            nv = self.jc.shape[0]
            i = self.c_row = int(d.contact.efc_address[0])
            self.jc[:] = d.efc_J[i * nv:(i + 1) * nv]  # dense, row-major
            self.aref = float(d.efc_aref[i])
            self.r_c = float(d.efc_R[i])

    def _hold_accel(self) -> np.ndarray:
        """PD accelerations of the five held directions (normal component zero)."""
        a = self.a_des
        a[:3] = self.p_t @ (-self.kh * (self.p - self.p_ref) - self.dh * self.pdot)
        rot = self.w.pin_data.oMf[self.w.tip_frame].rotation
        a[3:] = -self.kh * pin.log3(rot @ self.r_ref.T) - self.dh * self.twist[3:]
        return a

    def _compute(self) -> None:
        """u-independent parts: tau = tau_0 + tau_u u + tau_b f, a0 = g_0 + g_u u + g_b f."""
        jac, minv = self.jac, self.minv
        a = self._hold_accel()
        rhs = self.rhs
        rhs[:, 0] = a - self.jdv
        rhs[:, 1] = self.e6
        if self.redundant:
            mq = self.w.pin_data.M @ (self.kq * (self.q_post - self.q) - self.dq * self.v)
            rhs[:, 2] = jac @ (minv @ mq)
        else:
            mq = None
            rhs[:, 2] = 0.0
        lam = np.linalg.solve(jac @ minv @ jac.T, rhs)  # Lambda @ [a - J'v, e3, J M^-1 tau_0]
        f_lam = jac.T @ lam  # J^T Lambda (...)
        self.tau_0 = f_lam[:, 0] + self.h
        if mq is not None:
            self.tau_0 += mq - f_lam[:, 2]
        if self.shaped:
            self.tau_u = f_lam[:, 1] / self.mass_kg
            self.tau_b = -self.tau_u - self.jc
        else:
            self.tau_u = jac.T @ self.e6
            self.tau_b = np.zeros_like(self.tau_u)
        if self.contact:
            mjc = minv @ self.jc
            self.g_0 = float(mjc @ (self.tau_0 - self.h))
            self.g_u = float(mjc @ self.tau_u)
            self.denom = float(mjc @ self.jc) + self.r_c + float(mjc @ self.tau_b)
        self.fresh = True

    def force(self, u: float) -> float:
        """MuJoCo's contact force [N] at this state under command u: exact soft-contact law
        ``f = max(0, (a_ref - J_c M^-1 (tau - h)) / (A + R))`` with tau affine in f."""
        if not self.contact:
            return 0.0
        if not self.fresh:
            self._compute()
        return max(0.0, (self.aref - self.g_0 - self.g_u * u) / self.denom)

    def torque(self, u: float) -> tuple[np.ndarray, float]:
        """Joint torques [N*m] for the normal force command u [N], and the contact force f [N]."""
        if not self.fresh:
            self._compute()
        f = self.force(u)
        return self.tau_0 + self.tau_u * u + self.tau_b * f, f

    def natural_mass(self) -> float:
        """Apparent mass along e3 of the natural variant, 1/(J M^-1 J^T)_33 [kg]."""
        row = self.jac[:3].T @ self.e3
        return 1.0 / float(row @ self.minv @ row)

    def held_mass(self) -> float:
        """Lambda_33 [kg]: mass along e3 with the five other directions held rigidly."""
        lam = np.linalg.inv(self.jac @ self.minv @ self.jac.T)
        return float(self.e6 @ lam @ self.e6)
