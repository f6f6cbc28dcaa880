"""DrakeArmPlant: the arm in Drake seen along the plate normal, implementing ``StepPlant``.

The same quantities as :class:`hyforce_mj.arm.plant.ArmPlant` (``x1 = r - n.(p_c - p_s)`` [mm],
``x2 = x1'`` [mm/s], ``fc`` [N]), the same start (:func:`hyforce_mj.arm.plant.start_state`),
the same OSC law (:class:`hyforce_mj.arm.osc.OSC`, eq. 3, Pinocchio on Drake's state, clipped
at the URDF effort limits) applied as generalized forces every physics step, then one discrete
SAP step of Drake's plant (:mod:`hyforce_mj.drake.model`).

**The contact force in the step (the shaped loop).** SAP's force over a step from (x1, x2)
is implicit (point contact, one frictionless pair, compliant regime): with the end-of-step rate
``x2'`` and penetration ``x1 + dt x2'``,

    f = max(0, ke (x1 + dt x2') + be x2') = max(0, ke x1 + c x2'),      c = be + dt ke,

and ``x2' = x2 + dt J_c M^-1 (tau - h - J_c^T f)`` (Drake's free motion uses M and the bias h
of the start of the step). The OSC torque is affine in u and f, so ``f`` is affine in u:
exactly MuJoCo's form ``f = (a_ref - g_0 - g_u u)/(R - g_u)`` with ``R = 1/(c dt)`` and
``a_ref = (ke x1 + c x2)/(c dt)`` (:class:`DrakeOSC` sets these; the OSC's closed form then
predicts Drake's force and cancels it in the same step, as on MuJoCo). Hence
``m x1'' = u - f`` holds step by step with Drake's own force: an implicit-Euler step of the
reduced plant, where MuJoCo's is semi-implicit. The prediction is checked against Drake's
ContactResults every step (``max_force_prediction_error_n``). The natural inertia needs no
prediction (its torque does not depend on f).

**Other plate laws** (:mod:`hyforce_mj.drake.contact`): Hunt-Crossley, ``f = ke (x1 + dt x2')
(1 + d x2')``, the quadratic's root (:meth:`DrakeOSC.force`); the hydroelastic plate, no closed
form: Drake's own solve iterated to a fixed point per physics step (``ITERATIONS``).

**The state's force.** ``state().fc`` is the force Drake applied over the step that ended at
this state, i.e. the Kelvin-Voigt law of this (end-of-step) state; before the first step the
law at the start state. (ContactResults' penetration depth is the start-of-step one.)

The Drake arm runs frictionless, without a [task], a wrist sensor or a surface step (each
refused in one line naming its key).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, cast

import mujoco
import numpy as np

from hyforce_mj.arm.model import World, resolved_config
from hyforce_mj.arm.osc import OSC
from hyforce_mj.arm.plant import check_inputs, hold_start, physics_steps, start_state
from hyforce_mj.errors import RunError, ScenarioError
from hyforce_mj.scenario.arm import ArmConfig
from hyforce_mj.sim.plant import Capabilities, PlantState
from hyforce_mj.units import damping_to_si, m_to_mm, mass_from_si, mass_to_si, stiffness_to_si
from hyforce_mj.versions import warn_untested

from .contact import SurfaceLaw
from .model import DrakeWorld, build_drake_world

ENGINE = "drake"
ITERATIONS = 8  #: most Drake solves per physics step for the hydroelastic plate's force
ITERATION_TOL = 1e-9  #: [N] the fixed point's tolerance (contraction ~ c dt / m_true per solve)
_ONLY = "is not available on arm.engine = 'drake' (MuJoCo's arm has it)"


class DrakeOSC(OSC):
    """The shared OSC with Drake's contact terms (see the module docstring): after the
    Pinocchio terms of :meth:`OSC.prepare`, the contact row ``J_c = -e3^T J_p`` (MuJoCo's sign:
    the contact's generalized force is ``J_c^T f``), ``R = 1/(c dt)``, ``a_ref = (ke x1 + c x2)
    / (c dt)`` whenever the tip penetrates at the start of the step (Drake's point contact
    exists only then)."""

    def __init__(self, world: DrakeWorld, config: ArmConfig, mass_kg: float, law: SurfaceLaw
                 ) -> None:
        super().__init__(cast(World, world), config, mass_kg)
        self._dw = world
        self.x1_si = 0.0  #: penetration at the current state [m]
        self.x2_si = 0.0  #: its rate [m/s]
        self.set_surface(law)

    def set_surface(self, law: SurfaceLaw) -> None:
        """The plate's law (the contact terms of the next prepare)."""
        self.law = law
        self.hunt_crossley = law.model == "hunt_crossley"
        #: hydroelastic: no closed form, the plant iterates Drake's own step (torque_with)
        self.iterate = law.model == "hydroelastic"
        self.k_si = stiffness_to_si(law.ke)
        self.d_si = law.dissipation * 1e3  # [s/m]
        self.c_si = damping_to_si(law.be) + self._dw.timestep * self.k_si

    def prepare(self) -> None:
        """Pinocchio terms at the joint state, then Drake's contact terms."""
        super().prepare()  # no MuJoCo rows: contact = other_constraints = False
        w = self._dw
        self.x1_si = x1 = w.tip_radius - float(w.plate_normal @ (self.p - w.plate_point))
        self.x2_si = x2 = float(self.e3 @ self.pdot)
        if x1 > 0.0:
            self.contact = True
            np.matmul(-self.e3, self.jac[:3], out=self.jc)
            if self.hunt_crossley or self.iterate:  # R = 0 keeps denom = beta/dt (force())
                self.r_c = self.aref = 0.0
                return
            cdt = self.c_si * w.timestep
            self.r_c = 1.0 / cdt
            self.aref = (self.k_si * x1 + self.c_si * x2) / cdt

    def force(self, u: float) -> float:
        """Drake's contact force [N] in the step under command u. Kelvin-Voigt: the OSC's closed
        form; Hunt-Crossley: with the end-of-step rate ``y = alpha - beta f`` (``alpha = x2 -
        dt (g_0 + g_u u)``, ``beta = dt (denom - R)``), ``f = k (x1 + dt y)(1 + d y)`` is a
        quadratic in y (its root nearest the linear one), 0 where a factor is negative."""
        if not self.hunt_crossley or not self.contact:
            return super().force(u)
        if not self.fresh:
            self.compute()
        dt, k, d, x1 = self._dw.timestep, self.k_si, self.d_si, self.x1_si
        alpha = self.x2_si - dt * (self.g_0 + self.g_u * u)
        beta = dt * (self.denom - self.r_c)
        a2, b2, c2 = beta * k * d * dt, 1.0 + beta * k * (dt + d * x1), beta * k * x1 - alpha
        y = -2.0 * c2 / (b2 + math.sqrt(max(b2 * b2 - 4.0 * a2 * c2, 0.0)))
        pen, rate = x1 + dt * y, 1.0 + d * y
        return k * pen * rate if pen > 0.0 and rate > 0.0 else 0.0

    def torque_with(self, out: np.ndarray, u: float, f: float) -> None:
        """The joint torques [N*m] for command u [N] with the contact force f [N] cancelled
        (shaped; natural: f unused) into ``out``."""
        if not self.fresh:
            self.compute()
        mujoco.mju_addScl(out, self.base, self.tau_u, u)
        if self.shaped and self.contact and f != 0.0:
            mujoco.mju_addToScl(out, self.tau_s, -f)

    def torque_into(self, out: np.ndarray, u: float) -> float:
        """The joint torques [N*m] for command u [N] into ``out`` (shaped: Drake's force of
        :meth:`force` cancelled in the same step); return that force [N]."""
        if not self.hunt_crossley:
            return super().torque_into(out, u)
        if not self.fresh:
            self.compute()
        mujoco.mju_addScl(out, self.base, self.tau_u, u)
        if not self.contact:
            return 0.0
        f = self.force(u)
        if self.shaped and f != 0.0:
            mujoco.mju_addToScl(out, self.tau_s, -f)
        return f


class DrakeArmPlant:
    """The Drake arm under the OSC inner loop; normal-direction state in N, mm, s.

    ``mass`` [N*s^2/mm] as on :class:`hyforce_mj.arm.plant.ArmPlant` (the requested one for
    ``inertia = "shaped"``, the natural apparent mass for ``"natural"``). The keywords of
    ArmPlant that the Drake arm does not offer are refused when given (mu > 0, task, wrist,
    surface_step)."""

    def __init__(self, config: ArmConfig, ke: float, be: float, mass: float = 1.0,
                 x1: float = -1.0, x2: float = 0.0, mu: float = 0.0, task: Any = None,
                 wrist: bool = False, tare: bool = False, surface_step: Any = None,
                 law: SurfaceLaw | None = None) -> None:
        check_inputs(config, ke, be, mass, x1, x2)
        for key, given in (("environment.mu", mu != 0.0), ("task", task is not None),
                           ("sensor.source", wrist), ("environment.step", surface_step is not None)):
            if given:
                raise ScenarioError(key, f"{'friction' if key.endswith('mu') else key} {_ONLY}")
        warn_untested()
        self.config = config = resolved_config(config)
        self.ke, self.be, self.mu = ke, be, 0.0
        #: the plate's law (default Kelvin-Voigt ke, be; see hyforce_mj.drake.contact)
        self.law = law = law if law is not None else SurfaceLaw("kelvin_voigt", ke, be)
        self.capabilities = Capabilities(metrics=self.metrics)
        if law.model == "hydroelastic" and law.tip_radius != config.tip_radius:
            law = self.law = replace(law, tip_radius=config.tip_radius)
        self.world = w = build_drake_world(config, law)
        q, v = start_state(cast(World, w), config, x1, x2)
        self._nq = len(q)
        state = w.mj_data
        state.qpos[:], state.qvel[:] = q, v
        w.plant.SetPositionsAndVelocities(w.plant_context, np.concatenate([q, v]))
        self.osc = DrakeOSC(w, config, mass_to_si(mass), law)
        self.natural_mass_kg, self.held_mass_kg, self.mass = hold_start(self.osc, config, ke,
                                                                        mass)
        self._u = 0.0
        self._time = 0.0
        self._np_min = float(w.plate_normal @ w.plate_point) + w.tip_radius \
            - 0.9 * w.tip_radius
        self._tau = np.zeros(w.nv)
        self._ratio = np.zeros(w.nv)
        self._peak = np.zeros(w.nv)
        self._saturated = self._other = self._steps = 0
        self._f_err = 0.0
        self._applied = 0.0
        self._stepped = False
        self._force_port = w.plant.get_applied_generalized_force_input_port()
        self._contact_port = w.plant.get_contact_results_output_port()
        self._fixed = self._force_port.FixValue(w.plant_context, self._tau)

    # -- the StepPlant protocol --------------------------------------------------------------
    def state(self) -> PlantState:
        """t [s], x1 [mm], x2 [mm/s], fc [N] (the force of the step that ended here; before
        the first step the Kelvin-Voigt law at the start state)."""
        o = self.osc
        x1, x2 = m_to_mm(o.x1_si), m_to_mm(float(o.e3 @ o.pdot))
        if self._stepped:
            fc = self._applied
        else:
            fc = self.law.force(x1, x2)
        return PlantState(self._time, x1, x2, fc)

    def step(self, u: float, dt: float) -> None:
        """Hold ``u`` [N] for ``dt`` [s] (a multiple of the timestep); OSC every physics step."""
        n = physics_steps(self.config.timestep, u, dt, self._time)
        self._u = u = float(u)
        self._stepped = True
        if self._advance(u, n):
            s = self.state()
            raise RunError(f"arm diverged at t={self._time:.6f} s, physics step {self._steps}: "
                           f"x1={s.x1} mm, x2={s.x2} mm/s")

    def _advance(self, u: float, n: int) -> int:
        """``n`` physics steps under ``u``: OSC torque (clipped), Drake's step, the applied
        force; 1 if the arm diverged (x1 > 0.9 r or a non-finite state), else 0."""
        w, o = self.world, self.osc
        plant, pc = w.plant, w.plant_context
        tau = self._tau
        qpos, qvel, nq = w.mj_data.qpos, w.mj_data.qvel, self._nq
        normal, e6, np_min, ts = w.plate_normal, o.e6, self._np_min, self.config.timestep
        for _ in range(n):
            if o.iterate and o.contact:  # hydroelastic: Drake's own force, to a fixed point
                f, fa = self._applied, math.inf
                for _ in range(ITERATIONS):
                    o.torque_with(tau, u, f)
                    self._clip(tau)
                    self._force_port.FixValue(pc, tau)
                    fa = self._normal_force(self._contact_port.Eval(pc))
                    if abs(fa - f) <= ITERATION_TOL:
                        break
                    f = fa
                self._count(tau, clipped=True)
            else:
                f = o.torque_into(tau, u)
                self._count(tau)
                self._force_port.FixValue(pc, tau)
                fa = self._normal_force(self._contact_port.Eval(pc))
            if np.any(qpos < w.q_lower) or np.any(qpos > w.q_upper):
                self._other += 1  # a joint past its limit: SAP's limit constraint acts
            self._applied = fa
            if o.contact or fa != 0.0:
                self._f_err = max(self._f_err, abs(fa - f))
            x = plant.EvalUniquePeriodicDiscreteUpdate(pc).value()
            pc.SetDiscreteState(x)
            qpos[:] = x[:nq]
            qvel[:] = x[nq:]
            self._time += ts
            o.prepare()
            self._steps += 1
            n_p, x2 = float(normal @ o.p), float(e6 @ o.twist)
            if not (n_p >= np_min and math.isfinite(n_p) and math.isfinite(x2)):
                return 1
        return 0

    def _clip(self, tau: np.ndarray) -> None:
        lim = self.world.tau_limit
        np.clip(tau, -lim, lim, out=tau)

    def _count(self, tau: np.ndarray, clipped: bool = False) -> None:
        """Peak torque ratios and saturated steps of this step's torque (clipped here unless
        ``clipped``)."""
        ratio, lim = self._ratio, self.world.tau_limit
        np.abs(tau, out=ratio)
        np.divide(ratio, lim, out=ratio)
        np.maximum(self._peak, ratio, out=self._peak)
        top = max(ratio.tolist())
        if top >= 1.0 if clipped else top > 1.0:
            self._saturated += 1
            if not clipped:
                self._clip(tau)

    def _normal_force(self, results: Any) -> float:
        """The normal force [N] of the plate on the tip in the step (the pairs' or the
        hydroelastic surfaces' forces along n)."""
        n = self.world.plate_normal
        total = 0.0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            # contact_force: on body B, at the contact point; B may be the tip or the world
            total += abs(float(n @ info.contact_force()))
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            total += abs(float(n @ info.F_Ac_W().translational()))
        return total

    # -- what the Python loop and ArmPlant also offer ----------------------------------------
    @property
    def command(self) -> float:
        """The held normal force command u [N]."""
        return self._u

    @property
    def last_applied_force(self) -> float:
        """Normal force [N] Drake applied during the last physics step (ContactResults)."""
        return self._applied

    @property
    def in_contact(self) -> bool:
        """Whether the tip penetrates the plate at the current state (Drake's point contact
        of the next step)."""
        return self.osc.contact

    def metrics(self) -> dict[str, Any]:
        """Inner-loop quality, the keys of ``ArmPlant.metrics()`` and ``engine``."""
        o = self.osc
        if not o.fresh:
            o.compute()
        return {
            "max_tangential_drift_mm": m_to_mm(float(o.drift_t)),
            "max_orientation_drift_rad": float(o.drift_r),
            "peak_torque_ratio": self._peak.tolist(),
            "saturated_steps": self._saturated,
            "other_constraint_steps": self._other,
            "physics_steps": self._steps,
            "natural_mass_kg": self.natural_mass_kg,
            "natural_mass": mass_from_si(self.natural_mass_kg),
            "held_mass_kg": self.held_mass_kg,
            "plant_mass": self.mass,
            "max_force_prediction_error_n": self._f_err,
            "inner_loop": "python",
            "engine": ENGINE,
        }
