"""Pinocchio and MuJoCo load the same URDF: M(q), C(q,v)v + g(q) and the tip Jacobian agree."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hyforce_mj.arm.model import build_world
from hyforce_mj.scenario.arm import ArmConfig


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_dynamics_and_jacobian_parity(robot: str) -> None:
    w = build_world(ArmConfig(robot=robot))
    m, d, pm, pd = w.mj_model, w.mj_data, w.pin_model, w.pin_data
    rng = np.random.default_rng(7)
    lo, hi = np.maximum(w.q_lower, -np.pi), np.minimum(w.q_upper, np.pi)
    mj_m = np.zeros((m.nv, m.nv))
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    worst = {"M": 0.0, "bias": 0.0, "J": 0.0, "pos": 0.0}
    for _ in range(100):
        q = rng.uniform(lo, hi)
        v = rng.normal(scale=1.5, size=m.nv)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, mj_m)
        mujoco.mj_jacBody(m, d, jacp, jacr, w.tip_body)
        p_m = pin.crba(pm, pd, q)
        p_m = np.triu(p_m) + np.triu(p_m, 1).T
        bias = pin.rnea(pm, pd, q, v, np.zeros(m.nv))
        jac = pin.computeFrameJacobian(pm, pd, q, w.tip_frame, pin.LOCAL_WORLD_ALIGNED)
        worst["M"] = max(worst["M"], _rel(mj_m, p_m))
        worst["bias"] = max(worst["bias"], _rel(d.qfrc_bias, bias))
        worst["J"] = max(worst["J"], _rel(np.vstack([jacp, jacr]), jac))
        worst["pos"] = max(worst["pos"], float(np.max(np.abs(
            d.xpos[w.tip_body] - pd.oMf[w.tip_frame].translation))))
    print(robot, worst)
    assert worst["M"] < 1e-10
    assert worst["bias"] < 1e-10
    assert worst["J"] < 1e-10
    assert worst["pos"] < 1e-12


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_tip_geometry_and_single_contact_pair(robot: str) -> None:
    """The only geoms that can collide are the tip sphere and the plate; the tip is massless."""
    w = build_world(ArmConfig(robot=robot))
    m = w.mj_model
    can = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert sorted(can) == sorted([w.tip_geom, w.plate_geom])
    assert m.geom_size[w.tip_geom, 0] == pytest.approx(0.02)
    assert m.body_mass[w.tip_body] == 0.0
    assert m.geom_bodyid[w.tip_geom] == w.tip_body
    # total mass equals the URDF's (fixed fingers included for the Panda)
    assert m.body_mass.sum() == pytest.approx(sum(i.mass for i in w.pin_model.inertias), rel=1e-12)
