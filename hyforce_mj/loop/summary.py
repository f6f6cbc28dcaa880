"""The summary of one run, typed: what ``summary.json`` holds (public keys).

``Summary`` is the solution's :class:`~hyforce_mj.sim.trajectory.Metrics` (switches, bounces,
contacts, impact_velocity, ..., termination) plus the arm's inner-loop metrics
(:class:`ArmMetrics`, arm runs only) plus the run's context: scenario, plant, law, status
("ok" | "failed"), sample_time, design (the designed or given gains and what a phase portrait
draws), environment (the true surface), design_ke, design_be (the surface the controller was
designed for), scenario_resolved, scenario_sha256, versions; ``modes_never_entered`` and
``guards_never_fired`` (:func:`coverage`). ``Summary.to_dict()`` is exactly the
``summary.json`` object (keys in that order, the arm's flattened between the metrics and the
context); ``Summary.from_dict`` reads one back. Units: N, mm, s (arm masses also in kg, as
their keys say).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

from ..core.affine import AffineController
from ..core.contact import HuntCrossley
from ..core.design import portrait
from ..scenario import Scenario, to_dict
from ..sim.trajectory import Metrics
from ..versions import versions


def design_view(sc: Scenario) -> dict[str, Any]:
    """Gains of the run and what the phase portrait needs (designed or given).

    ``ke, be, P, x1F, r_max`` describe the plant the portrait is drawn for, the true surface
    (the switching lines fc = gamma are lines of the true force); ``design_ke, design_be`` the
    controller's belief; with design = "robust", ``robust`` holds the box design
    (``RobustDesign.to_dict()``) and ``in_box`` whether the true surface lies in its box."""
    c = sc.controller
    g1 = c.gamma1 if c.gamma1 is not None else (c.gamma if c.gamma is not None else 0.0)
    g2 = c.gamma2 if c.gamma2 is not None else (c.gamma if c.gamma is not None else g1)
    if sc.affine is not None:  # the lines drawn: the lowest and highest force-only guard levels
        levels = [-g.w0 / g.w3 for gs in sc.affine.guard_table for g in gs if g.signal == "fc"
                  and g.w3 != 0.0]
        g1, g2 = (min(levels), max(levels)) if levels else (0.0, 0.0)
    env, rob = sc.environment, sc.robust
    # the level set drawn: the true plant's own P_f (with design = "robust" the ratio of the
    # certificate the robust design gives that plant)
    be = true_be(sc)
    p2 = c.p2 if rob is None else c.p1 / rob.plant_ratio(env.ke, be)
    view = portrait(env.ke, be, sc.fd, c.kp, sc.x1d, float(g1), float(g2), c.p1, p2,
                    sc.plant.mass)
    view.update(kp=c.kp, kd=c.kd, kf=c.kf, x1d=c.x1d, law=c.law, mode=c.design,
                design_ke=c.design_ke, design_be=c.design_be)
    d = sc.design if sc.design is not None else rob
    if d is not None:
        view.update(kf_range=d.kf_range, gamma1_range=d.gamma1_range,
                    gamma2_range=d.gamma2_range, v_max=d.v_max, x1d_min=d.x1d_min)
    if rob is not None:
        view.update(robust=rob.to_dict(), in_box=bool(
            rob.ke_range[0] <= env.ke <= rob.ke_range[1]
            and rob.be_range[0] <= be <= rob.be_range[1]))
    return view


def true_be(sc: Scenario) -> float:
    """The true surface's Kelvin-Voigt damping [N*s/mm]: ``environment.be``; on a
    Hunt-Crossley surface its damping at the force loop's equilibrium x1F = fd/ke,
    ``dissipation*fd`` (``HuntCrossley.linearized_be``; if that is 0, the design's belief
    ``design_be``, else ``environment.be``: the portrait needs a damping > 0)."""
    surface = sc.surface
    if isinstance(surface, HuntCrossley):
        be = surface.linearized_be(sc.fd / surface.ke)
        if be > 0.0:
            return be
        return sc.controller.design_be or sc.environment.be
    return sc.environment.be


def environment_view(sc: Scenario) -> dict[str, Any]:
    """summary.json's ``environment``: ke, be and, beyond Kelvin-Voigt, the model and its
    dissipation [s/mm] (Hunt-Crossley and hydroelastic: ``be`` is its damping at the force
    equilibrium, ``dissipation*fd``, 0 for an undamped spring; hydroelastic: also its
    modulus [N/mm^2] and slab thickness [mm])."""
    env, surface = sc.environment, sc.surface
    be = surface.linearized_be(sc.fd / env.ke) if isinstance(surface, HuntCrossley) else env.be
    out: dict[str, Any] = {"ke": env.ke, "be": be}
    if env.model != "kelvin_voigt":
        out.update(model=env.model, dissipation=env.dissipation)
    if env.model == "hydroelastic":  # its damping at the force equilibrium, as Hunt-Crossley's
        out.update(be=float(env.dissipation or 0.0) * sc.fd,
                   hydroelastic_modulus=env.hydroelastic_modulus,
                   slab_thickness=env.slab_thickness)
    return out


@dataclass(frozen=True, slots=True)
class ArmMetrics:
    """Inner-loop quality of an arm run (``ArmPlant.metrics()``)."""

    max_tangential_drift_mm: float  #: largest tip drift off the normal [mm]
    max_orientation_drift_rad: float  #: largest tool orientation error [rad]
    peak_torque_ratio: tuple[float, ...]  #: per joint: peak |tau| / URDF effort limit
    saturated_steps: int  #: physics steps with a torque clipped at its limit
    other_constraint_steps: int  #: physics steps with constraints besides the plate contact
    physics_steps: int
    natural_mass_kg: float  #: the arm's own apparent mass along the normal at the start [kg]
    natural_mass: float  #: the same [N*s^2/mm]
    held_mass_kg: float  #: apparent mass of the held directions [kg]
    plant_mass: float  #: the mass of m x1'' = u - fc the run used [N*s^2/mm]
    max_force_prediction_error_n: float  #: inner loop's contact force vs MuJoCo's [N]
    inner_loop: str  #: "native" (compiled step) or "python"
    #: with plate friction only (environment.mu > 0): mu, and the friction rows' prediction error
    mu: float | None = None
    max_friction_prediction_error_n: float | None = None
    #: with a [task] only: the sliding study's block (hyforce_mj.arm.sliding)
    sliding: dict[str, Any] | None = None
    #: the flat tool or a curved surface only (arm.shapes): the tool, the surface, the
    #: contact points of the calibrated set, why the Python inner loop ("" if asked for)
    tool: str | None = None
    surface: str | None = None
    contact_points: int | None = None
    inner_loop_reason: str | None = None
    #: the flat tool only: largest angle between its face normal and the surface normal [deg]
    max_face_tilt_deg: float | None = None
    #: the physics engine, on arm.engine = "drake" only ("drake"; absent: MuJoCo)
    engine: str | None = None
    #: the run loop: "native" (the whole closed loop compiled, arm/blocks.py) or "python"
    #: (loop/sampled.py), and why (absent in summaries written before it existed)
    closed_loop: str | None = None
    closed_loop_reason: str | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ArmMetrics:
        """From the matching keys of a summary (other keys ignored)."""
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d or f.name not in _OPTIONAL}
        kw["peak_torque_ratio"] = tuple(kw["peak_torque_ratio"])
        return cls(**kw)

    @classmethod
    def from_plant(cls, d: dict[str, Any]) -> ArmMetrics:
        """From ``ArmPlant.metrics()``, which must give exactly these fields (a key added
        there belongs here too, or summary.json would drop it)."""
        names = {f.name for f in fields(cls)} - {"sliding"}  # "sliding": run() adds it
        if not names - _OPTIONAL <= set(d) <= names:
            raise TypeError(f"ArmPlant.metrics() keys differ from ArmMetrics: extra "
                            f"{sorted(set(d) - names)}, missing {sorted(names - _OPTIONAL - set(d))}")
        return cls.from_dict(d)

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(ArmMetrics)
             if f.name not in _OPTIONAL or getattr(self, f.name) is not None}
        d["peak_torque_ratio"] = list(self.peak_torque_ratio)
        return d


_OPTIONAL = {"mu", "max_friction_prediction_error_n", "sliding", "tool", "surface",
             "contact_points", "inner_loop_reason", "max_face_tilt_deg", "engine",
             "closed_loop", "closed_loop_reason"}  #: keys only some arm runs have


@dataclass(frozen=True, slots=True)
class Summary(Metrics):
    """``summary.json`` as an object: the metrics, ``arm`` (arm runs), the run's context."""

    arm: ArmMetrics | None  #: flattened into the JSON object
    scenario: str  #: the scenario's name
    plant: str  #: "reduced" | "arm"
    #: the impact faster than the design's v* (Sec. V): outside the no-bounce guarantee;
    #: None without a design or without contact
    impact_exceeds_v_max: bool | None
    #: values the validation changed on its own (Scenario.notes) and what the run ignored
    #: (:func:`run_notes`)
    notes: tuple[str, ...]
    #: the law's modes the run never was in, by name (None: a controller without a known
    #: structure was given to ``run``)
    modes_never_entered: tuple[str, ...] | None
    #: the law's guards that never fired, by name "from -> to" (:func:`coverage`; None as above)
    guards_never_fired: tuple[str, ...] | None
    law: str  #: "hybrid" | "discontinuous" | "threshold"
    status: str  #: "ok" | "failed" (diverged or zeno)
    sample_time: float  #: control/sensor period [s]; 0: the exact continuous simulation
    design: dict[str, Any]  #: gains and phase-portrait data (``design_view``)
    environment: dict[str, float]  #: the true surface: ke [N/mm], be [N*s/mm]
    #: the surface the controller was designed for (None with design = "robust" or "manual")
    design_ke: float | None
    design_be: float | None
    #: with ``[environment] step`` only: what the step did (:func:`step_outcome`)
    surface_step: dict[str, Any] | None
    scenario_resolved: dict[str, Any]  #: the scenario with designed values filled in
    scenario_sha256: str  #: of the scenario file's bytes
    versions: dict[str, Any]  #: packages, Python and the lock that make the result reproducible

    def to_dict(self) -> dict[str, Any]:
        """The ``summary.json`` object (keys in its order)."""
        d = Metrics.to_dict(self)
        if self.arm is not None:
            d.update(self.arm.to_dict())
        d.update({k: getattr(self, k) for k in _CONTEXT})
        if d["surface_step"] is None:  # only runs with a step have the key
            del d["surface_step"]
        d["notes"] = list(self.notes)
        for k in _COVERAGE:
            v = d[k]
            d[k] = None if v is None else list(v)
        return d

    def __call__(self) -> dict[str, Any]:
        """``res.summary()``, as 0.1 spelled it (a method returning the dict): the same as
        :meth:`to_dict`."""
        return self.to_dict()

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Summary:
        """Read a ``summary.json`` object back."""
        kw: dict[str, Any] = {k: d.get(k) if k in _ABSENT_OK else d[k]
                              for k in (*_METRICS, *_CONTEXT)}
        kw["switch_times"] = tuple(kw["switch_times"])
        kw["notes"] = tuple(kw["notes"])
        for k in _COVERAGE:  # (absent from a summary.json written before they existed)
            kw[k] = None if kw[k] is None else tuple(kw[k])
        arm = ArmMetrics.from_dict(d) if "inner_loop" in d else None
        return cls(arm=arm, **kw)


_METRICS = tuple(f.name for f in fields(Metrics))
_CONTEXT = tuple(f.name for f in fields(Summary) if f.name not in _METRICS and f.name != "arm")
_COVERAGE = ("modes_never_entered", "guards_never_fired")
_ABSENT_OK = {"surface_step", *_COVERAGE}


def guard_names(machine: Any) -> list[list[str]]:
    """Per mode, its guards' names in file order: "from -> to", with `` [k]`` (k: the guard's
    index among its mode's guards) when the mode has more than one guard to that target."""
    modes = machine.modes
    out = []
    for q, gs in enumerate(machine.guard_table):
        targets = [g.target for g in gs]
        out.append([f"{modes[q]} -> {modes[g.target]}"
                    + (f" [{k}]" if targets.count(g.target) > 1 else "")
                    for k, g in enumerate(gs)])
    return out


def _fired_guard(guards: Sequence[Any], jump: Any) -> int | None:
    """Which of a mode's ``guards`` took ``jump`` (``trajectory.Jump``): the one to its
    target reading its signal; of several, the first that holds at the jump's measured value
    (``Jump.value``: fc, x1, or an affine guard's left side without its constant)."""
    cands = [k for k, g in enumerate(guards) if g.target == jump.q_to]
    same = [k for k in cands if guards[k].signal == jump.signal]
    cands = same or cands
    if len(cands) <= 1:
        return cands[0] if cands else None

    def margin(g: Any) -> float:
        if g.signal == "fc":
            v = g.w3 * jump.value + g.w0
        elif g.signal == "x1":
            v = g.w1 * jump.value + g.w0
        else:
            v = jump.value + g.w0
        return float(v)

    # the simulator locates a crossing to rounding: a margin a hair below 0 still holds
    m = [margin(guards[k]) for k in cands]
    tol = [1e-9 * (1.0 + abs(guards[k].w0)) for k in cands]
    return next((k for k, v, e in zip(cands, m, tol, strict=True) if v >= -e),
                cands[max(range(len(m)), key=m.__getitem__)])


def coverage(machine: Any, q0: int, jumps: Sequence[Any]
             ) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """``(modes_never_entered, guards_never_fired)`` of a run of ``machine`` (an
    ``affine.AffineController``; a built-in law's ``.machine``) started in mode ``q0`` with
    these jumps: the names of the modes neither the start nor any jump was in, and of the
    guards (:func:`guard_names`) no jump took, in mode and file order. None when a jump is
    not one of ``machine``'s (the run's controller was another)."""
    names = guard_names(machine)
    entered = {q0} | {j.q_from for j in jumps} | {j.q_to for j in jumps}
    fired: set[tuple[int, int]] = set()
    for j in jumps:
        if not (0 <= j.q_from < len(names) and 0 <= j.q_to < len(names)):
            return None
        gs = machine.guard_table[j.q_from]
        if not any(g.target == j.q_to and g.signal == j.signal for g in gs):
            return None
        k = _fired_guard(gs, j)
        if k is not None:
            fired.add((j.q_from, k))
    modes = tuple(m for q, m in enumerate(machine.modes) if q not in entered)
    guards = tuple(n for q, ns in enumerate(names) for k, n in enumerate(ns)
                   if (q, k) not in fired)
    return modes, guards


def run_notes(sc: Scenario, plant: str) -> tuple[str, ...]:
    """What a run of ``sc`` on ``plant`` ignores, one line each naming the key (as
    ``Scenario.notes`` do for what the validation changed): ``environment.mu`` on the reduced
    model; on the arm, what its model changed (held joints, replaced meshes, no torque limits:
    ``hyforce_mj.arm.source``)."""
    notes = []
    if plant == "reduced" and sc.environment.mu > 0:
        notes.append(f"environment.mu: {sc.environment.mu:g} is ignored on the reduced model "
                     "(it has no tangential motion; plate friction acts on the arm only)")
    if plant == "arm" and sc.arm is not None:  # what the robot's model changed (arm.source)
        from ..arm.model import robot_model

        arm = sc.arm
        key = "arm.urdf" if arm.urdf else "arm.mjcf" if arm.mjcf else "arm.robot"
        notes += [f"{key}: {n}" for n in robot_model(arm).notes]
    return tuple(notes)


STEP_FORCE_TOL = 0.01  #: a run recovered from a surface step: |fc_end - fd| <= this * fd


def step_outcome(metrics: Metrics, sc: Scenario, contacts: Sequence[Any] = (),
                 jumps: Sequence[Any] = ()) -> dict[str, Any] | None:
    """What ``[environment] step`` did: the surfaces, the losses of contact and switches after
    it, and ``recovered`` (the run ends in force mode with |fc - fd| <= 1 % fd) or the
    ``reason`` it did not. In position mode the in-contact equilibrium force is
    ``fP = ke m kp x1d / (m kp + ke)`` (u = m kp (x1d - x1) = ke x1): below gamma2 the law never
    switches back to force mode."""
    env, st = sc.environment, sc.environment.step
    if st is None:
        return None
    c, fd = sc.controller, sc.fd
    after_c = [e for e in contacts if e.t >= st.t]
    after_j = [j for j in jumps if j.t >= st.t]
    err = abs(metrics.final_force - fd)
    recovered = metrics.final_mode == 1 and err <= STEP_FORCE_TOL * fd and not metrics.failed
    mk = sc.plant.mass * c.kp
    f_p = st.ke * mk * sc.x1d / (mk + st.ke)
    reason = ""
    if metrics.failed:
        reason = f"the run failed ({metrics.termination})"
    elif metrics.final_mode != 1:
        last = next((j for j in reversed(after_j) if j.q_to == 0), None)
        when = f" (switched to position mode at t = {last.t:.6g} s)" if last else ""
        g2 = c.gamma2 if c.gamma2 is not None else c.gamma
        reason = (f"ended in position mode{when}: its in-contact equilibrium force fP = "
                  f"{f_p:.4g} N on the new surface" + (f" is below gamma2 = {g2:.4g} N, so it "
                  "never switches back" if g2 is not None and f_p < g2 else " (still settling)"))
    elif not recovered:
        reason = f"force not settled: |fc - fd| = {err:.3g} N at the end (> {STEP_FORCE_TOL:g} fd)"
    return {"t": st.t, "ke_before": env.ke, "be_before": env.be, "ke": st.ke, "be": st.be,
            "releases_after": sum(e.kind == "release" for e in after_c),
            "switches_after": len(after_j), "final_force_error": err,
            "position_equilibrium_force": f_p, "recovered": bool(recovered), "reason": reason}


def summarize(metrics: Metrics, arm: ArmMetrics | None, sc: Scenario, plant: str,
              sample_time: float, law: str | None = None, contacts: Sequence[Any] = (),
              jumps: Sequence[Any] = (), controller: Any = None) -> Summary:
    """The summary of a run of ``sc`` on ``plant`` (``law``: the controller's name, default
    the scenario's law; ``controller``: the one the run used, if not the scenario's: its
    ``machine`` or itself when it is an ``AffineController`` gives the modes and guards of
    :func:`coverage`; a ``law`` other than the scenario's without one: both None)."""
    base = {k: getattr(metrics, k) for k in _METRICS}
    machine = getattr(controller, "machine", controller)
    if machine is None and (law is None or (law == sc.controller.law and sc.affine is None)):
        machine = sc.build_controller()  # a built-in law: modes position, force; its guards
        machine = getattr(machine, "machine", machine)
    found = coverage(machine, sc.initial.q, jumps) if isinstance(machine, AffineController) \
        else None
    cov: tuple[Any, Any] = found if found is not None else (None, None)
    des = sc.design if sc.design is not None else sc.robust
    v_max, iv = (des.v_max if des is not None else None), metrics.impact_velocity
    return Summary(**base, arm=arm, scenario=sc.name, plant=plant,
                   impact_exceeds_v_max=None if v_max is None or iv is None else bool(iv > v_max),
                   notes=tuple(sc.notes) + run_notes(sc, plant), modes_never_entered=cov[0],
                   guards_never_fired=cov[1], law=law or sc.controller.law,
                   status="failed" if metrics.failed else "ok",
                   sample_time=sample_time, design=design_view(sc),
                   environment=environment_view(sc),
                   design_ke=sc.controller.design_ke, design_be=sc.controller.design_be,
                   surface_step=step_outcome(metrics, sc, contacts, jumps),
                   scenario_resolved=to_dict(sc), scenario_sha256=sc.source_hash,
                   versions=versions())
