"""The default plate point and home posture of a robot (:mod:`hyforce_mj.arm.source`), and
the damped least-squares IK the arm plant uses (:func:`solve_ik`)."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin

from hyforce_mj.arm.urdf_tools import TIP

IK_TOL = 1e-8
MIN_SINGULAR = 0.02  #: smallest singular value of the tip Jacobian at a derived home
MAX_GRAVITY_RATIO = 0.5  #: largest |g(q)|/effort limit at a derived home
MIN_PLATE_HEIGHT = 0.1  #: a derived plate point is at least this high above the base [m]


def solve_ik(world: Any, target: pin.SE3, q0: np.ndarray, iters: int = 300,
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


def _ik(pm: pin.Model, pd: pin.Data, fid: int, target: pin.SE3, q0: np.ndarray,
        iters: int = 400) -> tuple[np.ndarray, float]:
    """Damped least squares to ``target`` (as arm.plant.solve_ik), within the limits; steps
    capped at 0.3 rad."""
    q = q0.copy()
    err = math.inf
    lo, hi = pm.lowerPositionLimit, pm.upperPositionLimit
    for _ in range(iters):
        pin.framesForwardKinematics(pm, pd, q)
        e = pin.log6(pd.oMf[fid].actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < 1e-11:
            break
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), e)
        s = float(np.max(np.abs(dq)))
        if s > 0.3:
            dq *= 0.3 / s
        q = np.clip(q + dq, lo, hi)
    return q, err


def _down(pm: pin.Model, pd: pin.Data, fid: int, q: np.ndarray) -> np.ndarray:
    """Tool rotation with z = -world z and x the seed's x projected (as arm.plant.tool_rotation)."""
    pin.framesForwardKinematics(pm, pd, q)
    z = np.array([0.0, 0.0, -1.0])
    x = pd.oMf[fid].rotation[:, 0]
    x = x - z * (x @ z)
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def search_plate(pm: pin.Model, seed: np.ndarray, tip_radius: float = 0.02
                 ) -> tuple[tuple[float, float, float], np.ndarray]:
    """The default plate point [mm] (normal +z) and the home posture there (module docstring).
    Raises ValueError when no candidate is reachable."""
    pd = pm.createData()
    fid = pm.getFrameId(TIP)
    pin.framesForwardKinematics(pm, pd, np.zeros(pm.nq))
    first = pm.joints[1].id
    shoulder = pd.oMi[first].translation.copy()
    reach = sum(float(np.linalg.norm(pd.oMi[i].translation - pd.oMi[pm.parents[i]].translation))
                for i in range(2, pm.njoints)) + float(np.linalg.norm(
                    pd.oMf[fid].translation - pd.oMi[pm.njoints - 1].translation))
    lo, hi = pm.lowerPositionLimit, pm.upperPositionLimit
    span = np.where(np.isfinite(hi - lo), hi - lo, 4 * math.pi)
    effort = np.where(pm.effortLimit > 0, pm.effortLimit, np.inf)
    rot = _down(pm, pd, fid, seed)
    # the plant's IK (arm.plant) from the candidate home must reach the nearby starts
    arm = SimpleNamespace(pin_model=pm, pin_data=pd, tip_frame=fid, q_lower=lo, q_upper=hi)
    rng = np.random.default_rng(0)  # deterministic extra seeds while nothing is reachable
    lo_f, hi_f = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    seeds = [np.clip(seed + rng.uniform(-1.0, 1.0, pm.nq), lo, hi) for _ in range(3)] \
        + [rng.uniform(lo_f, hi_f) for _ in range(3)]
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    heavy = f"holding its weight takes > {MAX_GRAVITY_RATIO:.0%} of an effort limit"
    why: dict[str, int] = {"unreachable": 0, "singular": 0, heavy: 0,
                           "unreachable 20-30 mm around it": 0}
    groups = [[np.round([shoulder[0] + f * reach, y, max(shoulder[2] + g * reach, zmin)], 4)
               for f in (0.45, 0.55, 0.35, 0.65) for g in (-0.1, -0.25, 0.05, 0.15)]
              for zmin in (MIN_PLATE_HEIGHT, -math.inf) for y in (shoulder[1], 0.0)]
    for grp in groups:
        if best is not None:
            break
        for c in grp:
            target = pin.SE3(rot, c + np.array([0, 0, tip_radius]))
            q, err = _ik(pm, pd, fid, target, seed if best is None else best[2])
            tries = seeds if best is None else ()
            for s0 in tries:
                if err <= IK_TOL:
                    break
                q, err = _ik(pm, pd, fid, target, s0)
            if err > IK_TOL:
                why["unreachable"] += 1
                continue
            jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
            grav = np.abs(pin.computeGeneralizedGravity(pm, pd, q)) / effort
            sv = float(np.linalg.svd(jac, compute_uv=False)[-1])
            if sv < MIN_SINGULAR:
                why["singular"] += 1
                continue
            # score: distance to the joint limits times distance to a singularity
            margin = float(np.min(np.minimum(q - lo, hi - q) / span)) * sv
            if best is not None and margin <= best[0]:
                continue
            if float(np.max(grav)) > MAX_GRAVITY_RATIO:
                why[heavy] += 1
                continue
            ok = all(solve_ik(arm, pin.SE3(rot, c + np.array(d)), q)[1] <= IK_TOL
                     for d in ((0, 0, tip_radius + 0.02), (0, 0, tip_radius - 0.005),
                               (0.03, 0, tip_radius), (-0.03, 0, tip_radius),
                               (0, 0.03, tip_radius), (0, -0.03, tip_radius)))
            if ok:
                best = (margin, c, q)
            else:
                why["unreachable 20-30 mm around it"] += 1
    if best is None:
        detail = ", ".join(f"{n} {k}" for k, n in why.items() if n)
        raise ValueError(f"no plate point in front of the robot with the tool down "
                         f"({sum(why.values())} candidates: {detail})")
    _, c, q = best
    return (round(1000 * float(c[0]), 1), round(1000 * float(c[1]), 1),
            round(1000 * float(c[2]), 1)), q
