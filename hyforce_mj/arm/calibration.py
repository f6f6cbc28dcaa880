"""Press-test identification of the plate's Kelvin-Voigt law on the arm (``hyforce calibrate``).

The shaped arm presses the tool tip into the plate along a two-sine penetration profile;
MuJoCo's normal contact force of every physics step is fitted by least squares to
``f = ke*x1 + be*x2`` [N, mm, mm/s] and the identified ``ke, be`` are compared with the
targets ``hyforce_mj.arm.contact.set_plate_contact`` was given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.errors import InputError
from hyforce_mj.scenario.arm import REFUSED_ROBOTS, ROBOT_NAMES, ArmConfig
from hyforce_mj.sim.budget import Estimate, Hint, Limits
from hyforce_mj.units import mass_to_si, stiffness_to_si


@dataclass(frozen=True, slots=True)
class Calibration:
    """Press-test identification of the plate's KV law (errors relative, e.g. 1e-3 = 0.1 %)."""

    robot: str
    ke_target: float  #: N/mm
    ke_identified: float
    ke_error: float
    be_target: float  #: N*s/mm
    be_identified: float
    be_error: float
    timestep: float  #: s
    n_samples: int
    omega_dt: float  #: sqrt(ke / m_true) * timestep, m_true the arm's natural mass at the tip
    natural_mass_kg: float
    residual_rms_n: float  #: RMS of f - (ke_id x1 + be_id x2) [N]
    force_range_n: tuple[float, float]
    pen_rate_range_mm_s: tuple[float, float]
    #: m_a of the 3-parameter fit f = ke x1 + be x2 + m_a x1'' [kg]. MuJoCo's soft contact
    #: has f = (a_ref - a0)/(A + R): with the shaped OSC this is KV + x1''/R, i.e. an added
    #: tip mass m_a = d/((1-d) Ahat) (2.35 g on the Panda): the 2-parameter fit's residual
    accel_term_kg: float
    #: contact points of the tool's set (the flat tool: 4 on the plate, each ke/k, be/k; the
    #: fit is of their total normal force against the face's penetration)
    contact_points: int = 1


def calibrate(robot: str, ke: float, be: float, timestep: float | None = None,
              duration: float | None = None, config: ArmConfig | None = None,
              force: float = 5.0, *, limits: Limits | None = None) -> Calibration:
    """Press the tip into the plate along x1d(t) and fit f = ke*x1 + be*x2 by least squares.

    The shaped arm (m = 1 N*s^2/mm) tracks ``x1d = x0 (1 + 0.2 sin(w1 t) + 0.2 sin(w2 t))``,
    ``x0 = force/ke``, ``w2 = 2 ke/be`` (twice the KV corner, clipped to [2 pi, 40 pi] rad/s),
    ``w1 = w2/3.7``, with computed-torque ``u = fc + m (x1d'' + 400 e + 40 e')`` at every physics
    step, so pen and pen rate are both excited (duration default: max(0.4 s, 2 periods of w2);
    the first 0.1 s are not used). ``f`` is MuJoCo's normal contact force
    (``mj_contactForce``) of each step, x1 and x2 the tip sphere's geometric penetration and rate.
    ``timestep`` [s] defaults to the ``[arm]`` default (``ArmConfig().timestep``); ke [N/mm],
    be [N*s/mm], force [N] (the mean press force). Refused before the arm is built when its
    physics steps (``duration/timestep``, one sample row each) are above ``limits``
    (default ``budget.Limits()``: ``max_steps``, ``max_rows``; ``LimitError``, exit 2).
    """
    cfg, x0, w1, w2, n = press_plan(robot, ke, be, timestep, duration, config, force, limits)
    plant = ArmPlant(cfg, ke, be, mass=1.0, x1=x0, x2=0.0)
    return press_test(plant, robot, ke, be, cfg.timestep, x0, w1, w2, n)


def press_plan(robot: str, ke: float, be: float, timestep: float | None,
               duration: float | None, config: ArmConfig | None, force: float,
               limits: Limits | None) -> tuple[ArmConfig, float, float, float, int]:
    """The press test's arm config (shaped, one physics step per control period), mean
    penetration x0 [mm], frequencies w1, w2 [rad/s] and physics steps (see :func:`calibrate`),
    refused above ``limits``; both engines' press tests use it."""
    if robot in REFUSED_ROBOTS and not (config is not None and config.user):
        raise InputError("calibrate.robot", f"{robot}: {REFUSED_ROBOTS[robot]}")
    if robot not in ROBOT_NAMES and not (config is not None and config.user):
        raise InputError("calibrate.robot",
                         f"unknown robot {robot!r}; valid: {', '.join(ROBOT_NAMES)}, or your "
                         "own (arm.urdf / arm.mjcf)")
    base = config if config is not None else ArmConfig(robot=robot)
    if timestep is None:
        timestep = base.timestep
    cfg = replace(base, timestep=timestep, control_period=timestep, inertia="shaped") \
        if base.user else replace(base, robot=robot, timestep=timestep,
                                  control_period=timestep, inertia="shaped")
    x0 = force / ke
    w2 = min(max(2.0 * ke / be if be > 0 else 40 * math.pi, 2 * math.pi), 40 * math.pi)
    w1 = w2 / 3.7
    if duration is None:
        duration = max(0.4, 0.1 + 2 * 2 * math.pi / w2)
    n = round(duration / timestep)
    hint = Hint("arm.timestep", "use a longer arm.timestep")
    Estimate(float(n), 0.0, float(n), rows_hint=hint, steps_hint=hint,
             what="calibrate").check(limits)
    return cfg, x0, w1, w2, n


def press_test(plant: Any, robot: str, ke: float, be: float, timestep: float, x0: float,
               w1: float, w2: float, n: int, end_of_step: bool = False) -> Calibration:
    """Drive ``plant`` (an arm plant, shaped, m = 1 N*s^2/mm, started at x0) along the press
    profile for ``n`` physics steps and fit ``f = ke*x1 + be*x2`` to the force it applied in
    each step (``last_applied_force``): against the state at the start of the step (MuJoCo's
    force is explicit in it) or, ``end_of_step``, at its end (Drake's SAP force is implicit)."""
    m = plant.mass
    rows = np.zeros((n, 4))  # x1 [mm], x2 [mm/s], f [N], x1'' [mm/s^2] of each physics step
    k = 0
    s = plant.state()
    for i in range(n):
        t = s.t
        xd = x0 * (1 + 0.2 * math.sin(w1 * t) + 0.2 * math.sin(w2 * t))
        vd = x0 * (0.2 * w1 * math.cos(w1 * t) + 0.2 * w2 * math.cos(w2 * t))
        ad = -x0 * (0.2 * w1 ** 2 * math.sin(w1 * t) + 0.2 * w2 ** 2 * math.sin(w2 * t))
        u = s.fc + m * (ad + 400.0 * (xd - s.x1) + 40.0 * (vd - s.x2))
        plant.step(u, timestep)
        f = plant.last_applied_force
        s_next = plant.state()
        fit = s_next if end_of_step else s
        if i * timestep > 0.1 and f > 0.0 and s.x1 > 0.0:  # skip the start transient
            rows[k] = (fit.x1, fit.x2, f, (s_next.x2 - s.x2) / timestep)
            k += 1
        s = s_next
    rows = rows[:k]
    (ke_id, be_id), *_ = np.linalg.lstsq(rows[:, :2], rows[:, 2], rcond=None)
    res = rows[:, 2] - rows[:, :2] @ np.array([ke_id, be_id])
    (_, _, ma), *_ = np.linalg.lstsq(rows[:, [0, 1, 3]], rows[:, 2], rcond=None)
    m_true = plant.natural_mass_kg
    return Calibration(
        robot=robot, ke_target=ke, ke_identified=float(ke_id), ke_error=float(ke_id / ke - 1),
        be_target=be, be_identified=float(be_id), be_error=float(be_id / be - 1) if be else 0.0,
        timestep=timestep, n_samples=k,
        omega_dt=math.sqrt(stiffness_to_si(ke) / m_true) * timestep, natural_mass_kg=m_true,
        residual_rms_n=float(np.sqrt(np.mean(res ** 2))),
        force_range_n=(float(rows[:, 2].min()), float(rows[:, 2].max())),
        pen_rate_range_mm_s=(float(rows[:, 1].min()), float(rows[:, 1].max())),
        accel_term_kg=float(mass_to_si(ma)),
        contact_points=_contact_points(plant))


def _contact_points(plant: Any) -> int:
    """The contact points of the plant's tool set (1 without a tool shape, e.g. Drake's)."""
    shape = getattr(getattr(plant, "world", None), "shape", None)
    return int(shape.n_contacts) if shape is not None else 1
