"""Closed-form flows against the matrix exponential; guard location to machine precision."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from hyforce_mj.flows import Flow, LinearGuard, first_crossing

CASES = [
    (2.0, 0.5, 3.2),        # under-damped free position loop
    (12.0, 0.8, 3.0),       # under-damped in contact
    (400.4, 12.01, 200.2),  # force loop, nominal
    (1.0, 2.0, 0.0),        # critically damped (repeated eigenvalue)
    (1.0, 2.0 + 1e-9, 1.0), # almost critical
    (0.5, 30.0, -2.0),      # strongly over-damped
    (0.0, 0.5, 1.0),        # a0 = 0
    (0.0, 0.0, 40.0),       # constant acceleration
    (-3.0, 0.1, 0.0),       # unstable saddle
]


@pytest.mark.parametrize(("a0", "a1", "b0"), CASES)
def test_flow_matches_expm(a0: float, a1: float, b0: float) -> None:
    f = Flow(a0, a1, b0)
    M = np.array([[0, 1, 0], [-a0, -a1, b0], [0, 0, 0]], float)
    x0 = np.array([-0.7, 1.3, 1.0])
    ts = np.array([0.0, 1e-6, 0.013, 0.4, 1.7, 5.0])
    y1, y2 = f.state(x0[0], x0[1], ts)
    for k, t in enumerate(ts):
        ref = expm(M * t) @ x0
        scale = np.abs(ref[:2]).max() + 1.0
        assert abs(y1[k] - ref[0]) < 1e-12 * scale
        assert abs(y2[k] - ref[1]) < 1e-12 * scale


def test_overdamped_no_overflow_long_times() -> None:
    f = Flow(0.5, 30.0, 1.0)  # slow pole ~ -0.0167, fast ~ -30
    y1, y2 = f.state(0.0, 0.0, np.array([10.0, 100.0, 2000.0]))
    assert np.all(np.isfinite(y1)) and np.all(np.isfinite(y2))
    assert y1[-1] == pytest.approx(2.0, rel=1e-9)  # equilibrium b0/a0


def test_crossing_is_exact() -> None:
    f = Flow(2.0, 0.5, 2.0 * 1.5843)
    t, i = first_crossing(f, -1.0, 0.0, [LinearGuard(1.0, 0.0, 0.0)], 10.0)
    assert i == 0
    x1, _ = f.at(-1.0, 0.0, t)
    assert abs(x1) < 1e-15


def test_grazing_maximum_is_found() -> None:
    """g peaks just above 0 between grid points; a sign check on the grid alone misses it."""
    f = Flow(4.0, 0.0, 0.0)  # harmonic, w = 2
    # x1(t) = -cos(2t)*A ... choose x1(0) = -1, x2 = 0 -> max of x1 is +1 at t = pi/2
    g = LinearGuard(1.0, 0.0, -(1.0 - 1e-9))  # x1 >= 1 - 1e-9: grazes the peak
    t, i = first_crossing(f, -1.0, 0.0, [g], 3.0)
    assert i == 0 and abs(t - np.pi / 2) < 1e-3


def test_no_event_when_leaving_boundary() -> None:
    f = Flow(0.0, 0.0, -1.0)
    t, i = first_crossing(f, 0.0, -1.0, [LinearGuard(1.0, 0.0, 0.0)], 1.0)
    assert i == -1 and t == 1.0
