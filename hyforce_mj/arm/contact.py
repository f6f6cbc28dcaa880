"""Kelvin-Voigt plate contact in MuJoCo, and its press-test identification.

MuJoCo's soft contact with ``solref = (-k, -b)`` and constant impedance
``solimp = (d, d, 0.001, 0.5, 2)`` has ``R = (1-d)/d * Ahat`` and ``a_ref = (b v + k pen)/d``
(pen > 0 penetration, v its rate), so that ``a_ref / R = (k pen + b v) / ((1-d) Ahat)``.
``Ahat`` is MuJoCo's compile-time contact inverse mass: ``body_invweight0`` (translation) of the
tip body (+ 0 for the world-fixed plate), evaluated at qpos0, *not* the pose's true one. Hence

    solref = -(ke, be) * (1 - d) * Ahat      ->      a_ref / R = ke*pen + be*v   (SI)

for every pose. The force MuJoCo applies is ``f = max(0, (a_ref - a0) / (A + R))`` (a0 the
contact-normal acceleration without contact, A the pose's true inverse mass): the KV law
``f = ke*x1 + be*x2`` up to ``d*(A f + a0)/Ahat``; the shaped OSC cancels ``A f`` (and a0 is tiny),
leaving ~1e-6 relative. MuJoCo is *unilateral*: f = 0 whenever ``ke*x1 + be*x2 < 0`` or x1 < 0
(the paper's bilateral formula only while it is positive). ``hyforce_mj.arm.calibration``
measures all this (press-test identification).

**Friction** (``mu > 0``: condim 3, elliptic cone; rows n, t1, t2 with ``R_t = R/impratio``,
``a_ref,t = -B_t v_t``, no stiffness). MuJoCo's force is ``-D jar`` per row while sticking
(``jar = J qacc - a_ref``, ``D = 1/R``) and, while sliding, on the cone: ``|f_t| = mu f_n``,
``f_t`` along ``-jar_t``, and ``f_n = D_n (mu |jar_t| - jar_n)/(1 + mu_r^2)`` with MuJoCo's
regularised ``mu_r = mu/sqrt(impratio)``. That normal force carries ``mu D_n |jar_t|``
~ ``mu D_n B_t |v_t|``, a sliding-speed term: with the friction rows on the normal's solref
(``B_t = B``, MuJoCo's default for geom contacts) it is ``mu be |v_t|``, 7.5 N at mu = 0.5,
50 mm/s, be = 0.3 N*s/mm, more than fd. So the friction rows get their own damping through the
pair's ``solreffriction = (solref[0], -b_t (1 - d) Ahat)``, i.e. ``D_n B_t = b_t``
(``arm.friction_damping``, default 2e-4 N*s/mm), and a large ``impratio`` (default 1e4):
sliding then starts above ``v_s = mu f_n / (impratio b_t)`` (1.25 mm/s at mu = 0.5, 5 N)
and the normal force departs from Kelvin-Voigt by ``mu b_t (|v_t| - v_s)`` (5 mN at 50 mm/s),
the friction direction from ``-v_t`` by ``|d/((1-d) Ahat) a_t| / (b_t |v_t|)`` (a_t the
tangential acceleration: 1.2 % on a 50 mm circle at 50 mm/s). Below ``v_s`` the contact
sticks viscously (``f_t = -impratio (b_t v_t + d/((1-d) Ahat) a_t)``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hyforce_mj.arm.model import World
from hyforce_mj.units import damping_to_si, stiffness_to_si

CONTACT_IMPEDANCE = 1e-3  #: d of solimp: small, so that R >> A and a0 barely matters


def bodies_inverse_mass(model: mujoco.MjModel, body1: int, body2: int) -> float:
    """MuJoCo's compile-time contact inverse mass Ahat [1/kg] between two bodies: the sum of
    their translational ``body_invweight0`` (0 for the world and bodies welded to it)."""
    return float(model.body_invweight0[body1, 0] + model.body_invweight0[body2, 0])


def contact_inverse_mass(world: World) -> float:
    """MuJoCo's contact inverse-mass estimate Ahat [1/kg] for tip vs plate (world)."""
    m = world.mj_model
    return bodies_inverse_mass(m, world.tip_body, int(m.geom_bodyid[world.plate_geom]))


def kelvin_voigt_solref(ke: float, be: float, ahat: float,
                        d: float = CONTACT_IMPEDANCE) -> tuple[np.ndarray, np.ndarray]:
    """The solref, solimp making MuJoCo's normal contact force ``ke*pen + be*rate``: ke [N/mm],
    be [N*s/mm], ahat [1/kg] (:func:`bodies_inverse_mass`); solref = -(ke, be) (1-d) Ahat (SI),
    solimp = (d, d, 0.001, 0.5, 2) (constant impedance d)."""
    solref = -np.array([stiffness_to_si(ke), damping_to_si(be)]) * (1.0 - d) * ahat
    return solref, np.array([d, d, 0.001, 0.5, 2.0])


def friction_solref(solref: np.ndarray, friction_damping: float, ahat: float,
                    d: float = CONTACT_IMPEDANCE) -> tuple[float, float]:
    """The friction rows' ``solreffriction = (solref[0], -b_t (1-d) Ahat)``, b_t =
    ``friction_damping`` [N*s/mm] (elliptic cone; see the module docstring)."""
    return float(solref[0]), -damping_to_si(friction_damping) * (1.0 - d) * ahat


def set_plate_contact(world: World, ke: float, be: float,
                      friction_damping: float = 2e-4) -> tuple[np.ndarray, np.ndarray]:
    """Make the tip/plate contact Kelvin-Voigt: ke [N/mm], be [N*s/mm]; returns solref, solimp.
    With friction (``world.mu > 0``) the pair gets the same solref/solimp and the friction rows
    ``solreffriction = (solref[0], -b_t (1 - d) Ahat)``, ``b_t = friction_damping`` [N*s/mm]."""
    d = CONTACT_IMPEDANCE
    ahat = contact_inverse_mass(world)
    solref, solimp = kelvin_voigt_solref(ke, be, ahat, d)
    m = world.mj_model
    for g in (world.tip_geom, world.plate_geom):
        m.geom_solref[g] = solref
        m.geom_solimp[g] = solimp
        m.geom_margin[g] = 0.0
        m.geom_gap[g] = 0.0
    if m.npair:
        m.pair_solref[0] = solref
        m.pair_solimp[0] = solimp
        m.pair_solreffriction[0] = friction_solref(solref, friction_damping, ahat, d)
        m.pair_margin[0] = 0.0
        m.pair_gap[0] = 0.0
    return solref, solimp


def set_surface_contact(world: World, ke: float, be: float,
                        friction_damping: float = 2e-4) -> tuple[np.ndarray, np.ndarray]:
    """:func:`set_plate_contact` for the whole contact set: with ``k`` contact points (the flat
    tool pressed flat, ``world.shape.n_contacts``; 1 for a sphere tool) each row gets
    ``ke/k, be/k``, so that the set's total normal force is ``ke*x1 + be*x2``."""
    k = world.shape.n_contacts if world.shape is not None else 1
    return set_plate_contact(world, ke / k, be / k, friction_damping)
