"""Kelvin-Voigt contact for any MuJoCo model (``hyforce solref``, ``hy.solref_for``).

The conversion is :func:`hyforce_mj.arm.contact.kelvin_voigt_solref` (the plate's own):
``solref = -(ke, be) (1-d) Ahat`` (SI), ``solimp = (d, d, 0.001, 0.5, 2)``, with ``Ahat`` the
compile-time contact inverse mass of the two geoms' bodies (``body_invweight0``). The force law
holds per contact point: a pair that touches at n points (a box on a plane: 4) gets ``ke/n``,
``be/n`` per point, so that the whole contact is ``f = ke*x + be*xdot`` [N, mm, mm/s] while its
points press alike. It is verified by a press test on the user's model: gravity off, an external
force along the contact normal on a movable body, modulated by two sines; every step's normal
forces (``mj_contactForce``) are fitted by least squares to penetration and its rate.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hyforce_mj.arm.contact import (
    CONTACT_IMPEDANCE,
    bodies_inverse_mass,
    friction_solref,
    kelvin_voigt_solref,
)
from hyforce_mj.errors import InputError, suggest
from hyforce_mj.scenario.arm import ArmConfig
from hyforce_mj.units import damping_to_si, stiffness_to_si

TIMESTEPS_PER_TIME_CONSTANT = 2.0  #: MuJoCo's rule: a contact's time constant >= 2 timesteps
FRICTION_DAMPING = ArmConfig().friction_damping  #: b_t of the friction rows [N*s/mm]
MAX_STEPS = 400_000  #: press-test steps at most (the duration is shortened to fit)


@dataclass(frozen=True, slots=True)
class SolrefResult:
    """The pair's solref/solimp for ``f = ke*x + be*xdot`` and their press-test check."""

    geom1: str
    geom2: str
    ke: float  #: target N/mm (whole contact)
    be: float  #: target N*s/mm
    solref: tuple[float, float]  #: per contact point (SI, negative: direct stiffness, damping)
    solimp: tuple[float, float, float, float, float]
    #: the friction rows' (solref[0], -b_t (1-d) Ahat), b_t = ArmConfig().friction_damping
    solreffriction: tuple[float, float]
    condim: int  #: the pair's: the larger of the geoms' (MuJoCo's rule without a pair)
    friction: tuple[float, float, float, float, float]  #: the pair's: the geoms' larger ones
    elliptic: bool  #: the snippet sets <option cone="elliptic"> (condim > 1, pyramidal model)
    timestep: float  #: s
    timestep_given: bool  #: the timestep differs from the model's (the snippet sets <option>)
    Ahat: float  #: compile-time contact inverse mass [1/kg]
    contact_mass_kg: float  #: 1/Ahat
    contact_points: int  #: points the pair touches at while pressed (ke, be split among them)
    time_constant_s: float  #: min(1/sqrt(k'), 2/b'), k' = ke (1-d) Ahat, b' = be (1-d) Ahat
    ke_identified: float
    be_identified: float
    ke_error: float  #: relative
    be_error: float
    samples: int  #: contact rows fitted
    residual_rms_n: float  #: RMS of the per-point fit's residual [N]

    def snippet(self) -> str:
        """The MJCF to paste (a ``<pair>`` in ``<contact>``, the ``<option>`` if needed)."""
        f = " ".join(f"{v:.9g}" for v in self.solref)
        i = " ".join(f"{v:g}" for v in self.solimp)
        opt = (f' timestep="{self.timestep:g}"' if self.timestep_given else "") + (
            ' cone="elliptic"' if self.elliptic else "")
        lines = [f"<option{opt}/>"] if opt else []
        fr = (f' friction="{" ".join(f"{v:g}" for v in self.friction)}" solreffriction="'
              f'{" ".join(f"{v:.9g}" for v in self.solreffriction)}"' if self.condim > 1 else "")
        lines += ["<contact>",
                  f'  <pair geom1="{self.geom1}" geom2="{self.geom2}" condim="{self.condim}" '
                  f'solref="{f}" solimp="{i}"{fr} margin="0" gap="0"/>',
                  "</contact>"]
        return "\n".join(lines)

    def explanation(self) -> list[str]:
        """What the numbers depend on, a few lines."""
        pts = (f" per contact point ({self.contact_points} points: ke, be split evenly)"
               if self.contact_points > 1 else "")
        return [
            f"solref = -(ke, be) * (1 - d) * Ahat{pts}, solimp = (d, d, 0.001, 0.5, 2), "
            f"d = {self.solimp[0]:g};",
            f"Ahat = {self.Ahat:.6g} 1/kg is MuJoCo's compile-time contact inverse mass "
            "(body_invweight0 of both bodies at qpos0): change a mass or an inertia and "
            "recompute;",
            f"the timestep {self.timestep:g} s must stay <= time constant / 2 = "
            f"{self.time_constant_s / 2:.3g} s;",
            *(["friction: the elliptic cone and the friction rows' own small damping "
               "(solreffriction) keep their damping out of the normal force; raise <option "
               "impratio> for firmer sticking;"] if self.condim > 1 else []),
            "put them on a <pair> (as above): solref on the geoms themselves is mixed by "
            "solmix and replaced by <option o_solref> when override is enabled "
            "(a pair's values are its own; checked on MuJoCo 4.0.1).",
        ]


def _load(model: Any) -> tuple[mujoco.MjModel, mujoco.MjSpec | None]:
    """The compiled model and its spec (None for a given MjModel)."""
    if isinstance(model, mujoco.MjModel):
        return copy.deepcopy(model), None
    path = os.fspath(model)
    if not os.path.isfile(path):
        raise InputError("solref.model", f"{path}: no such file")
    try:
        spec = mujoco.MjSpec.from_file(path)
        return spec.compile(), spec
    except ValueError as e:
        raise InputError("solref.model", f"{path}: MuJoCo cannot load it: {e}") from None


def _geom(m: mujoco.MjModel, name: str, field: str) -> int:
    names = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name]
    if name not in names:
        raise InputError(field, f"unknown geom {name!r}" + suggest(name, names, "geoms"))
    return int(m.geom(name).id)


def time_constant(ke: float, be: float, ahat: float) -> float:
    """The contact's time constant [s]: ``min(1/sqrt(k'), 2/b')`` with ``k' = ke (1-d) Ahat``,
    ``b' = be (1-d) Ahat`` (MuJoCo's positive solref (timeconst, dampratio) has
    ``k' = 1/(timeconst dampratio)^2``, ``b' = 2/timeconst``); ke [N/mm], be [N*s/mm]."""
    k = stiffness_to_si(ke) * (1 - CONTACT_IMPEDANCE) * ahat
    b = damping_to_si(be) * (1 - CONTACT_IMPEDANCE) * ahat
    return min(1 / math.sqrt(k), 2 / b if b > 0 else math.inf)


def _check_timestep(ke: float, be: float, ahat: float, dt: float) -> float:
    """The time constant; refused (``solref.timestep``) when below 2 timesteps, with the limits."""
    tau = time_constant(ke, be, ahat)
    if tau >= TIMESTEPS_PER_TIME_CONSTANT * dt:
        return tau
    n = TIMESTEPS_PER_TIME_CONSTANT
    ke_max = 1 / ((n * dt) ** 2 * (1 - CONTACT_IMPEDANCE) * ahat) / 1e3
    be_max = 2 / (n * dt * (1 - CONTACT_IMPEDANCE) * ahat) / 1e3
    mass = max(ke * 1e3 * (n * dt) ** 2, be * 1e3 * n * dt / 2) * (1 - CONTACT_IMPEDANCE)
    raise InputError("solref.timestep",
                     f"timestep {dt:g} s is too coarse for ke {ke:g} N/mm, be {be:g} N*s/mm on a "
                     f"contact mass 1/Ahat = {1 / ahat:.4g} kg: the contact's time constant "
                     f"{tau:.3g} s needs timestep <= {tau / n:.3g} s (or ke <= {ke_max:.4g} N/mm "
                     f"and be <= {be_max:.4g} N*s/mm, or a contact mass >= {mass:.4g} kg)")


def _pair_index(m: mujoco.MjModel, g1: int, g2: int) -> int | None:
    for p in range(m.npair):
        if {int(m.pair_geom1[p]), int(m.pair_geom2[p])} == {g1, g2}:
            return p
    return None


def _pair_contact(m: mujoco.MjModel, g1: int, g2: int) -> tuple[int, np.ndarray]:
    """The pair's condim and 5 frictions: the model's pair, else MuJoCo's rule for the geoms
    (the larger condim, the larger friction of each kind)."""
    p = _pair_index(m, g1, g2)
    if p is not None:
        return int(m.pair_dim[p]), np.array(m.pair_friction[p])
    f = np.maximum(m.geom_friction[g1], m.geom_friction[g2])
    return max(int(m.geom_condim[g1]), int(m.geom_condim[g2])), f[[0, 0, 1, 2, 2]]


def _test_model(m0: mujoco.MjModel, spec: mujoco.MjSpec | None, g1: int, g2: int,
                names: tuple[str, str], values: dict[str, Any], dt: float,
                elliptic: bool) -> mujoco.MjModel:
    """The model with the pair's values (solref, solimp, solreffriction, condim, friction; a
    pair added through the spec if there is none), ``dt``, gravity off."""
    m = m0
    p = _pair_index(m0, g1, g2)
    if p is None and spec is not None:
        spec.add_pair(geomname1=names[0], geomname2=names[1], margin=0.0, gap=0.0, **values)
        m = spec.compile()
        p = _pair_index(m, g1, g2)
    if p is not None:
        m.pair_solref[p] = values["solref"]
        m.pair_solimp[p] = values["solimp"]
        m.pair_solreffriction[p] = values["solreffriction"]
        m.pair_margin[p] = 0.0
        m.pair_gap[p] = 0.0
    else:  # a compiled model without a pair: both geoms carry the same values
        for g in (g1, g2):
            m.geom_solref[g] = values["solref"]
            m.geom_solimp[g] = values["solimp"]
            m.geom_margin[g] = 0.0
            m.geom_gap[g] = 0.0
    m.opt.timestep = dt
    m.opt.gravity[:] = 0.0
    if elliptic:
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    return m


def _normal(m: mujoco.MjModel, d: mujoco.MjData, g1: int, g2: int) -> np.ndarray:
    """The unit direction from geom1 to geom2: a contact's normal, else the nearest points'
    segment (``mj_geomDistance``), else the geoms' centres."""
    for c in range(d.ncon):
        con = d.contact[c]
        if {int(con.geom[0]), int(con.geom[1])} == {g1, g2}:
            return np.array(con.frame[:3]) * (1.0 if int(con.geom[0]) == g1 else -1.0)
    fromto = np.zeros(6)
    dist = mujoco.mj_geomDistance(m, d, g1, g2, 1.0, fromto)
    n = fromto[3:] - fromto[:3]  # from geom1 to geom2 when apart, reversed when penetrating
    if np.linalg.norm(n) == 0.0 or dist >= 1.0:
        n, dist = d.geom_xpos[g2] - d.geom_xpos[g1], 1.0
    nn = float(np.linalg.norm(n))
    if nn == 0.0:
        raise InputError("solref.geom1", "no contact normal between the geoms (coincident?)")
    return n / nn if dist >= 0 else -n / nn


def _press(m: mujoco.MjModel, g1: int, g2: int, ke: float, be: float,
           ahat: float) -> tuple[np.ndarray, int]:
    """Rows (pen [mm], rate [mm/s], f [N]) of every contact point of every step, and the
    most frequent number of contact points while pressed. The push on geom1's body (geom2's if
    geom1's is fixed) is ``f0 (1 + 0.3 sin(w1 t) + 0.3 sin(w2 t))`` along the normal, f0 =
    0.2 mm * ke, w2 half the slower of sqrt(ke Ahat) and ke/be, w1 = w2/3.7; rows start two
    periods of w2 after the first touch (the impact) and need f > 0 and pen > 0 (unilateral)."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
    n = _normal(m, d, g1, g2)
    push, sign = (b1, 1.0) if m.body_invweight0[b1, 0] > 0 else (b2, -1.0)
    dt = m.opt.timestep
    f0 = ke * 0.2  # N: 0.2 mm mean penetration
    w2 = 0.5 * min(math.sqrt(stiffness_to_si(ke) * ahat), ke / be if be > 0 else math.inf)
    w1 = w2 / 3.7
    settle = 2 * 2 * math.pi / w2  # s after the first touch not fitted (the impact)
    steps = min(MAX_STEPS, round((0.05 + settle + 3 * 2 * math.pi / w1) / dt))
    touched = math.inf
    rows: list[tuple[float, float, float]] = []
    counts: list[int] = []
    out = np.zeros(6)
    jac1, jac2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i in range(steps):
        t = i * dt
        d.xfrc_applied[push, :3] = sign * f0 * (1 + 0.3 * math.sin(w1 * t)
                                               + 0.3 * math.sin(w2 * t)) * n
        qvel = d.qvel.copy()  # the step's start: its contacts and forces are computed there
        mujoco.mj_step(m, d)  # (mj_step keeps them; qpos, qvel move to the step's end)
        c_n = 0
        for c in range(d.ncon):
            con = d.contact[c]
            if {int(con.geom[0]), int(con.geom[1])} != {g1, g2} or con.exclude:
                continue
            mujoco.mj_contactForce(m, d, c, out)
            normal = con.frame[:3]
            ba, bb = int(m.geom_bodyid[con.geom[0]]), int(m.geom_bodyid[con.geom[1]])
            mujoco.mj_jac(m, d, jac1, None, con.pos, ba)
            mujoco.mj_jac(m, d, jac2, None, con.pos, bb)
            rate = float(normal @ ((jac1 - jac2) @ qvel))  # geom[0] moving along n: deeper
            pen = -float(con.dist)
            c_n += 1
            touched = min(touched, t)
            if out[0] > 0 and pen > 0 and t >= touched + settle:
                rows.append((pen * 1e3, rate * 1e3, float(out[0])))
        if c_n:
            counts.append(c_n)
    if not rows:
        raise InputError("solref.geom1", "the press test found no contact between the geoms "
                                         "(is one of them free to move toward the other?)")
    return np.array(rows), int(np.bincount(counts).argmax())


def solref_for(model: Any, geom1: str, geom2: str, ke: float, be: float,
               timestep: float | None = None) -> SolrefResult:
    """solref/solimp giving the geoms' normal contact force ``f = ke*x + be*xdot`` (ke [N/mm],
    be [N*s/mm], x the penetration [mm]) on ``model`` (a path to an MJCF/URDF or an MjModel),
    verified by a press test on that model; ``timestep`` [s] default the model's."""
    if not ke > 0:
        raise InputError("solref.ke", f"must be > 0 N/mm, got {ke:g}")
    if not be >= 0:
        raise InputError("solref.be", f"must be >= 0 N*s/mm, got {be:g}")
    m0, spec = _load(model)
    g1, g2 = _geom(m0, geom1, "solref.geom1"), _geom(m0, geom2, "solref.geom2")
    b1, b2 = int(m0.geom_bodyid[g1]), int(m0.geom_bodyid[g2])
    if b1 == b2:
        raise InputError("solref.geom2", f"geoms {geom1!r} and {geom2!r} are on the same body")
    ahat = bodies_inverse_mass(m0, b1, b2)
    if ahat <= 0:
        raise InputError("solref.geom1", f"geoms {geom1!r} and {geom2!r} are both fixed to the "
                                         "world (body_invweight0 = 0): nothing can press")
    dt = float(m0.opt.timestep) if timestep is None else float(timestep)
    if not dt > 0:
        raise InputError("solref.timestep", f"must be > 0 s, got {dt:g}")
    _check_timestep(ke, be, ahat, dt)
    d0 = mujoco.MjData(m0)
    mujoco.mj_forward(m0, d0)
    points = max(1, sum({int(c.geom[0]), int(c.geom[1])} == {g1, g2} for c in d0.contact))
    condim, friction = _pair_contact(m0, g1, g2)
    elliptic = condim > 1 and m0.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    for _ in range(3):  # the number of points the pair touches at sets the per-point law
        solref, solimp = kelvin_voigt_solref(ke / points, be / points, ahat)
        solreffriction = friction_solref(solref, FRICTION_DAMPING / points, ahat)
        values = {"solref": solref, "solimp": solimp, "condim": condim, "friction": friction,
                  "solreffriction": solreffriction}
        m = _test_model(copy.deepcopy(m0), spec.copy() if spec is not None else None,
                        g1, g2, (geom1, geom2), values, dt, elliptic)
        rows, seen = _press(m, g1, g2, ke / points, be / points, ahat)
        if seen == points:
            break
        points = seen
    (k_pt, b_pt), *_ = np.linalg.lstsq(rows[:, :2], rows[:, 2], rcond=None)
    res = rows[:, 2] - rows[:, :2] @ np.array([k_pt, b_pt])
    ke_id, be_id = float(k_pt) * points, float(b_pt) * points
    return SolrefResult(
        geom1=geom1, geom2=geom2, ke=ke, be=be,
        solref=(float(solref[0]), float(solref[1])),
        solimp=tuple(float(v) for v in solimp),  # type: ignore[arg-type]
        solreffriction=solreffriction, condim=condim,
        friction=tuple(float(v) for v in friction), elliptic=elliptic,  # type: ignore[arg-type]
        timestep=dt, timestep_given=timestep is not None and dt != float(m0.opt.timestep),
        Ahat=ahat, contact_mass_kg=1 / ahat, contact_points=points,
        time_constant_s=time_constant(ke, be, ahat),
        ke_identified=ke_id, be_identified=be_id, ke_error=ke_id / ke - 1,
        be_error=be_id / be - 1 if be > 0 else be_id, samples=len(rows),
        residual_rms_n=float(np.sqrt(np.mean(res ** 2))))
