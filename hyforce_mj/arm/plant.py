"""ArmPlant: the MuJoCo arm seen along the plate normal, implementing ``StepPlant``.

``x1 = r - n.(p_c - p_s)`` [mm] is the tip sphere's penetration (p_c its centre, p_s the plate
point, n the outward normal, r the radius); ``x2 = x1'`` [mm/s]; ``fc`` [N] the normal contact
force of the plate on the tip (MuJoCo's own, 0 without contact). Each physics step runs
``mj_step1``, the OSC torques (:mod:`hyforce_mj.arm.osc`, recomputed every step, clipped at the
URDF effort limits), ``mj_step2`` (semi-implicit Euler).

With plate friction ``mu > 0`` the contact has friction rows (condim 3, elliptic cone); with a
``[task]`` (:mod:`hyforce_mj.scenario.task`) the held tangential reference follows its path from
its start (a time, or ``settle`` s after the first switch to force mode, which the run loop
reports through :meth:`ArmPlant.observe_mode`), and the plant logs the tip's tangential
position, its reference and the applied contact force each control period for the run's
``sliding`` summary (:mod:`hyforce_mj.arm.sliding`).
"""

from __future__ import annotations

import math
from array import array
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm.contact import set_surface_contact
from hyforce_mj.arm.loop import InnerLoop
from hyforce_mj.arm.model import World, resolved_config
from hyforce_mj.arm.osc import OSC
from hyforce_mj.arm.search import solve_ik
from hyforce_mj.arm.shapes import ShapeOSC, make_loop
from hyforce_mj.errors import InputError, RunError, ScenarioError
from hyforce_mj.scenario.arm import ArmConfig, check_friction
from hyforce_mj.scenario.task import Motion, TaskConfig
from hyforce_mj.sim.plant import Capabilities, PlantState
from hyforce_mj.units import m_to_mm, mass_from_si, mass_to_si, mm_to_m, stiffness_to_si
from hyforce_mj.versions import warn_untested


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


CONTACT_STEP_BOUND = 0.3  #: largest sqrt(ke/m_true)*timestep accepted (m_true: the real tip mass)
IK_TOL = 1e-8  #: largest IK error (log6 norm) of a start pose


def _place(world: World, rot: np.ndarray, x1: float) -> tuple[np.ndarray, float]:
    """Joint angles putting the tip sphere at penetration ``x1`` [mm] above the plate point
    with the tool along -n, and the IK error."""
    centre = world.plate_point + world.plate_normal * (world.tip_radius - mm_to_m(x1))
    return solve_ik(world, pin.SE3(rot, centre), world.q_home)


def _farthest_start(world: World, rot: np.ndarray, x1_bad: float, tol: float = 0.1) -> float:
    """The most negative reachable start x1 [mm] (to ``tol`` mm, rounded towards the plate),
    by bisection between the unreachable ``x1_bad`` and the reachable 0."""
    bad, good = x1_bad, 0.0
    while good - bad > tol:
        mid = 0.5 * (bad + good)
        if _place(world, rot, mid)[1] <= IK_TOL:
            good = mid
        else:
            bad = mid
    return good


def check_inputs(config: ArmConfig, ke: float, be: float, mass: float, x1: float,
                 x2: float) -> None:
    """Refuse (InputError naming the field) a surface, mass or start an arm cannot run."""
    for name, val, lo in (("environment.ke", ke, 0.0), ("environment.be", be, -1.0),
                          ("plant.mass", mass, 0.0)):
        if not (math.isfinite(val) and val > lo) or (name.endswith("be") and val < 0.0):
            raise InputError(name, f"must be finite and {'>= 0' if name.endswith('be') else '> 0'}"
                                   f", got {val}")
    if not (math.isfinite(x1) and math.isfinite(x2)):
        raise InputError("initial.x1", f"initial state must be finite, got ({x1}, {x2})")
    if x1 >= 0.9 * config.tool_offset:
        what = "tip radius" if config.tool == "sphere" else "flat tool's half thickness"
        raise InputError("initial.x1", f"initial penetration {x1} mm exceeds 0.9 * the {what} "
                                       f"({config.tool_offset} mm)")


def check_timestep(config: ArmConfig, ke: float, natural_mass_kg: float) -> None:
    """Refuse (InputError on ``arm.timestep``) a timestep with sqrt(ke/m_true)*dt above
    CONTACT_STEP_BOUND (m_true [kg] the arm's natural mass at the tip, ke [N/mm])."""
    omega_dt = math.sqrt(stiffness_to_si(ke) / natural_mass_kg) * config.timestep
    if omega_dt > CONTACT_STEP_BOUND:
        ok = CONTACT_STEP_BOUND / math.sqrt(stiffness_to_si(ke) / natural_mass_kg)
        raise InputError("arm.timestep", f"{config.timestep:g} s is too large for ke = {ke:g} "
                                         f"N/mm on the {config.robot}'s {natural_mass_kg:.3g}"
                                         f" kg tip: sqrt(ke/m)*dt = {omega_dt:.3g} > "
                                         f"{CONTACT_STEP_BOUND}; use <= {ok:.3g} s")


def physics_steps(timestep: float, u: float, dt: float, t: float) -> int:
    """The physics steps of one hold of ``u`` [N] for ``dt`` [s] (InputError if ``dt`` is not
    a positive multiple of ``timestep``; RunError at time ``t`` [s] for a non-finite u);
    both engines' ``step``."""
    n = round(dt / timestep)
    if n < 1 or abs(n * timestep - dt) > 1e-9 * dt:
        raise InputError("dt", f"must be a positive multiple of timestep={timestep} s, got {dt}")
    if not math.isfinite(u):
        raise RunError(f"non-finite command u={u} at t={t:.6f} s")
    return n


def hold_start(osc: Any, config: ArmConfig, ke: float, mass: float) -> tuple[float, float, float]:
    """Prepare ``osc`` at the start state and hold it there (both engines' arms): returns the
    arm's natural and held masses along the normal [kg] and the plant mass of
    ``m x1'' = u - fc`` [N*s^2/mm] (``mass`` for ``inertia = "shaped"``, else the natural
    one); the timestep is checked against the natural mass (:func:`check_timestep`)."""
    osc.prepare()
    osc.set_reference()
    natural_kg = osc.natural_mass()
    check_timestep(config, ke, natural_kg)
    held_kg = osc.held_mass()
    return natural_kg, held_kg, mass if config.inertia == "shaped" else mass_from_si(natural_kg)


def start_state(world: World, config: ArmConfig, x1: float, x2: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles [rad] and velocities [rad/s] of the start: the tip sphere at penetration
    ``x1`` [mm] with the tool along -n, moving along -n at ``x2`` [mm/s] (the other five
    directions at rest); a ScenarioError naming ``arm.plate_position`` (unreachable plate) or
    ``initial.x1`` (with the reachable range) otherwise. Both engines' arms start here."""
    w = world
    rot = tool_rotation(w, w.q_home)
    q, err = _place(w, rot, x1)
    if err > IK_TOL:
        _, err0 = _place(w, rot, 0.0)
        if err0 > IK_TOL:
            raise ScenarioError("arm.plate_position",
                                f"the {config.robot} cannot reach the plate point "
                                f"{config.plate_point} mm with the tool along -n "
                                f"(IK error {err0:.2e})")
        lo = _farthest_start(w, rot, x1)
        raise ScenarioError("initial.x1",
                            f"the {config.robot} cannot start {-x1:g} mm from the plate: "
                            f"reachable starts with the tool along -n are x1 in "
                            f"[{lo:.4g}, {0.9 * config.tool_offset:g}) mm")
    jac = pin.computeFrameJacobian(w.pin_model, w.pin_data, q, w.tip_frame,
                                   pin.LOCAL_WORLD_ALIGNED)
    twist = np.concatenate([-w.plate_normal * mm_to_m(x2), np.zeros(3)])
    return q, np.linalg.pinv(jac) @ twist


class ArmPlant:
    """MuJoCo arm under the OSC inner loop; normal-direction state in N, mm, s.

    ``mass`` [N*s^2/mm] is the plant mass m of ``m x1'' = u - fc``: the requested one for
    ``inertia="shaped"``, the arm's natural apparent mass at the start for ``"natural"``.
    ``inner_loop``: "native", "python" or None (``HYFORCE_NATIVE``; see :mod:`.loop`).
    ``mu``: Coulomb friction of the plate (0: frictionless, condim 1); ``task``: the
    ``[task]`` section (None: the tip is held where it starts).
    """

    def __init__(self, config: ArmConfig, ke: float, be: float, mass: float = 1.0,
                 x1: float = -1.0, x2: float = 0.0, inner_loop: str | None = None,
                 mu: float = 0.0, task: TaskConfig | None = None, wrist: bool = False,
                 tare: bool = False, surface_step: Any = None) -> None:
        check_inputs(config, ke, be, mass, x1, x2)
        check_friction(mu, config)
        warn_untested()
        self.config = config = resolved_config(config)
        self.ke, self.be, self.mu = ke, be, mu
        #: what the run loop may use (sim.plant.Capabilities): the task's mode, the wrist
        #: sensor (with one), the inner loop's metrics, the task's summary block
        self.capabilities = Capabilities(observe_mode=self.observe_mode,
                                         wrist_force=self.wrist_force if wrist else None,
                                         metrics=self.metrics, task_summary=self.task_summary,
                                         blocks=self.blocks)
        #: which run loop drove the plant ("native": arm/blocks.py, "python":
        #: loop/sampled.py) and why (set by :meth:`blocks` when a run starts)
        self.closed_loop, self.closed_loop_reason = "python", "not run by the sampled loop"
        from hyforce_mj.arm.worlds import world_for

        self.world = w = world_for(config, mu, wrist)  # a study's worker reuses it (worlds.py)
        set_surface_contact(w, ke, be, config.friction_damping)
        #: contact.SurfaceStep or None: the plate's solref changes at its time (see step)
        self.surface_step = surface_step
        m, d = w.mj_model, w.mj_data
        d.qpos[:], d.qvel[:] = start_state(w, config, x1, x2)
        mujoco.mj_step1(m, d)
        shaped_kg = mass_to_si(mass)
        self.osc = OSC(w, config, shaped_kg) if w.shape is None else \
            ShapeOSC(w, config, shaped_kg)
        self.natural_mass_kg, self.held_mass_kg, self.mass = hold_start(self.osc, config, ke,
                                                                        mass)
        self._u = 0.0
        # x1 [m] = c - n.p: the per-step divergence bound on n.p
        self._np_min = float(w.plate_normal @ w.plate_point) + w.tip_radius \
            - 0.9 * mm_to_m(config.tip_radius)
        #: the inner loop (hyforce_mj.arm.loop): compiled or the Python reference
        self.loop: InnerLoop = make_loop(w, self.osc, self._np_min, inner_loop)
        self.inner_loop = self.loop.name
        #: the tangential task (None without a [task] section) and its per-period log
        wrap = w.shape.wrapper(self.osc.p_ref) if w.shape is not None and w.shape.curved \
            else None
        self.motion = None if task is None else Motion(task, self.osc.p_ref, w.plate_rotation,
                                                       config.hold_damping, wrap)
        self._log: array[float] | None = None  # 10 doubles per control period (80 B)
        if self.motion is not None:
            self._log = array("d")
            self._record(self.motion.p_hold)
        #: the wrist sensor: the tool's mass [kg] (the sensed body's subtree) and the offset
        #: [N] taken off the normal reading (its weight along n, or the tare at t = 0)
        self.tool_mass_kg = float(m.body_subtreemass[w.wrist_body]) if wrist else 0.0
        self._wrist_offset = 0.0
        self._first_wrist: float | None = None
        self._stepped = False  #: a physics step was taken (the force sensor has a reading)
        if wrist:
            g_n = float(w.plate_normal @ m.opt.gravity)
            self._wrist_offset = self.tool_mass_kg * g_n if not tare else self._start_reading()

    @property
    def self_check_error(self) -> float | None:
        """The compiled loop's largest relative difference from the Python reference at the
        start state (None on the Python loop)."""
        return self.loop.self_check_error

    def set_inner_loop(self, which: str) -> None:
        """Continue from the current state on the other inner loop ("native" or "python");
        each loop keeps its own counters."""
        if which != self.loop.name:
            self.loop = make_loop(self.world, self.osc, self._np_min, which)
            self.inner_loop = self.loop.name
            self._hold_now()
        self.loop.resync()

    def _hold_now(self) -> None:
        """Give the loop the task's held reference at the current time (a new loop, a
        restored state)."""
        mo, t = self.motion, float(self.world.mj_data.time)
        if mo is not None and mo.active(t):
            self.loop.set_held(mo.held(np.array([t]))[0])

    @property
    def command(self) -> float:
        """The held normal force command u [N] (the contact force of :meth:`state` depends
        on it: MuJoCo's soft contact responds to the torque within the step)."""
        return self._u

    def snapshot(self) -> tuple[mujoco.MjData, float, tuple[float | None, float | None]]:
        """A copy of the current state (MuJoCo's data, the held command, the task's start)."""
        m = self.world.mj_model
        snap = mujoco.MjData(m)
        mujoco.mj_copyData(snap, m, self.world.mj_data)
        mo = self.motion
        return snap, self._u, (mo.t0, mo.t_switch) if mo is not None else (None, None)

    def restore(self, snap: tuple[mujoco.MjData, float, tuple[float | None, float | None]]
                ) -> None:
        """Return to a :meth:`snapshot` (the loop's counters and the task log keep running)."""
        data, u, (t0, t_switch) = snap
        mujoco.mj_copyData(self.world.mj_data, self.world.mj_model, data)
        self._u = u
        mo = self.motion
        if mo is not None:
            mo.t0, mo.t_switch = t0, t_switch
            self._hold_now()
        self.resync()

    def observe_mode(self, t: float, q: int) -> None:
        """The run loop reports the controller's mode q at each sample time t [s] (the
        task's ``start = "switch"`` waits for the first q = 1)."""
        if self.motion is not None:
            self.motion.observe_mode(t, q)

    def _record(self, p_ref: np.ndarray) -> None:
        assert self._log is not None
        f1, f2 = self.loop.applied_friction()
        self._log.append(float(self.world.mj_data.time))
        self._log.extend(self.loop.position().tolist())
        self._log.extend(np.asarray(p_ref, dtype=float).tolist())
        self._log.extend((float(self.loop.applied_force()), float(f1), float(f2)))

    def task_log(self) -> np.ndarray:
        """Per control period since the start: t [s], tip centre p (3) and its held reference
        p_ref (3) [m], the normal and friction forces MuJoCo applied in the last physics step
        (f_n, f_t1, f_t2) [N]; ``(0, 10)`` without a task."""
        if not self._log:
            return np.zeros((0, 10))
        return np.frombuffer(self._log, dtype=float).reshape(-1, 10).copy()

    def task_summary(self, solution: Any, fd: float) -> dict[str, Any] | None:
        """The run's ``sliding`` block (:func:`hyforce_mj.arm.sliding.sliding_summary`), or
        None without a task."""
        if self.motion is None:
            return None
        from hyforce_mj.arm.sliding import sliding_summary

        return sliding_summary(solution, self.task_log(), self.motion, fd, self.mu)

    @property
    def last_applied_force(self) -> float:
        """Normal force [N] MuJoCo applied during the last physics step (mj_contactForce)."""
        return self.loop.applied_force()

    @property
    def in_contact(self) -> bool:
        """Whether the tip/plate contact row exists at the current state."""
        return self.loop.in_contact()

    def resync(self) -> None:
        """Recompute the inner loop's terms at MuJoCo's current state (after ``mj_step1``),
        e.g. after the state was restored with ``mj_copyData``."""
        self.osc.prepare()
        self.loop.resync()

    # -- the wrist force/torque sensor -------------------------------------------------------
    def _raw_wrist(self, d: mujoco.MjData) -> float:
        """-n . (the force sensor's reading in world axes) [N]: the parent's push on the tool
        along -n, i.e. fc + m_tool (n . g) at rest (MuJoCo's force sensor gives the force of
        the parent body on the sensed one, in the site frame)."""
        w = self.world
        adr = int(w.mj_model.sensor_adr[0])
        f_site = d.sensordata[adr:adr + 3]
        rot = d.site_xmat[w.wrist_site].reshape(3, 3)
        return -float(w.plate_normal @ (rot @ f_site))

    def _start_reading(self) -> float:
        """The raw wrist reading the first physics step will make (on a copy of the data
        under the start's OSC torque for u = 0): the tare [N]."""
        m, w = self.world.mj_model, self.world
        scratch = mujoco.MjData(m)
        mujoco.mj_copyData(scratch, m, w.mj_data)
        self.osc.torque_into(scratch.qfrc_applied, 0.0)
        mujoco.mj_forward(m, scratch)
        return self._raw_wrist(scratch)

    def wrist_force(self) -> float:
        """The wrist sensor's normal force [N]: ``-n . F_sensor - offset`` (offset: the tool's
        weight along n from the model, ``m_tool (n . g)``, or the tare at t = 0), as of the
        last physics step (before the first step: the start reading a first step makes). What
        remains besides fc is the tool's inertia, ``-m_tool n . a_tool``."""
        if self.world.wrist_site < 0:
            raise InputError("sensor.source", "this arm was built without the wrist sensor")
        if not self._stepped:
            if self._first_wrist is None:
                self._first_wrist = self._start_reading()
            return self._first_wrist - self._wrist_offset
        return self._raw_wrist(self.world.mj_data) - self._wrist_offset

    # -- normal-direction state -------------------------------------------------------------
    def state(self) -> PlantState:
        """t [s], x1 [mm], x2 [mm/s], fc [N] (MuJoCo's contact force at this state, u held)."""
        x1, x2, f = self.loop.normal_state(self._u)
        return PlantState(float(self.world.mj_data.time), m_to_mm(x1), m_to_mm(x2), f)

    def step(self, u: float, dt: float) -> None:
        """Hold ``u`` [N] for ``dt`` [s] (a multiple of the timestep); OSC every physics step."""
        ts = self.config.timestep
        n = physics_steps(ts, u, dt, float(self.world.mj_data.time))
        self._u = u = float(u)
        st = self.surface_step
        if st is not None:
            t0 = float(self.world.mj_data.time)
            k = round((st.t - t0) / ts)  # physics steps before the change
            if k <= n:
                if k > 0:
                    self._advance(u, k, record=k == n)
                self._change_surface(st.ke, st.be)
                n -= max(k, 0)
                if n == 0:
                    return
        self._advance(u, n)

    def _change_surface(self, ke: float, be: float) -> None:
        """The plate becomes ke [N/mm], be [N*s/mm] now: the calibrated solref
        (:func:`set_plate_contact`), then the contact rows of the current state are rebuilt
        (``mj_step1`` at the same state) and the inner loop resynced (both loops read MuJoCo's
        efc_aref and efc_R each physics step: nothing else caches the surface)."""
        set_surface_contact(self.world, ke, be, self.config.friction_damping)
        self.ke, self.be, self.surface_step = ke, be, None
        mujoco.mj_step1(self.world.mj_model, self.world.mj_data)
        self.resync()

    def _advance(self, u: float, n: int, record: bool = True) -> None:
        """``n`` physics steps under ``u``; ``record``: log the task row of the control period
        (False for the first part of a period split by a surface step)."""
        ts = self.config.timestep
        mo = self.motion
        self._stepped = True
        if mo is None:
            diverged = self.loop.step(u, n)
        elif mo.active(float(self.world.mj_data.time) + n * ts):
            held = mo.held(self.world.mj_data.time + ts * np.arange(1, n + 1))
            diverged = self.loop.step_ref(u, n, held)
            if record:
                self._record(held[-1, :3])
        else:
            diverged = self.loop.step(u, n)
            if record:
                self._record(mo.p_hold)
        if diverged:
            raise RunError(self.diverged_message(u))

    def bad_command(self, u: float) -> str:
        """The RunError message of a non-finite command ``u`` [N] (before a step; the one
        :func:`physics_steps` raises)."""
        return f"non-finite command u={u} at t={self.world.mj_data.time:.6f} s"

    def diverged_message(self, u: float) -> str:
        """The RunError message of a step that diverged under ``u`` [N] (at its state)."""
        x1, x2, _ = self.loop.normal_state(u)
        steps = self.loop.counters().steps
        return (f"arm diverged at t={self.world.mj_data.time:.6f} s, physics step "
                f"{steps}: x1={m_to_mm(x1)} mm, x2={m_to_mm(x2)} mm/s")

    def blocks(self, controller: Any, sensor: Any, period: float, stop: Any,
               refused: str | None) -> Any:
        """The compiled closed loop for a run (:class:`hyforce_mj.arm.blocks.BlockRunner`)
        or None for the Python loop (``stop``: None or a ``QuadraticStop``). ``refused``: the
        run loop's own reason (an observer, a Python stop condition, the option), else
        :func:`hyforce_mj.arm.blocks.refusal` decides. The choice and its reason are the
        metrics' ``closed_loop``, ``closed_loop_reason``."""
        from hyforce_mj.arm.blocks import BlockRunner, refusal

        why = refused if refused is not None else refusal(self, controller, sensor, period)
        self.closed_loop = "python" if why is not None else "native"
        self.closed_loop_reason = why if why is not None else (
            "an affine controller, the built-in sensor and the compiled inner loop")
        return None if why is not None else BlockRunner(self, controller, sensor, period, stop)

    def _shape_metrics(self) -> dict[str, Any]:
        """The flat tool's and curved surfaces' keys (none for the sphere on a plane)."""
        shape = self.world.shape
        if shape is None:
            return {}
        out: dict[str, Any] = {"tool": shape.tool, "surface": shape.kind,
                               "contact_points": shape.n_contacts,
                               "inner_loop_reason": getattr(self.loop, "reason", "")}
        if shape.tool == "flat":
            assert isinstance(self.osc, ShapeOSC)
            out["max_face_tilt_deg"] = math.degrees(self.osc.tilt)
        return out

    def metrics(self) -> dict[str, Any]:
        """Inner-loop quality: drifts, torque use, saturation, apparent masses, force check."""
        c = self.loop.counters()
        return {
            "max_tangential_drift_mm": m_to_mm(float(c.drift_t)),
            "max_orientation_drift_rad": float(c.drift_r),
            "peak_torque_ratio": c.peak.tolist(),
            "saturated_steps": c.saturated,
            "other_constraint_steps": c.other,
            "physics_steps": c.steps,
            "natural_mass_kg": self.natural_mass_kg,
            "natural_mass": mass_from_si(self.natural_mass_kg),
            "held_mass_kg": self.held_mass_kg,
            "plant_mass": self.mass,
            "max_force_prediction_error_n": c.f_err,
            "inner_loop": self.inner_loop,
            "closed_loop": self.closed_loop,
            "closed_loop_reason": self.closed_loop_reason,
        } | self._shape_metrics() | ({"mu": self.mu, "max_friction_prediction_error_n": c.ft_err}
                                     if self.mu > 0 else {})
