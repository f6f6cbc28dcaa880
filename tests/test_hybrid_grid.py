"""The output grid of ``simulate_exact`` (blocked transfer evaluation) against the closed
form evaluated sample by sample and against the matrix exponential."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from hyforce_mj.core.contact import KelvinVoigt
from hyforce_mj.core.control import ForceLaw, HybridHysteresis, PositionPD
from hyforce_mj.reduced.events import simulate_exact


@pytest.mark.parametrize(("kp", "kd", "duration", "dt"), [
    (2.0, 0.5, 12.0, 1e-3),     # oscillatory free flight, 12000 samples (vectorised starts)
    (0.5, 30.0, 3.0, 1e-3),     # strongly over-damped
    (1.0, 2.0, 0.3, 1e-3),      # critically damped, few blocks
    (2.0, 0.5, 0.02, 3.7e-4),   # a short segment, odd output step
])
def test_grid_rows_match_expm(kp: float, kd: float, duration: float, dt: float) -> None:
    x1d = -50.0  # stays out of contact: a single flow, position mode
    c = HybridHysteresis(PositionPD(kp, kd, x1d), ForceLaw(40.0, 5.0), gamma1=0.6, gamma2=2.0)
    sol = simulate_exact(c, KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.3, 0, duration, output_dt=dt)
    d = sol.data
    grid = d[1:-1]
    k = np.rint(grid[:, 0] / dt)
    assert np.array_equal(grid[:, 0], k * dt)  # times are exactly k*dt
    assert np.all(np.diff(k) == 1) and k[0] == 1 and k[-1] * dt < duration
    a = np.array([[0.0, 1.0, 0.0], [-kp, -kd, kp * x1d], [0.0, 0.0, 0.0]])
    z0 = np.array([-1.0, 0.3, 1.0])
    for row in grid[:: max(1, len(grid) // 200)]:
        z = expm(a * row[0]) @ z0
        scale = 1.0 + abs(z[0]) + abs(z[1])
        assert abs(row[2] - z[0]) < 1e-12 * scale and abs(row[3] - z[1]) < 1e-12 * scale
        u = -kp * (row[2] - x1d) - kd * row[3]
        assert abs(row[7] - u) < 1e-12 * (1.0 + abs(kp * x1d) + abs(u))
        assert row[1] == 0.0 and row[6] == 0.0 and row[4] == 0.0 and row[5] == 0.0
