"""Shaped-inertia arm vs the reduced model m x'' = u - fc, same PD law at the same ZOH period.

Reference: exact piecewise-affine flow of the reduced plant (scipy.linalg.expm of the augmented
system [x1, x2, u], u' = 0), unilateral KV fc = max(0, ke x1 + be x2) for x1 >= 0 (as MuJoCo),
switching located by scipy.optimize.brentq on g = min(x1, ke x1 + be x2).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.scenario.arm import ArmConfig, tilted_normal

KP, KD, X1D, FD, BE, M = 2.0, 0.5, 1.58, 5.0, 0.3, 1.0
T_CTRL, DURATION, X0 = 1e-3, 2.5, -1.0


def pd_law(x1: float, x2: float) -> float:
    return -KP * (x1 - X1D) - KD * x2


def reference(ke: float, n_ctrl: int, sub: int = 10) -> tuple[np.ndarray, list[float]]:
    """Reduced closed loop sampled at the control instants: rows (x1, x2, fc); event times."""
    mats = {True: np.array([[0, 1, 0], [-ke / M, -BE / M, 1 / M], [0, 0, 0]], float),
            False: np.array([[0, 1, 0], [0, 0, 1 / M], [0, 0, 0]], float)}
    h = T_CTRL / sub
    phi = {c: expm(a * h) for c, a in mats.items()}

    def g(z: np.ndarray) -> float:
        return min(z[0], ke * z[0] + BE * z[1])

    def fc(z: np.ndarray) -> float:
        return ke * z[0] + BE * z[1] if g(z) >= 0 else 0.0

    z = np.array([X0, 0.0, 0.0])
    out, events, t = np.zeros((n_ctrl + 1, 3)), [], 0.0
    for k in range(n_ctrl + 1):
        out[k] = (z[0], z[1], fc(z))
        if k == n_ctrl:
            break
        z[2] = pd_law(z[0], z[1])
        for _ in range(sub):
            c = g(z) >= 0
            zn = phi[c] @ z
            if (g(zn) >= 0) != c:  # mode change inside this sub-step: locate it exactly
                tau = brentq(lambda s, z=z, c=c: g(expm(mats[c] * s) @ z), 0.0, h, xtol=1e-15)
                zc = expm(mats[c] * tau) @ z
                events.append(t + tau)
                zn = expm(mats[not c] * (h - tau)) @ zc
            z, t = zn, t + h
    return out, events


def arm_run(config: ArmConfig, ke: float, n_ctrl: int) -> tuple[np.ndarray, ArmPlant]:
    plant = ArmPlant(config, ke, BE, mass=M, x1=X0, x2=0.0)
    out = np.zeros((n_ctrl + 1, 3))
    for k in range(n_ctrl + 1):
        s = plant.state()
        out[k] = (s.x1, s.x2, s.fc)
        if k < n_ctrl:
            plant.step(pd_law(s.x1, s.x2), T_CTRL)
    return out, plant


CASES = [("flat", "panda", 0.0), ("tilt30", "panda", 30.0), ("ur5", "ur5", 0.0)]


@pytest.mark.slow
@pytest.mark.parametrize("ke", [5.0, 10.0, 25.0, 50.0])
@pytest.mark.parametrize("name,robot,tilt", CASES)
def test_arm_tracks_reduced_model(name: str, robot: str, tilt: float, ke: float) -> None:
    n = round(DURATION / T_CTRL)
    cfg = ArmConfig(robot=robot, plate_normal=tilted_normal(tilt, 0.0), timestep=5e-4,
                    control_period=T_CTRL)
    ref, events = reference(ke, n)
    t0 = time.perf_counter()
    arm, plant = arm_run(cfg, ke, n)
    wall = time.perf_counter() - t0
    t = np.arange(n + 1) * T_CTRL
    dx1 = np.max(np.abs(arm[:, 0] - ref[:, 0]))
    mask = np.ones(n + 1, bool)
    for te in events:
        mask &= np.abs(t - te) > 5e-3
    df = np.max(np.abs(arm[mask, 2] - ref[mask, 2]))
    met = plant.metrics()
    print(f"\n{name} ke={ke}: max|dx1|={dx1:.2e} mm (tol {0.01 * FD / ke:.1e}), "
          f"max|dfc|={df:.2e} N, events={len(events)}, drift={met['max_tangential_drift_mm']:.1e}"
          f" mm, rot={met['max_orientation_drift_rad']:.1e}, sat={met['saturated_steps']}, "
          f"rtf={DURATION / wall:.1f}")
    assert len(events) >= 1  # the tip did hit the plate
    assert ref[:, 2].max() > 1.0
    assert dx1 <= 0.01 * FD / ke
    assert df <= 0.02 * FD
    assert met["saturated_steps"] == 0
    assert met["max_tangential_drift_mm"] < 1e-3
    assert met["max_force_prediction_error_n"] < 1e-9


def euler_reference(ke: float, n_ctrl: int, h: float) -> np.ndarray:
    """The reduced loop under MuJoCo's semi-implicit Euler at step h (force from step start)."""
    sub = round(T_CTRL / h)
    x1, x2 = X0, 0.0
    out = np.zeros((n_ctrl + 1, 2))
    for k in range(n_ctrl + 1):
        out[k] = (x1, x2)
        u = pd_law(x1, x2)
        for _ in range(sub):
            f = max(0.0, ke * x1 + BE * x2) if x1 > 0 else 0.0
            x2 += h * (u - f) / M
            x1 += h * x2
    return out


@pytest.mark.parametrize("timestep", [5e-4, 2.5e-4])
def test_remaining_error_is_the_integrator(timestep: float) -> None:
    """The arm equals the Euler-discretised reduced model to ~1e-6 mm; vs the exact flow the
    error is O(timestep) (MuJoCo's semi-implicit Euler leads by ~timestep*x2/2)."""
    ke, n = 50.0, round(1.5 / T_CTRL)
    cfg = ArmConfig(timestep=timestep, control_period=T_CTRL)
    arm, _ = arm_run(cfg, ke, n)
    eul = euler_reference(ke, n, timestep)
    exact, _ = reference(ke, n)
    d_euler = np.max(np.abs(arm[:, 0] - eul[:, 0]))
    d_exact = np.max(np.abs(arm[:, 0] - exact[:, 0]))
    print(f"\ndt={timestep}: max|arm - euler| = {d_euler:.2e} mm, max|arm - exact| = {d_exact:.2e}")
    assert d_euler < 2e-5
    assert d_exact < 2e3 * timestep * 1e-3  # ~1.6 mm/s * dt, O(dt)
