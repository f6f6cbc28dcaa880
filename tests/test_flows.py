"""Closed-form flows against the matrix exponential; guard location to machine precision."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from hyforce_mj.reduced.crossing import first_crossing
from hyforce_mj.reduced.flows import Flow, LinearGuard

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


# --- one closed form: the hot copies held to it --------------------------------------------
TIMES = (0.0, 1e-7, 0.003, 0.128, 0.7, 2.5, 9.0)


@pytest.mark.parametrize(("a0", "a1", "b0"), CASES)
def test_scalar_copies_equal_the_closed_form(a0: float, a1: float, b0: float) -> None:
    """``at`` inlines ``basis1`` and the state formula (bit for bit); ``basis1`` is the
    scalar twin of ``basis``; ``affine`` is the same map as coefficients."""
    f = Flow(a0, a1, b0)
    x1, x2 = -0.7, 1.3
    phi_v, dphi_v, iphi_v = f.basis(np.array(TIMES))
    for k, t in enumerate(TIMES):
        phi, dphi, iphi = f.basis1(t)
        y1, y2 = f.at(x1, x2, t)
        assert y1 == x1 * (dphi + a1 * phi) + x2 * phi + b0 * iphi
        assert y2 == -a0 * x1 * phi + x2 * dphi + b0 * phi
        for s, v in ((phi, phi_v[k]), (dphi, dphi_v[k]), (iphi, iphi_v[k])):
            assert abs(s - v) <= 1e-14 * max(1.0, abs(v))
        p11, p12, c1, p21, p22, c2 = f.affine(t)
        s1 = 1.0 + abs(p11 * x1) + abs(p12 * x2) + abs(c1)  # the terms' size (cancellation)
        s2 = 1.0 + abs(p21 * x1) + abs(p22 * x2) + abs(c2)
        assert abs(p11 * x1 + p12 * x2 + c1 - y1) <= 4e-16 * s1
        assert abs(p21 * x1 + p22 * x2 + c2 - y2) <= 4e-16 * s2


@pytest.mark.parametrize(("a0", "a1", "b0"), CASES)
@pytest.mark.parametrize("dt", [1e-3, 3.7e-4, 0.02])
def test_grid_basis_equals_state(a0: float, a1: float, b0: float, dt: float) -> None:
    """The factored (and, for oscillatory flows, modal) form the output grid uses is the
    closed form of ``state``."""
    f = Flow(a0, a1, b0)
    basis, mix = f.grid_basis(dt, 128)
    t = np.arange(128) * dt
    for x1, x2 in ((-0.7, 1.3), (0.0, 0.0), (2.0, -5.0)):
        y = x1 * basis @ mix[0:4] + x2 * basis @ mix[4:8] + basis @ mix[8:12]
        r1, r2 = f.state(x1, x2, t)
        scale = 1.0 + np.abs(r1) + np.abs(r2)
        assert np.all(np.abs(y[:, 0] - r1) <= 1e-13 * scale)
        assert np.all(np.abs(y[:, 1] - r2) <= 1e-13 * scale)


def test_grid_rows_in_contact_equal_the_closed_form() -> None:
    """simulate_exact's grid rows (transfer products) in a contact cell, force mode, against
    the closed form sample by sample: x1, x2, the force ke*x1 + be*x2 and u."""
    from hyforce_mj.core.contact import KelvinVoigt
    from hyforce_mj.core.control import ForceLaw, HybridHysteresis, PositionPD
    from hyforce_mj.reduced.events import simulate_exact

    ke, be, kf, fd = 10.0, 0.3, 40.0, 5.0
    c = HybridHysteresis(PositionPD(2.0, 0.5, 1.6), ForceLaw(kf, fd), gamma1=0.6, gamma2=2.0)
    sol = simulate_exact(c, KelvinVoigt(ke, be), 1.0, 0.3, -0.2, 1, 3.0, output_dt=1e-3)
    assert len(sol.jumps) == 0 and sol.contacts == []  # one flow: force mode, in contact
    # force law u = fc + kf (fd - fc): x1'' = kf (fd - ke x1 - be x2)
    f = Flow(kf * ke, kf * be, kf * fd)
    d = sol.data[1:-1]
    y1, y2 = f.state(0.3, -0.2, d[:, 0])
    scale = 1.0 + np.abs(y1) + np.abs(y2)
    assert np.all(np.abs(d[:, 2] - y1) <= 1e-12 * scale)
    assert np.all(np.abs(d[:, 3] - y2) <= 1e-12 * scale)
    fc = ke * d[:, 2] + be * d[:, 3]
    np.testing.assert_allclose(d[:, 4], fc, rtol=0, atol=1e-11)
    np.testing.assert_allclose(d[:, 7], fc + kf * (fd - fc), rtol=0, atol=1e-9)
    assert np.all(d[:, 6] == 1.0)
