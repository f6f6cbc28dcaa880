"""ArmPlant: the MuJoCo arm seen along the plate normal, implementing ``StepPlant``.

``x1 = r - n.(p_c - p_s)`` [mm] is the tip sphere's penetration (p_c its centre, p_s the plate
point, n the outward normal, r the radius); ``x2 = x1'`` [mm/s]; ``fc`` [N] the normal contact
force of the plate on the tip (MuJoCo's own, 0 without contact). Each physics step runs
``mj_step1``, the OSC torques (:mod:`hyforce_mj.arm.osc`, recomputed every step, clipped at the
URDF effort limits), ``mj_step2`` (semi-implicit Euler).
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm import native
from hyforce_mj.arm.config import ArmConfig
from hyforce_mj.arm.contact import set_plate_contact
from hyforce_mj.arm.model import World, build_world
from hyforce_mj.arm.osc import OSC
from hyforce_mj.errors import InputError, RunError, ScenarioError
from hyforce_mj.plant import PlantState
from hyforce_mj.units import m_to_mm, mass_from_si, mass_to_si, mm_to_m, stiffness_to_si


def tool_rotation(world: World, q_ref: np.ndarray) -> np.ndarray:
    """Tool orientation with z = -n and x the reference pose's x projected on the plate."""
    pm, pd = world.pin_model, world.pin_data
    pin.framesForwardKinematics(pm, pd, q_ref)
    z = -world.plate_normal
    x = pd.oMf[world.tip_frame].rotation[:, 0]
    x = x - z * (x @ z)
    if np.linalg.norm(x) < 1e-6:
        x = world.plate_rotation[:, 0]
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def solve_ik(world: World, target: pin.SE3, q0: np.ndarray, iters: int = 300,
             tol: float = 1e-11) -> tuple[np.ndarray, float]:
    """Damped least squares on log6(oMtip^-1 target) (local frame), within joint limits.

    Deterministic (start q0, fixed damping 1e-6, posture pull to q0 in the null space).
    Returns q and the final error norm.
    """
    pm, pd, fid = world.pin_model, world.pin_data, world.tip_frame
    q = q0.copy()
    err = np.inf
    for _ in range(iters):
        pin.framesForwardKinematics(pm, pd, q)
        e = pin.log6(pd.oMf[fid].actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
        jjt = jac @ jac.T + 1e-6 * np.eye(6)
        dq = jac.T @ np.linalg.solve(jjt, e)
        if pm.nv > 6 and err > 1e-4:  # posture pull only far from the solution
            null = np.eye(pm.nv) - jac.T @ np.linalg.solve(jjt, jac)
            dq += null @ (0.1 * (q0 - q))
        q = np.clip(q + dq, world.q_lower, world.q_upper)
    return q, err


CONTACT_STEP_BOUND = 0.3  #: largest sqrt(ke/m_true)*timestep accepted (m_true: the real tip mass)


class ArmPlant:
    """MuJoCo arm under the OSC inner loop; normal-direction state in N, mm, s.

    ``mass`` [N*s^2/mm] is the plant mass m of ``m x1'' = u - fc``: the requested one for
    ``inertia="shaped"``, the arm's natural apparent mass at the start for ``"natural"``.
    """

    def __init__(self, config: ArmConfig, ke: float, be: float, mass: float = 1.0,
                 x1: float = -1.0, x2: float = 0.0) -> None:
        for name, val, lo in (("environment.ke", ke, 0.0), ("environment.be", be, -1.0),
                              ("plant.mass", mass, 0.0)):
            if not (math.isfinite(val) and val > lo) or (name.endswith("be") and val < 0.0):
                raise InputError(name, f"must be finite and {'>= 0' if name.endswith('be') else '> 0'}"
                                       f", got {val}")
        if not (math.isfinite(x1) and math.isfinite(x2)):
            raise InputError("initial.x1", f"initial state must be finite, got ({x1}, {x2})")
        if x1 >= 0.9 * config.tip_radius:
            raise InputError("initial.x1", f"initial penetration {x1} mm exceeds 0.9 * the tip "
                                           f"radius ({config.tip_radius} mm)")
        self.config = config
        self.ke, self.be = ke, be
        self.world = w = build_world(config)
        set_plate_contact(w, ke, be)
        m, d = w.mj_model, w.mj_data
        centre = w.plate_point + w.plate_normal * (w.tip_radius - mm_to_m(x1))
        target = pin.SE3(tool_rotation(w, w.q_home), centre)
        q, err = solve_ik(w, target, w.q_home)
        if err > 1e-8:
            raise ScenarioError("arm.plate_position",
                                f"the {config.robot} cannot reach the plate point "
                                f"{config.plate_point} mm with the tool along -n "
                                f"(IK error {err:.2e})")
        jac = pin.computeFrameJacobian(w.pin_model, w.pin_data, q, w.tip_frame,
                                       pin.LOCAL_WORLD_ALIGNED)
        twist = np.concatenate([-w.plate_normal * mm_to_m(x2), np.zeros(3)])
        d.qpos[:] = q
        d.qvel[:] = np.linalg.pinv(jac) @ twist
        mujoco.mj_step1(m, d)
        shaped_kg = mass_to_si(mass)
        self.osc = OSC(w, config, shaped_kg)
        self.osc.prepare()
        self.osc.set_reference()
        self.natural_mass_kg = self.osc.natural_mass()
        omega_dt = math.sqrt(stiffness_to_si(ke) / self.natural_mass_kg) * config.timestep
        if omega_dt > CONTACT_STEP_BOUND:
            ok = CONTACT_STEP_BOUND / math.sqrt(stiffness_to_si(ke) / self.natural_mass_kg)
            raise InputError("arm.timestep", f"{config.timestep:g} s is too large for ke = {ke:g} "
                                             f"N/mm on the {config.robot}'s {self.natural_mass_kg:.3g}"
                                             f" kg tip: sqrt(ke/m)*dt = {omega_dt:.3g} > "
                                             f"{CONTACT_STEP_BOUND}; use <= {ok:.3g} s")
        self.held_mass_kg = self.osc.held_mass()
        self.mass = mass if config.inertia == "shaped" else mass_from_si(self.natural_mass_kg)
        self._u = 0.0
        self._tau = np.zeros(w.nv)
        self._steps = 0
        self._saturated = 0
        self._other = 0
        self._peak = np.zeros(w.nv)  # running max of |tau| / tau_limit
        self._ratio = np.zeros(w.nv)
        self._f_err = 0.0
        self._qfrc = d.qfrc_applied  # persistent view into MjData
        # x1 [m] = c - n.p: the per-step divergence bound on n.p
        self._np_min = float(w.plate_normal @ w.plate_point) + w.tip_radius \
            - 0.9 * mm_to_m(config.tip_radius)
        self._applied = 0.0
        #: the compiled step (hyforce_mj.arm.native), or None: the Python loop below
        self.native = native.attach(w, self.osc, self._np_min)
        self.inner_loop = "native" if self.native is not None else "python"

    @property
    def last_applied_force(self) -> float:
        """Normal force [N] MuJoCo applied during the last physics step (mj_contactForce)."""
        if self.native is not None:
            return float(self.native.out[native.O_F_APPLIED])
        return self._applied

    @property
    def in_contact(self) -> bool:
        """Whether the tip/plate contact row exists at the current state."""
        if self.native is not None:
            return bool(self.native.out[native.O_CONTACT])
        return self.osc.contact

    def resync(self) -> None:
        """Recompute the inner loop's terms at MuJoCo's current state (after ``mj_step1``),
        e.g. after the state was restored with ``mj_copyData``."""
        self.osc.prepare()
        if self.native is not None:
            self.native.sync()

    # -- normal-direction state -------------------------------------------------------------
    def _x(self) -> tuple[float, float]:
        if self.native is not None:
            x1, x2, _ = self.native.normal_state(self._u)
            return m_to_mm(x1), m_to_mm(x2)
        w, o = self.world, self.osc
        x1 = w.tip_radius - float(w.plate_normal @ (o.p - w.plate_point))
        return m_to_mm(x1), m_to_mm(float(o.e3 @ o.pdot))

    def state(self) -> PlantState:
        """t [s], x1 [mm], x2 [mm/s], fc [N] (MuJoCo's contact force at this state, u held)."""
        if self.native is not None:
            x1, x2, f = self.native.normal_state(self._u)
            return PlantState(self.world.mj_data.time, m_to_mm(x1), m_to_mm(x2), f)
        x1, x2 = self._x()
        return PlantState(float(self.world.mj_data.time), x1, x2, self.osc.force(self._u))

    def step(self, u: float, dt: float) -> None:
        """Hold ``u`` [N] for ``dt`` [s] (a multiple of the timestep); OSC every physics step."""
        ts = self.config.timestep
        n = round(dt / ts)
        if n < 1 or abs(n * ts - dt) > 1e-9 * dt:
            raise InputError("dt", f"must be a positive multiple of timestep={ts} s, got {dt}")
        if not math.isfinite(u):
            raise RunError(f"non-finite command u={u} at t={self.world.mj_data.time:.6f} s")
        self._u = u = float(u)
        w = self.world
        if self.native is not None:
            if self.native.step(u, n):
                x1, x2 = self._x()
                raise RunError(f"arm diverged at t={w.mj_data.time:.6f} s, physics step "
                               f"{int(self.native.out[native.O_STEPS])}: x1={x1} mm, x2={x2} mm/s")
            return
        m, d, o, lim = w.mj_model, w.mj_data, self.osc, w.tau_limit
        qfrc, ratio, peak = self._qfrc, self._ratio, self._peak
        normal, e6, np_min = w.plate_normal, o.e6, self._np_min
        step1, step2, dot = mujoco.mj_step1, mujoco.mj_step2, mujoco.mju_dot
        for _ in range(n):
            f = o.torque_into(qfrc, u)
            np.abs(qfrc, out=ratio)
            np.divide(ratio, lim, out=ratio)
            np.maximum(peak, ratio, out=peak)
            if max(ratio.tolist()) > 1.0:
                self._saturated += 1
                np.clip(qfrc, -lim, lim, out=qfrc)
            if o.other_constraints:
                self._other += 1
            step2(m, d)
            if o.contact and d.ncon:
                fa = float(d.efc_force[o.c_row])  # condim 1: mj_contactForce's normal force
                self._applied = fa
                if abs(fa - f) > self._f_err:
                    self._f_err = abs(fa - f)
            else:
                self._applied = 0.0
            step1(m, d)
            o.prepare()
            self._steps += 1
            # divergence: x1 = r - n.(p - p_s) > 0.9 r, or a non-finite state
            n_p, x2 = dot(normal, o.p), dot(e6, o.twist)
            if not (n_p >= np_min and math.isfinite(n_p) and math.isfinite(x2)):
                x1, x2 = self._x()
                raise RunError(f"arm diverged at t={d.time:.6f} s, physics step {self._steps}: "
                               f"x1={x1} mm, x2={x2} mm/s")

    def metrics(self) -> dict[str, Any]:
        """Inner-loop quality: drifts, torque use, saturation, apparent masses, force check."""
        o, nat = self.osc, self.native
        if nat is not None:
            nat.compute()  # the drifts are gathered per computed state: include the last one
            out = nat.out
            drift_t, drift_r, peak = out[native.O_DRIFT_T], out[native.O_DRIFT_R], nat.peak
            sat, other, steps = (int(out[native.O_SATURATED]), int(out[native.O_OTHER]),
                                 int(out[native.O_STEPS]))
            f_err = float(out[native.O_F_ERR])
        else:
            if not o.fresh:
                o._compute()
            drift_t, drift_r, peak = o.drift_t, o.drift_r, self._peak
            sat, other, steps, f_err = self._saturated, self._other, self._steps, self._f_err
        return {
            "max_tangential_drift_mm": m_to_mm(float(drift_t)),
            "max_orientation_drift_rad": float(drift_r),
            "peak_torque_ratio": peak.tolist(),
            "saturated_steps": sat,
            "other_constraint_steps": other,
            "physics_steps": steps,
            "natural_mass_kg": self.natural_mass_kg,
            "natural_mass": mass_from_si(self.natural_mass_kg),
            "held_mass_kg": self.held_mass_kg,
            "plant_mass": self.mass,
            "max_force_prediction_error_n": f_err,
            "inner_loop": self.inner_loop,
        }
