"""The exact hybrid simulator against solve_ivp with events and against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from reference import Params, simulate
from scipy.linalg import expm

from hyforce_mj.core.contact import KelvinVoigt
from hyforce_mj.core.control import Discontinuous, ForceLaw, HybridHysteresis, PositionPD, Threshold
from hyforce_mj.core.design import DesignRequest, design
from hyforce_mj.reduced.events import simulate_exact
from hyforce_mj.reduced.plant import ReducedPlant


def _controller(p: Params):
    pos, force = PositionPD(p.kp, p.kd, p.x1d, p.mass), ForceLaw(p.kf, p.fd)
    if p.law == "hybrid":
        return HybridHysteresis(pos, force, gamma1=p.gamma1, gamma2=p.gamma2)
    if p.law == "threshold":
        return Threshold(pos, force, gamma=p.gamma2)
    return Discontinuous(pos, force)


def _params(ke: float, law: str = "hybrid", gamma1: float | None = None, **kw) -> Params:
    d = design(DesignRequest(ke=ke, be=0.3, fd=5.0, gamma1=gamma1))
    return Params(ke=ke, be=0.3, kp=d.kp, kd=d.kd, x1d=d.x1d, kf=d.kf, fd=5.0,
                  gamma1=d.gamma1, gamma2=d.gamma2, law=law, **kw)


CASES = [
    ("nominal", _params(10.0, gamma1=0.61), (-1.0, 0.0), 0, 6.0),
    ("soft", _params(5.0), (-2.0, 0.0), 0, 6.0),
    ("stiff", _params(50.0), (-0.2, 0.0), 0, 4.0),
    ("ke500", _params(500.0), (-0.01, 0.0), 0, 3.0),
    ("bounce-hybrid", _params(10.0, gamma1=0.61), (-40.0, 0.0), 0, 8.0),
    ("disc-nobounce", _params(10.0, law="discontinuous"), (-1.0, 0.0), 0, 6.0),
    ("disc-bounce", _params(50.0, law="discontinuous"), (-5.0, 0.0), 0, 6.0),
    ("threshold", _params(10.0, law="threshold"), (-1.0, 0.0), 0, 6.0),
    ("mass2", _params(10.0, gamma1=0.61, mass=2.0), (-1.0, 0.5), 0, 6.0),
    ("unilateral-disc", _params(20.0, law="discontinuous", unilateral=True), (-1.0, 0.0), 0, 6.0),
]


@pytest.mark.parametrize(("name", "p", "x0", "q0", "T"), CASES, ids=[c[0] for c in CASES])
def test_exact_matches_solve_ivp(name: str, p: Params, x0, q0: int, T: float) -> None:
    ref_sw, ref_imp, ref_rel, ref_x, ref_q = simulate(p, x0, q0, T)
    env = KelvinVoigt(p.ke, p.be, "unilateral" if p.unilateral else "bilateral")
    sol = simulate_exact(_controller(p), env, p.mass, *x0, q0, T)
    sw = [j.t for j in sol.jumps]
    imp = [(c.t, c.x2) for c in sol.contacts if c.kind == "impact"]
    rel = [(c.t, c.x2) for c in sol.contacts if c.kind == "release"]
    assert len(sw) == len(ref_sw) and len(imp) == len(ref_imp) and len(rel) == len(ref_rel)
    np.testing.assert_allclose(sw, ref_sw, atol=1e-8)
    np.testing.assert_allclose(np.array(imp).reshape(-1, 2), np.array(ref_imp).reshape(-1, 2),
                               atol=1e-8)
    np.testing.assert_allclose(np.array(rel).reshape(-1, 2), np.array(ref_rel).reshape(-1, 2),
                               atol=1e-8)
    last = sol.data[-1]
    assert last[0] == pytest.approx(T)
    np.testing.assert_allclose(last[2:4], ref_x, atol=1e-8)
    assert int(last[6]) == ref_q
    if name.startswith("disc-bounce") or name.startswith("bounce"):
        assert sol.metrics().bounces >= 1


def test_nominal_run_headline() -> None:
    """Spec: from (-1 mm, 0), q = 0, gamma1 = 0.61: impact 2.55 mm/s, one switch, no bounce,
    converges to (fd/ke, 0) = (0.5, 0)."""
    p = _params(10.0, gamma1=0.61)
    sol = simulate_exact(_controller(p), KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0, 0, 15.0)
    s = sol.metrics()
    assert s.switches == 1 and s.bounces == 0 and s.contacts == 1
    assert s.impact_velocity is not None and round(s.impact_velocity, 2) == 2.55
    assert s.impact_velocity < design(DesignRequest(10.0, 0.3, 5.0)).v_max
    assert s.final_position == pytest.approx(0.5, abs=1e-9)
    assert abs(s.final_velocity) < 1e-9
    assert s.final_force == pytest.approx(5.0, abs=1e-8)
    assert sol.jumps[0].value == pytest.approx(p.gamma2, abs=1e-9)


def test_free_flight_closed_form() -> None:
    """Before contact, x1(t) solves x'' + kd x' + kp (x - x1d) = 0 in closed form."""
    p = _params(10.0, gamma1=0.61)
    sol = simulate_exact(_controller(p), KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0, 0, 0.5)
    t, x1 = sol.column("t"), sol.column("x1")
    w = np.sqrt(p.kp - p.kd**2 / 4)
    sig = -p.kd / 2
    y0 = -1.0 - p.x1d
    ref = p.x1d + np.exp(sig * t) * (y0 * np.cos(w * t) - sig * y0 / w * np.sin(w * t))
    np.testing.assert_allclose(x1, ref, atol=1e-13)


def test_force_loop_is_z_dot_Az() -> None:
    """In contact and force mode, z = (x1 - fd/ke, x2) follows expm(A t) z0, A of Sec. II."""
    p = _params(10.0, gamma1=0.61)
    z0 = np.array([0.3, 0.2])
    sol = simulate_exact(_controller(p), KelvinVoigt(10.0, 0.3), 1.0, 0.5 + z0[0], z0[1], 1, 0.6)
    A = np.array([[0, 1], [-p.kf * p.ke, -p.kf * p.be]])
    for row in sol.data[::50]:
        z = expm(A * row[0]) @ z0
        assert abs(row[2] - 0.5 - z[0]) < 1e-12 and abs(row[3] - z[1]) < 1e-10
    eig = np.linalg.eigvals(A)
    assert np.all(eig.real < 0)


def test_position_equilibrium_in_contact() -> None:
    """Position loop alone in contact converges to xP = kp x1d/(kp + ke), fP = ke xP."""
    p = _params(10.0, gamma1=0.61)
    c = HybridHysteresis(PositionPD(p.kp, p.kd, p.x1d), ForceLaw(p.kf, p.fd), gamma1=0.1,
                         gamma2=100.0)  # never switches
    sol = simulate_exact(c, KelvinVoigt(10.0, 0.3), 1.0, 0.1, 0.0, 0, 60.0)
    xP = p.kp * p.x1d / (p.kp + p.ke)
    assert sol.data[-1, 2] == pytest.approx(xP, abs=1e-9)
    assert sol.data[-1, 4] == pytest.approx(10.0 * xP, abs=1e-8)


def test_trace_has_both_sides_of_each_jump() -> None:
    p = _params(10.0, gamma1=0.61)
    sol = simulate_exact(_controller(p), KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0, 0, 2.0)
    t_sw = sol.jumps[0].t
    rows = sol.data[sol.data[:, 0] == t_sw]
    assert set(rows[:, 1]) == {0.0, 1.0} and set(rows[:, 6]) == {0.0, 1.0}
    assert np.all(np.diff(sol.data[:, 0]) >= 0) and np.all(np.diff(sol.data[:, 1]) >= 0)


def test_zeno_guard_stops_chattering_threshold() -> None:
    """A threshold whose position law pushes fc up and whose force law pulls it down at the
    threshold chatters at one instant: the run stops with termination 'zeno'."""
    pos, force = PositionPD(2.0, 0.5, 10.0), ForceLaw(1.0, 0.0)  # force law drives fc -> 0
    c = Threshold(pos, force, gamma=1.0)
    sol = simulate_exact(c, KelvinVoigt(10.0, 0.3), 1.0, 0.0, 1.0, 0, 2.0)
    assert sol.termination == "zeno"
    assert "t =" in sol.message


def test_reduced_plant_step_matches_exact_constant_input() -> None:
    """ReducedPlant.step with held u equals the exact flow of m x'' = u - fc."""
    env = KelvinVoigt(10.0, 0.3)
    pl = ReducedPlant(env, 1.0, -0.1, 1.0)
    for _ in range(100):
        pl.step(3.0, 0.002)
    # force law with kf = 1 is u = fd = 3 N whatever fc: the same constant input
    ref = simulate_exact(HybridHysteresis(PositionPD(0.0, 0.0, 0.0), ForceLaw(1.0, 3.0),
                                          gamma1=-1.0, gamma2=1e9), env, 1.0, -0.1, 1.0, 1, 0.2)
    assert pl.t == pytest.approx(0.2)
    assert pl.x1 == pytest.approx(ref.data[-1, 2], abs=1e-12)
    assert pl.x2 == pytest.approx(ref.data[-1, 3], abs=1e-10)
    assert [e.kind for e in pl.events] == ["impact"]
