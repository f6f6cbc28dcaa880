"""A changing surface, [environment] step = { t, ke, be } (issue 14 item 5).

Reference: tests/reference.py (scipy solve_ivp, DOP853, event location, from the paper's
equations) run in two pieces, the second from the state at t_s on the new surface, with the
jump the new force enables at t_s applied first. Closed forms: the force law's equilibrium
fc = fd whatever ke puts the end at x1 = fd/ke2; in position mode the in-contact equilibrium
force is fP = ke2 m kp x1d/(m kp + ke2).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from reference import Params, simulate

from hyforce_mj.errors import ScenarioError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import from_dict, load

SCEN = Path(__file__).resolve().parents[1] / "scenarios"
TS = 3.0


def stepped(name: str = "paper_nominal", **step: Any):
    return load(SCEN / f"{name}.toml").with_values(environment={"step": {"t": TS, **step}})


def reference(sc, ke2: float, be2: float):
    c, env = sc.controller, sc.environment
    p1 = Params(env.ke, env.be, c.kp, c.kd, c.x1d, c.kf, c.fd, c.gamma1, c.gamma2)
    sw1, _, rel1, x, q = simulate(p1, (sc.initial.x1, sc.initial.x2), sc.initial.q, TS)
    p2 = Params(ke2, be2, c.kp, c.kd, c.x1d, c.kf, c.fd, c.gamma1, c.gamma2)
    sw = list(sw1)
    f = ke2 * x[0] + be2 * x[1] if x[0] >= 0 else 0.0
    if q == 1 and f <= c.gamma1 or q == 0 and f >= c.gamma2:
        q = 1 - q
        sw.append(TS)
    sw2, _, rel2, x, q = simulate(p2, (x[0], x[1]), q, sc.run.duration - TS)
    return sw + [TS + t for t in sw2], len(rel1) + len(rel2), x, q


@pytest.mark.parametrize("ke2, be2", [(40.0, 0.3), (100.0, 0.3), (1.0, 0.3), (50.0, 0.5),
                                      (4.0, 0.1)])
def test_exact_step_matches_the_two_piece_solve_ivp_reference(ke2: float, be2: float) -> None:
    sc = stepped(ke=ke2, be=be2)
    res = run(sc)
    sw, releases, x, q = reference(sc, ke2, be2)
    got = [j.t for j in res.jumps]
    assert len(got) == len(sw)
    assert np.max(np.abs(np.array(got) - np.array(sw))) < 1e-8
    assert res.metrics.bounces == releases
    assert res.x1[-1] == pytest.approx(x[0], abs=1e-8)
    assert res.x2[-1] == pytest.approx(x[1], abs=1e-8)
    assert res.q[-1] == q
    i = int(np.searchsorted(res.t, TS))  # the row at t_s carries the new surface's force
    assert res.t[i] == TS
    assert res.fc[i] == pytest.approx(ke2 * res.x1[i] + be2 * res.x2[i], rel=1e-12)


def test_grazing_switch_after_a_step_is_found() -> None:
    """ke 10 -> 25 at t_s: the force-mode flow dips to 0.601 N, just under gamma1 = 0.61 N,
    about 0.087 s later (a dense solve_ivp of x'' = kf (fd - ke2 x1 - be x2) shows it; DOP853's
    event location steps over the dip). The exact simulator switches there."""
    from scipy.integrate import solve_ivp

    sc = stepped(ke=25.0)
    res = run(sc)
    c = sc.controller
    i = int(np.argmin(np.abs(res.t - TS)))
    y0 = [res.x1[i], res.x2[i]]
    sol = solve_ivp(lambda _t, y: [y[1], c.kf * (c.fd - 25.0 * y[0] - 0.3 * y[1])], (0, 0.2),
                    y0, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    tt = np.linspace(0, 0.2, 200_001)
    f = 25.0 * sol.sol(tt)[0] + 0.3 * sol.sol(tt)[1]
    cross = tt[np.argmax(f <= c.gamma1)]
    assert f.min() < c.gamma1 < f.min() + 0.01
    assert res.jumps[1].t - TS == pytest.approx(cross, abs=2e-6)


def test_step_summary_recovers_or_says_why_not() -> None:
    up = run(stepped(ke=25.0))
    s = up.summary.to_dict()["surface_step"]
    assert s["recovered"] and s["reason"] == "" and s["releases_after"] == 1
    assert up.x1[-1] == pytest.approx(5.0 / 25.0, rel=1e-9)  # fc = fd on any surface
    down = stepped(ke=1.0)
    s = run(down).summary.to_dict()["surface_step"]
    c = down.controller
    f_p = 1.0 * c.kp * c.x1d / (c.kp + 1.0)
    assert not s["recovered"] and s["position_equilibrium_force"] == pytest.approx(f_p)
    assert f_p < c.gamma2 and "never switches back" in s["reason"]
    assert "surface_step" not in run(load(SCEN / "paper_nominal.toml")).summary.to_dict()


def test_sampled_reduced_plant_splits_the_step_inside_a_period() -> None:
    """A step between two samples: the held-input flow is split there; the end is the same
    closed-form equilibrium, and the controller sees the new force at the next sample."""
    sc = load(SCEN / "paper_nominal.toml").with_values(
        environment={"step": {"t": 3.0004, "ke": 25.0}}, noise={"sample_time": 1e-3})
    res = run(sc)
    assert res.x1[-1] == pytest.approx(0.2, rel=1e-9)
    i = int(np.argmin(np.abs(res.t - 3.001)))
    assert res.fc[i] == pytest.approx(25.0 * res.x1[i] + 0.3 * res.x2[i], rel=1e-12)
    assert res.fc[i - 1] == pytest.approx(10.0 * res.x1[i - 1] + 0.3 * res.x2[i - 1], rel=1e-12)


@pytest.mark.slow
def test_arm_step_changes_the_plate_and_agrees_with_the_reduced_model() -> None:
    """On the arm the plate's calibrated solref changes at t_s: the force jumps to
    ke2 x1 + be x2 there. Softer (10 -> 6): no switch, the end at x1 = fd/ke2 as on the
    reduced model at the same 1 ms period; stiffer (10 -> 40): one loss of contact and two
    switches after the step on both plants (measured: within 2 control periods), recovered."""
    base = load(SCEN / "arm_nominal.toml").with_values(run={"duration": 6.0})
    soft = base.with_values(environment={"step": {"t": TS, "ke": 6.0}})
    arm = run(soft)
    red = run(soft, plant="reduced", period=soft.arm.control_period)
    assert [round(j.t, 9) for j in arm.jumps] == [round(j.t, 9) for j in red.jumps]
    assert arm.metrics.switches == 1 and arm.metrics.bounces == 0
    fa = arm.fc[np.r_[arm.t[1:] != arm.t[:-1], True]]
    fr = red.fc[np.r_[red.t[1:] != red.t[:-1], True]]
    assert len(fa) == len(fr) == 6001  # the same sample sees the new plate on both plants
    assert np.max(np.abs(fa - fr)) < 0.01  # measured 0.006 N (MuJoCo's Euler step)
    assert arm.x1[-1] == pytest.approx(5.0 / 6.0, rel=1e-4)
    assert red.x1[-1] == pytest.approx(5.0 / 6.0, rel=1e-6)  # e^-18 left of the transient
    i = int(np.argmin(np.abs(arm.t - TS)))
    assert arm.fc[i] == pytest.approx(6.0 * arm.x1[i] + 0.3 * arm.x2[i], rel=1e-4)
    assert arm.fc[i - 1] == pytest.approx(10.0 * arm.x1[i - 1] + 0.3 * arm.x2[i - 1], rel=1e-4)
    stiff = base.with_values(environment={"step": {"t": TS, "ke": 40.0}})
    arm = run(stiff)
    red = run(stiff, plant="reduced", period=stiff.arm.control_period)
    assert arm.metrics.bounces == red.metrics.bounces == 1
    a, r = [j.t for j in arm.jumps], [j.t for j in red.jumps]
    assert len(a) == len(r) == 3 and np.max(np.abs(np.array(a) - np.array(r))) <= 2.001e-3
    assert arm.x1[-1] == pytest.approx(5.0 / 40.0, rel=1e-3)
    assert arm.summary.to_dict()["surface_step"]["recovered"]


@pytest.mark.parametrize("step, field", [
    ({"ke": 25.0}, "environment.step.t"), ({"t": 0.0}, "environment.step.t"),
    ({"t": 10.0}, "environment.step.t"), ({"t": 2.0, "ke": 0.0}, "environment.step.ke"),
    ({"t": 2.0, "k": 3.0}, "environment.step.k"), ({"t": 2.0, "be": "x"}, "environment.step.be"),
    (5.0, "environment.step"),
])
def test_bad_steps_are_refused_naming_the_field(step: Any, field: str) -> None:
    raw = {"environment": {"ke": 10.0, "be": 0.3, "step": step},
           "controller": {"design": "auto", "fd": 5.0}}
    with pytest.raises(ScenarioError) as e:
        from_dict(raw)
    assert e.value.field == field


@pytest.mark.slow
def test_cli_run_reports_the_step(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.cli import main

    assert main(["run", str(SCEN / "surface_step.toml"), "--out", str(tmp_path / "a")]) == 0
    assert "ke 10 -> 25 N/mm" in capsys.readouterr().out
    doc = tmp_path / "down.toml"
    doc.write_text((SCEN / "surface_step.toml").read_text().replace("ke = 25.0", "ke = 1.0"))
    assert main(["run", str(doc), "--out", str(tmp_path / "b")]) == 0
    assert "not recovered: ended in position mode" in capsys.readouterr().out
