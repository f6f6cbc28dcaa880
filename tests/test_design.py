"""Design procedure against the spec's reference numbers and independent geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hyforce_mj.core.design import DesignRequest, design, lyapunov_matrix, q_matrix
from hyforce_mj.errors import DesignError

NOMINAL = DesignRequest(ke=10.0, be=0.3, fd=5.0)


def test_nominal_numbers_match_spec() -> None:
    d = design(NOMINAL)
    P = np.array(d.P)
    np.testing.assert_allclose(P, [[1.9982, 0.0598], [0.0598, 0.0068]], atol=6e-5)
    assert d.kf_range == pytest.approx((37.64, 42.43), abs=5e-3)
    assert d.kf == pytest.approx(40.04, abs=5e-3)
    assert d.gamma1_range[1] == pytest.approx(0.7087, abs=5e-5)
    assert d.x1d_min == pytest.approx(0.7921, abs=5e-5)
    assert d.x1d == pytest.approx(1.5843, abs=5e-5)
    assert d.gamma2_range == pytest.approx((1.3202, 2.6404), abs=5e-5)
    assert d.v_max == pytest.approx(4.4007, abs=5e-5)
    assert d.r_max == pytest.approx(0.368, abs=5e-4)
    # paper's printed (rounded) values
    assert round(d.gamma1_range[1], 2) == 0.71
    assert round(d.x1d_min, 2) == 0.79 and round(d.x1d, 2) == 1.58
    assert round(d.gamma2_range[1], 2) == 2.64 and round(d.v_max, 1) == 4.4


TABLE_I = [  # ke, x1d, v*, kf (paper; kf at ke=10 is the text's 40, the table misprints 16)
    (1, 14.5581, 16.1757, 430), (5, 4.1208, 9.8115, 80), (10, 1.5843, 4.4007, 40),
    (20, 0.4530, 1.3727, 20), (50, 0.0736, 0.2360, 8), (100, 0.0182, 0.0596, 4),
    (200, 0.0045, 0.0149, 2), (500, 0.0007, 0.0024, 0.8),
]


@pytest.mark.parametrize(("ke", "x1d", "vstar", "kf"), TABLE_I)
def test_table_one_columns(ke: float, x1d: float, vstar: float, kf: float) -> None:
    d = design(DesignRequest(ke=ke, be=0.3, fd=5.0))
    assert round(d.x1d, 4) == pytest.approx(x1d, abs=1e-12)
    assert round(d.v_max, 4) == pytest.approx(vstar, abs=1e-12)
    assert d.kf == pytest.approx(kf, rel=0.01)


def test_p_eigenvectors_and_q_sign() -> None:
    ke, be = 10.0, 0.3
    P = lyapunov_matrix(ke, be, 2.0, 0.005)
    n = np.array([ke, be])
    np.testing.assert_allclose(P @ n, 2.0 * n, rtol=1e-12)
    t = np.array([1 / ke, -1 / be])
    np.testing.assert_allclose(P @ t, 0.005 * t, rtol=1e-9)
    lo, hi = design(NOMINAL).kf_range
    # Q_f > 0 exactly inside (lo, hi): independent check by eigenvalues
    for kf in np.linspace(lo, hi, 9)[1:-1]:
        assert np.linalg.eigvalsh(q_matrix(P, ke, be, kf)).min() > 0
    for kf in (lo * 0.99, hi * 1.01, 1.0, 100.0):
        assert np.linalg.eigvalsh(q_matrix(P, ke, be, kf)).min() < 0
    for kf in (lo, hi):
        assert abs(np.linalg.eigvalsh(q_matrix(P, ke, be, kf)).min()) < 1e-9


def _ellipse(P: np.ndarray, center: np.ndarray, r: float, n: int = 200_001) -> np.ndarray:
    """Points of {z : (z-c)^T P (z-c) = r} by the Cholesky parametrisation."""
    L = np.linalg.cholesky(P)
    th = np.linspace(0, 2 * math.pi, n)
    w = np.vstack([np.cos(th), np.sin(th)]) * math.sqrt(r)
    return (np.linalg.solve(L.T, w)).T + center


@pytest.mark.parametrize("ke", [1.0, 10.0, 50.0, 500.0])
def test_level_set_geometry(ke: float) -> None:
    """r_max touches x1 = 0 at (0, v*); min fc on it is gamma1_max (independent sampling)."""
    d = design(DesignRequest(ke=ke, be=0.3, fd=5.0))
    P = np.array(d.P)
    pts = _ellipse(P, np.array([d.x1F, 0.0]), d.r_max)
    i = np.argmin(pts[:, 0])
    assert pts[i, 0] == pytest.approx(0.0, abs=1e-8 * d.x1F + 1e-12)
    assert pts[i, 1] == pytest.approx(d.v_max, rel=1e-3)
    fc = ke * pts[:, 0] + 0.3 * pts[:, 1]
    assert fc.min() == pytest.approx(d.gamma1_range[1], rel=1e-6, abs=1e-9)
    assert d.gamma2_range[0] == pytest.approx(0.3 * d.v_max, rel=1e-12)


def test_mass_scaling_invariance() -> None:
    """A plant of mass m designed with ke/m, be/m, fd/m: same closed loop per unit mass."""
    m = 3.0
    d1 = design(DesignRequest(ke=10.0 / m, be=0.3 / m, fd=5.0 / m))
    dm = design(DesignRequest(ke=10.0, be=0.3, fd=5.0, mass=m))
    assert dm.kf == pytest.approx(d1.kf, rel=1e-12)
    assert dm.x1d == pytest.approx(d1.x1d, rel=1e-12)
    assert dm.gamma2 == pytest.approx(m * d1.gamma2, rel=1e-12)
    assert dm.v_max == pytest.approx(d1.v_max, rel=1e-12)


@pytest.mark.parametrize(
    ("req", "field"),
    [
        (DesignRequest(ke=-1.0, be=0.3, fd=5.0), "ke"),
        (DesignRequest(ke=10.0, be=0.0, fd=5.0), "be"),
        (DesignRequest(ke=10.0, be=0.3, fd=math.nan), "fd"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, p1=0.001, p2=0.005), "p1"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, p1=2.0, p2=1.0), "p1"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, kf=100.0), "kf"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, x1d=0.5), "x1d"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, gamma1=0.8), "gamma1"),
        (DesignRequest(ke=10.0, be=0.3, fd=5.0, gamma2=3.0), "gamma2"),
    ],
)
def test_infeasible_requests_name_the_condition(req: DesignRequest, field: str) -> None:
    with pytest.raises(DesignError) as e:
        design(req)
    assert e.value.field == field
    assert "\n" not in str(e.value)


def test_design_depends_on_p1_over_p2_only() -> None:
    """V_F = z'Pz and any multiple define the same level sets: scaling p1, p2 by 1e200 or
    1e-200 (where the unnormalised algebra overflows or underflows) gives the same gains,
    thresholds and set-point, and P_f, r_max scaled by the same factor."""
    from dataclasses import replace

    ref = design(NOMINAL)
    for s in (1e200, 1e-200):
        d = design(replace(NOMINAL, p1=NOMINAL.p1 * s, p2=NOMINAL.p2 * s))
        for k in ("kf", "v_max", "x1d", "gamma1", "gamma2", "x1d_min"):
            assert getattr(d, k) == pytest.approx(getattr(ref, k), rel=1e-12), k
        assert d.kf_range == pytest.approx(ref.kf_range, rel=1e-12)
        assert d.r_max == pytest.approx(ref.r_max * s, rel=1e-12)
        assert np.allclose(np.array(d.P), np.array(ref.P) * s, rtol=1e-12, atol=0)


@pytest.mark.parametrize("p1", [4.428863725445151e155, 4.473291652359841e155, 8.1e170, 1e13])
def test_numerically_singular_p_is_refused_naming_p1(p1: float) -> None:
    """(Hypothesis found these: overflow, a domain error, a singular solve.)"""
    from dataclasses import replace

    with pytest.raises(DesignError, match="p1/p2 .* exceeds 1e\\+12") as e:
        design(replace(NOMINAL, p1=p1))
    assert e.value.field == "p1"


@pytest.mark.parametrize("field,value", [("ke", 1e200), ("ke", 1e-200), ("fd", 1e200),
                                         ("mass", 1e-300), ("kp", 5e-324)])
def test_overflowing_request_is_refused_not_garbage(field: str, value: float) -> None:
    from dataclasses import replace

    with pytest.raises(DesignError, match="not computable in double precision") as e:
        design(replace(NOMINAL, **{field: value}))
    assert e.value.field == "design"
