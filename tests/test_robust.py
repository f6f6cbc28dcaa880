"""Robust design over a (ke, be) box, checked plant by plant with the single-plant design code.

The independent reference is design.py itself: at every grid point the plant's own P_f is
built by ``lyapunov_matrix`` (its ratio p1/p2 found by a root find on design.py's Q_f interval,
not by robust.py's formula), Q_f > 0 is checked by the eigenvalues of ``q_matrix``, and
``design()`` must accept the robust kf, x1d, gamma1, gamma2 for that plant (it refuses, naming
the condition, whenever one of the paper's conditions fails).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from hyforce_mj.core.design import (
    DesignRequest,
    design,
    kf_interval,
    level_set,
    lyapunov_matrix,
    q_matrix,
)
from hyforce_mj.core.robust import RobustDesign, describe, robust_design
from hyforce_mj.core.robust import conditions as rb
from hyforce_mj.errors import DesignError

BOX = ((5.0, 20.0), (0.2, 0.4))  #: the issue's box [N/mm] x [N*s/mm]


# ----------------------------------------------------------------------------- the checker
def plant_eps(rd: RobustDesign, ke: float, be: float) -> float:
    """p2/p1 of the plant's P_f: fixed, or the ratio at which design.py's Q_f interval has
    rd.kf as its midpoint (root find; B/A decreases with p2/p1)."""
    if rd.certificate == "fixed":
        return rd.p2 / rd.p1
    k, b = ke / rd.mass, be / rd.mass

    def mid(e: float) -> float:
        lo, hi = kf_interval(lyapunov_matrix(k, b, 1.0, e), k, b)
        return 0.5 * (lo + hi) - rd.kf

    return float(brentq(mid, 1e-11, 0.45, xtol=1e-300, rtol=1e-15, maxiter=200))


def violated(rd: RobustDesign, ke: float, be: float) -> str | None:
    """The condition that fails at plant (ke, be) with its own P_f, or None."""
    eps = plant_eps(rd, ke, be)
    m = rd.mass
    P = lyapunov_matrix(ke / m, be / m, 1.0, eps)
    if np.linalg.eigvalsh(q_matrix(P, ke / m, be / m, rd.kf)).min() <= 0:
        return "kf"
    try:
        design(DesignRequest(ke=ke, be=be, fd=rd.fd, kp=rd.kp, kd=rd.kd, p1=1.0, p2=eps, mass=m,
                             kf=rd.kf, x1d=rd.x1d, gamma1=rd.gamma1, gamma2=rd.gamma2))
    except DesignError as e:
        return e.field
    return None


def grid(ke_range: tuple[float, float], be_range: tuple[float, float], n: int = 41,
         edge: int = 201) -> list[tuple[float, float]]:
    """n x n interior grid (log-spaced ke, linear be) plus `edge` points on each edge."""
    kes, bes = np.geomspace(*ke_range, n), np.linspace(*be_range, n)
    pts = [(k, b) for k in kes for b in bes]
    ek, eb = np.geomspace(*ke_range, edge), np.linspace(*be_range, edge)
    pts += [(k, be_range[0]) for k in ek] + [(k, be_range[1]) for k in ek]
    pts += [(ke_range[0], b) for b in eb] + [(ke_range[1], b) for b in eb]
    return pts


def corners(rd: RobustDesign) -> list[tuple[float, float]]:
    return [(k, b) for k in rd.ke_range for b in rd.be_range]


CASES = [  # (ke_range, be_range, fd, keyword arguments)
    (BOX[0], BOX[1], 5.0, {}),
    ((5.0, 5.8), (0.2, 0.4), 5.0, {"certificate": "fixed"}),
    ((1.0, 500.0), (0.2, 0.4), 5.0, {}),
    ((50.0, 200.0), (0.2, 0.4), 5.0, {"mass": 3.0}),
    ((0.5, 2.0), (0.5, 1.0), 1.0, {}),  # be ~ ke: the non-monotone branches
    ((0.5, 2.0), (0.5, 1.0), 1.0, {"certificate": "fixed"}),
]


@pytest.mark.slow
@pytest.mark.parametrize(("ke", "be", "fd", "kw"), CASES)
def test_every_plant_of_the_box_meets_every_condition(ke, be, fd, kw) -> None:
    rd = robust_design(ke, be, fd, **kw)
    bad = [(k, b, f) for k, b in grid(ke, be) if (f := violated(rd, k, b)) is not None]
    assert bad == []
    assert all(c.margin > 0 for c in rd.conditions)


@pytest.mark.slow
@pytest.mark.parametrize(("ke", "be", "fd", "kw"), CASES)
def test_bounds_are_the_grid_extremes_and_attained(ke, be, fd, kw) -> None:
    """Each condition's bound is never beaten on the grid (certified), and design.py at the
    reported worst plant gives the bound (to the reported gap)."""
    rd = robust_design(ke, be, fd, **kw)
    per = {}
    for k, b in grid(ke, be, n=21, edge=41) + [(c.ke, c.be) for c in rd.conditions]:
        eps = plant_eps(rd, k, b)
        d = design(DesignRequest(ke=k, be=b, fd=fd, p1=1.0, p2=eps, mass=rd.mass,
                                 kf=rd.kf, x1d=rd.x1d))
        m = rd.mass
        fP = (k / m) * rd.kp * rd.x1d / (rd.kp + k / m) * m
        P, x1F, r_max, _ = level_set(k / m, b / m, fd / m, 1.0, eps)
        fL = (k / m) * (x1F + math.sqrt(r_max / P[0, 0])) * m
        assert min(fP, fL) == pytest.approx(d.gamma2_range[1], rel=1e-12)
        per[(k, b)] = {"kf > k- (Q_f > 0)": d.kf_range[0], "kf < k+ (Q_f > 0)": d.kf_range[1],
                       "x1d >= x1d_min": d.x1d_min, "gamma2 >= be v* (switch after impact)":
                       d.gamma2_range[0], "gamma2 <= fP (position loop reaches it)": fP,
                       "gamma1 <= gamma1_max (L(r_max) stays in force mode)":
                       d.gamma1_range[1], "gamma2 <= largest force on L(r_max)": fL}
    upper = {"kf > k- (Q_f > 0)", "x1d >= x1d_min", "gamma2 >= be v* (switch after impact)"}
    for c in rd.conditions:
        vals = [v[c.name] for v in per.values()]
        tol = 1e-9 * abs(c.bound)
        if c.name in upper:
            assert max(vals) <= c.bound + tol, c.name
        else:
            assert min(vals) >= c.bound - tol, c.name
        at = per[(c.ke, c.be)][c.name]
        assert at == pytest.approx(c.bound, rel=1e-8, abs=c.gap), c.name


@pytest.mark.parametrize(("ke", "be", "fd", "kw"), CASES)
def test_box_corners_meet_each_condition(ke, be, fd, kw) -> None:
    rd = robust_design(ke, be, fd, **kw)
    for k, b in corners(rd):
        assert violated(rd, k, b) is None, (k, b)
        eps = plant_eps(rd, k, b)
        d = design(DesignRequest(ke=k, be=b, fd=fd, p1=1.0, p2=eps, mass=rd.mass,
                                 kf=rd.kf, x1d=rd.x1d))
        assert d.kf_range[0] < rd.kf < d.kf_range[1]
        assert 0 <= rd.gamma1 <= d.gamma1_range[1]
        assert d.gamma2_range[0] <= rd.gamma2 <= d.gamma2_range[1]
        assert rd.x1d >= d.x1d_min
        assert rd.gamma1 < rd.gamma2


def test_plant_ratio_is_the_midpoint_ratio() -> None:
    rd = robust_design(*BOX, 5.0)
    for k, b in corners(rd) + [(8.0, 0.3)]:
        assert rd.plant_ratio(k, b) == pytest.approx(1.0 / plant_eps(rd, k, b), rel=1e-12)
    assert rd.ratio_range == pytest.approx((rd.plant_ratio(5.0, 0.4), rd.plant_ratio(20.0, 0.2)),
                                           rel=1e-14)


# ----------------------------------------------------------------------------- degenerate box
@pytest.mark.parametrize("certificate", ["per-plant", "fixed"])
@pytest.mark.parametrize(("ke", "be", "fd", "mass"),
                         [(10.0, 0.3, 5.0, 1.0), (1.0, 0.3, 5.0, 1.0), (500.0, 0.3, 5.0, 1.0),
                          (25.0, 0.1, 2.0, 3.0), (0.7, 0.9, 1.0, 1.0)])
def test_degenerate_box_reproduces_design(ke, be, fd, mass, certificate) -> None:
    rd = robust_design((ke, ke), (be, be), fd, mass=mass, certificate=certificate)
    d = design(DesignRequest(ke=ke, be=be, fd=fd, mass=mass))
    for k in ("kf_range", "gamma1_range", "gamma2_range"):
        assert getattr(rd, k) == pytest.approx(getattr(d, k), rel=1e-12, abs=1e-15), k
    for k in ("kf", "x1d_min", "x1d", "gamma1", "gamma2", "v_max"):
        assert getattr(rd, k) == pytest.approx(getattr(d, k), rel=1e-12), k
    assert rd.ratio_range == pytest.approx((400.0, 400.0), rel=1e-12)


def test_per_plant_kf_is_the_paper_midpoint_at_the_box_centre() -> None:
    rd = robust_design(*BOX, 5.0)
    ke_c, be_c = math.sqrt(5.0 * 20.0), math.sqrt(0.2 * 0.4)
    assert rd.reference == pytest.approx((ke_c, be_c), rel=1e-15)
    assert rd.kf == pytest.approx(design(DesignRequest(ke=ke_c, be=be_c, fd=5.0)).kf, rel=1e-12)


def test_closed_forms_equal_design_py() -> None:
    """robust.py's per-plant closed forms against design.py's matrix expressions."""
    rng = np.random.default_rng(7)
    n = 0
    while n < 300:
        ke, be = 10 ** rng.uniform(-1, 3), 10 ** rng.uniform(-2, 0.5)
        fd, eps = 10 ** rng.uniform(-1, 1.5), 10 ** rng.uniform(-6, -0.5)
        try:
            d = design(DesignRequest(ke=ke, be=be, fd=fd, p1=1.0, p2=eps))
        except DesignError:
            continue
        n += 1
        u = (be / ke) ** 2
        assert rb._k_minus(ke, u, eps) == pytest.approx(d.kf_range[0], rel=1e-9)
        assert rb._k_plus(ke, u, eps) == pytest.approx(d.kf_range[1], rel=1e-9)
        assert rb._gamma1_max(fd, u, eps) == pytest.approx(d.gamma1_range[1], rel=1e-6)
        assert rb._gamma2_min(fd, u, eps) == pytest.approx(d.gamma2_range[0], rel=1e-9)
        assert rb._x1d_min(fd, 2.0, ke, u, eps) == pytest.approx(d.x1d_min, rel=1e-9)
        assert rb._v_star(fd, be, u, eps) == pytest.approx(d.v_max, rel=1e-9)
        g2max = min(rb._f_position(2.0, d.x1d, ke), rb._f_level(fd, u, eps))
        assert g2max == pytest.approx(d.gamma2_range[1], rel=1e-9)


# ----------------------------------------------------------------------------- the certificate
@pytest.mark.slow
def test_enclosures_bound_every_point_of_random_sub_boxes() -> None:
    """The monotonicity each enclosure rests on, checked on dense grids of random sub-boxes
    (a wrong direction in robust._Plants makes some point beat its box's bound)."""
    rng = np.random.default_rng(3)
    for _ in range(60):
        k0, b0 = 10 ** rng.uniform(-0.5, 2.5), 10 ** rng.uniform(-1.5, 0.3)
        b = (k0, k0 * 10 ** rng.uniform(0, 1), b0, b0 * 10 ** rng.uniform(0, 1))
        for cert in rb.CERTIFICATES:
            pl = rb._Plants(5.0, 2.0, cert, 10 ** rng.uniform(-4, -1), 10 ** rng.uniform(0, 2.5)
                            / b[0])
            for name, (point, upper, sense) in pl.quantities(1.0).items():
                U = upper(b)
                vals = [sense * point(k, e) for k in np.geomspace(b[0], b[1], 15)
                        for e in np.geomspace(b[2], b[3], 15)]
                assert max(vals) <= U + 1e-12 * abs(U), (name, cert, b)


@pytest.mark.slow
def test_exact_k_minus_sup_against_a_dense_search() -> None:
    """k- is the one fixed-ratio quantity not monotone in ke: its sup from the cubic's roots."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        k0, b0 = 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(-1, 0.5)
        b = (k0, k0 * 10 ** rng.uniform(0, 1.3), b0, b0 * 10 ** rng.uniform(0, 0.5))
        eps = 10 ** rng.uniform(-3, -0.4)
        x = rb._k_minus_sup(b, eps)
        dense = max(rb._k_minus(k, (e / k) ** 2, eps) for k in np.geomspace(b[0], b[1], 400)
                    for e in np.linspace(b[2], b[3], 30))
        assert dense <= x.bound * (1 + 1e-13)
        assert dense >= x.bound * (1 - 1e-4)


# ----------------------------------------------------------------------------- refusals
def kf_exists(ke: tuple[float, float], be: tuple[float, float], eps: float) -> bool:
    """Independent: is the intersection of design.py's Q_f intervals over a grid (corners and
    edges included) non-empty?"""
    lo, hi = 0.0, math.inf
    for k, b in grid(ke, be, n=11, edge=101):
        a, c = kf_interval(lyapunov_matrix(k, b, 1.0, eps), k, b)
        lo, hi = max(lo, a), min(hi, c)
    return lo < hi


def _interval(msg: str) -> tuple[float, float]:
    m = re.search(r"widest ke interval containing [0-9.]+ that works is \[([0-9.e+-]+), "
                  r"([0-9.e+-]+)\]", msg)
    assert m, msg
    return float(m.group(1)), float(m.group(2))


@pytest.mark.parametrize(("ke", "be", "hi_ref"), [(BOX[0], BOX[1], 5.80399),
                                                  ((1.0, 500.0), (0.3, 0.3), 2.46939)])
def test_fixed_ratio_box_too_wide_refused_on_kf_with_widest_interval(ke, be, hi_ref) -> None:
    with pytest.raises(DesignError) as e:
        robust_design(ke, be, 5.0, certificate="fixed")
    msg = str(e.value)
    assert e.value.field == "kf" and "\n" not in msg
    assert "Q_f > 0 needs kf >" in msg
    lo, hi = _interval(msg)
    assert lo == ke[0] and hi == pytest.approx(hi_ref, rel=2e-6)
    # the sub-interval works: the robust design exists and every plant checks out
    rd = robust_design((lo, hi), be, 5.0, certificate="fixed")
    assert all(violated(rd, k, b) is None for k, b in grid((lo, hi), be, n=15, edge=41))
    assert kf_exists((lo, hi), be, 0.0025)
    # slightly wider: no kf at all (independent), and the robust design refuses
    wider = (lo, hi * 1.001)
    assert not kf_exists(wider, be, 0.0025)
    with pytest.raises(DesignError, match="^kf: "):
        robust_design(wider, be, 5.0, certificate="fixed")


def test_given_value_out_of_the_box_range_names_it() -> None:
    with pytest.raises(DesignError) as e:
        robust_design(*BOX, 5.0, gamma1=0.5)
    assert e.value.field == "gamma1"
    assert "binding at ke=20, be=0.2" in str(e.value)
    lo, hi = _interval(str(e.value))
    rd = robust_design((lo, hi), BOX[1], 5.0, gamma1=0.5)
    assert all(violated(rd, k, b) is None for k, b in grid((lo, hi), BOX[1], n=11, edge=21))
    with pytest.raises(DesignError, match="^gamma1: "):
        robust_design((lo, hi * 1.001), BOX[1], 5.0, gamma1=0.5)


@pytest.mark.parametrize(("kw", "field"), [
    ({"ke_range": (20.0, 5.0)}, "ke_range"), ({"ke_range": (0.0, 5.0)}, "ke_range"),
    ({"be_range": (0.2, math.inf)}, "be_range"), ({"be_range": (0.2,)}, "be_range"),
    ({"certificate": "common"}, "certificate"), ({"p1": 0.001}, "p1"),
    ({"kf": 100.0}, "kf"), ({"x1d": 0.5}, "x1d"), ({"gamma2": 9.0}, "gamma2"),
    ({"kf": 0.01}, "kf")])
def test_bad_requests_name_the_field(kw, field) -> None:
    args = {"ke_range": BOX[0], "be_range": BOX[1], "fd": 5.0, **kw}
    if "kf" in kw and kw["kf"] == 100.0:
        args["certificate"] = "fixed"
        args["ke_range"] = (10.0, 10.0)
    with pytest.raises(DesignError) as e:
        robust_design(**args)
    assert e.value.field == field and "\n" not in str(e.value)


# ----------------------------------------------------------------------------- outputs
def test_to_dict_and_describe() -> None:
    rd = robust_design(*BOX, 5.0)
    d = json.loads(json.dumps(rd.to_dict()))
    assert d["kf"] == rd.kf and d["ke_range"] == [5.0, 20.0] and d["certificate"] == "per-plant"
    assert {c["field"] for c in d["conditions"]} == {"kf", "gamma1", "gamma2", "x1d"}
    assert set(d["conditions"][0]) == {"name", "field", "bound", "ke", "be", "margin", "gap",
                                       "boxes"}
    lines = describe(rd)
    assert any(f"{rd.kf:.6g}" in ln and "kf" in ln for ln in lines)
    assert any(f"{rd.gamma2:.6g}" in ln and "gamma2" in ln for ln in lines)
    assert len(lines) == 8 + len(rd.conditions)


def test_mass_scaling() -> None:
    """A plant of mass m is the unit-mass plant with ke/m, be/m, fd/m (forces scale by m)."""
    m = 3.0
    r1 = robust_design((50 / m, 200 / m), (0.2 / m, 0.4 / m), 5.0 / m)
    rm = robust_design((50.0, 200.0), (0.2, 0.4), 5.0, mass=m)
    assert rm.kf == pytest.approx(r1.kf, rel=1e-12)
    assert rm.x1d == pytest.approx(r1.x1d, rel=1e-12)
    assert rm.gamma1 == pytest.approx(m * r1.gamma1, rel=1e-12)
    assert rm.gamma2 == pytest.approx(m * r1.gamma2, rel=1e-12)


@pytest.mark.parametrize(("ke", "kw"), [((1e200, 1e200), {}), ((1e-200, 1e-200), {}),
                                        ((10.0, 10.0), {"mass": 1e-300}),
                                        ((10.0, 10.0), {"kp": 5e-324}),
                                        ((1.0, 1e300), {}),
                                        ((1e200, 1e200), {"certificate": "fixed"})])
def test_overflowing_request_is_refused_not_garbage(ke, kw) -> None:
    with pytest.raises(DesignError, match="not computable in double precision") as e:
        robust_design(ke, (0.3, 0.3), 5.0, **kw)
    assert e.value.field == "design" and "\n" not in str(e.value)
