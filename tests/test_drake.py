"""The arm in Drake (issue 23 item 1): the engine key, the missing extra's one line, and, with
pydrake installed (``-m drake``), the press test and ``compare --engine drake`` against their
references.

References: the press test's targets (ke, be) and SAP's implicit step (the start-of-step fit
is biased by exactly ke*dt in be); the reduced model on the nominal case (max |dx1| within
1 % of fd/ke, the same switch count, no bounce); the OSC's closed-form same-step prediction of
SAP's force against Drake's ContactResults.
"""

from __future__ import annotations

import builtins
import json
from pathlib import Path

import pytest

from hyforce_mj.cli import main
from hyforce_mj.errors import InputError, ScenarioError
from hyforce_mj.scenario import load
from hyforce_mj.scenario.arm import ArmConfig, arm_config_from_dict, check_friction

ARM = Path(__file__).resolve().parents[1] / "scenarios/arm_nominal.toml"


def test_engine_key_is_validated() -> None:
    assert ArmConfig().engine == "mujoco"
    assert arm_config_from_dict({"engine": "drake"}).engine == "drake"
    with pytest.raises(ScenarioError, match=r"^arm\.engine: unknown engine 'bullet'; valid: "
                                            r"mujoco, drake$"):
        arm_config_from_dict({"engine": "bullet"})
    with pytest.raises(ScenarioError, match=r"^arm\.engine: expected a string"):
        arm_config_from_dict({"engine": 1})
    with pytest.raises(ScenarioError, match=r"^environment\.mu: .*not available on arm\.engine"):
        check_friction(0.3, ArmConfig(engine="drake"))
    check_friction(0.3, ArmConfig())  # MuJoCo's arm has friction
    sc = load(ARM).with_values(arm={"engine": "drake"})
    assert sc.arm.engine == "drake" and sc.raw["arm"]["engine"] == "drake"


def test_engine_flag_sets_the_key_on_arm_runs_only() -> None:
    from hyforce_mj.cli.args import with_engine

    red = load("paper_nominal")
    assert with_engine(red, "drake") is red  # a reduced run has no engine (nothing checked)
    arm = with_engine(red, "mujoco", "arm")  # compare: the arm's section is made
    assert arm.arm.engine == "mujoco" and arm.plant.kind == "reduced"
    nominal = load(ARM)
    assert with_engine(nominal, None) is nominal and with_engine(nominal, "mujoco") is nominal


def test_surface_law_adapter() -> None:
    """environment.model / dissipation (the reduced model's Hunt-Crossley keys) read where a
    scenario has them; Kelvin-Voigt otherwise; what an engine cannot run refused in one line."""
    from types import SimpleNamespace

    from hyforce_mj.drake.contact import SurfaceLaw, surface_law

    env = load(ARM).environment  # no model key: Kelvin-Voigt
    assert surface_law(env, "mujoco") == SurfaceLaw("kelvin_voigt", 10.0, 0.3, 0.0)
    hc = SimpleNamespace(ke=10.0, be=0.3, model="hunt_crossley", dissipation=0.02)
    law = surface_law(hc)
    assert law == SurfaceLaw("hunt_crossley", 10.0, 0.3, 0.02)
    assert law.force(0.5, 2.0) == pytest.approx(10.0 * 0.5 * (1 + 0.02 * 2.0))
    assert law.force(0.5, -100.0) == 0.0 and law.force(-0.1, 0.0) == 0.0
    with pytest.raises(ScenarioError, match=r"^environment\.model: 'hunt_crossley' is not "
                                            r"available on arm\.engine = 'mujoco'"):
        surface_law(hc, "mujoco")
    with pytest.raises(ScenarioError, match=r"^environment\.model: 'bristle' is not "
                                            r"available on the Drake arm"):
        surface_law(SimpleNamespace(ke=10.0, be=0.3, model="bristle"))
    with pytest.raises(ScenarioError, match=r"^environment\.hydroelastic_modulus: must be a "
                                            r"number > 0 with model = 'hydroelastic', got None"):
        surface_law(SimpleNamespace(ke=10.0, be=0.3, model="hydroelastic"))
    hy = SimpleNamespace(ke=10.0, be=0.3, model="hydroelastic", dissipation=0.0,
                         hydroelastic_modulus=3.0, slab_thickness=10.0)
    law = surface_law(hy, "drake", tip_radius=20.0)
    assert law.force(0.5, 0.0) == pytest.approx(0.3 * 3.141592653589793 * 0.25 * (20 - 0.5 / 3))


def _no_pydrake(monkeypatch: pytest.MonkeyPatch) -> None:
    real = builtins.__import__

    def fake(name: str, *args: object, **kw: object) -> object:
        if name == "pydrake" or name.startswith("pydrake."):
            raise ImportError("No module named 'pydrake'")
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", fake)


@pytest.mark.parametrize("argv", [["compare", str(ARM), "--engine", "drake"],
                                  ["calibrate", "--ke", "10", "--be", "0.3", "--engine", "drake"]])
def test_missing_extra_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    _no_pydrake(monkeypatch)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == ("hyforce: error: --engine: 'drake' needs Drake (pydrake), an optional extra: "
                   'pip install ".[drake]"\n')


def test_missing_extra_on_a_scenario_that_asks_for_drake(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.loop.run import run

    _no_pydrake(monkeypatch)
    sc = load(ARM).with_values(arm={"engine": "drake"}, run={"duration": 0.01})
    with pytest.raises(InputError, match=r'^arm\.engine: .*pip install "\.\[drake\]"$'):
        run(sc)
    out = tmp_path / "o"
    assert main(["run", str(ARM), "--engine", "drake", "--out", str(out)]) == 2
    assert not out.exists()  # refused before anything is written
    doc = tmp_path / "drake.toml"  # the scenario asks for Drake: the error names its key
    doc.write_text(ARM.read_text().replace('inertia = "shaped"', 'inertia = "shaped"\nengine = "drake"'))
    assert main(["run", str(doc), "--out", str(out)]) == 2
    assert capsys.readouterr().err.splitlines()[-1].startswith("hyforce: error: arm.engine: 'drake'")
    assert not out.exists()


@pytest.mark.drake
def test_press_test_identifies_ke_be() -> None:
    pytest.importorskip("pydrake")
    from hyforce_mj.arm.calibration import press_plan, press_test
    from hyforce_mj.drake.calibration import calibrate
    from hyforce_mj.drake.plant import DrakeArmPlant

    cal = calibrate("panda", 10.0, 0.3)
    assert abs(cal.ke_error) < 1e-5 and abs(cal.be_error) < 1e-5  # (issue: 1e-3)
    assert cal.residual_rms_n < 1e-4 and cal.n_samples > 1000
    # the start-of-step state (ContactResults' depth) instead: be + ~ke*dt (SAP's implicit step;
    # the rest of the bias goes into the fit through x2' - x2 = dt x1'')
    cfg, x0, w1, w2, n = press_plan("panda", 10.0, 0.3, None, None, None, 5.0, None)
    plant = DrakeArmPlant(cfg, 10.0, 0.3, mass=1.0, x1=x0)
    start = press_test(plant, "panda", 10.0, 0.3, cfg.timestep, x0, w1, w2, n)
    assert start.be_identified - 0.3 == pytest.approx(10.0 * cfg.timestep, rel=0.1)  # 0.00236


@pytest.mark.drake
def test_compare_engine_drake_on_the_nominal_case(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pydrake")
    out = tmp_path / "cmp.json"
    assert main(["compare", str(ARM), "--engine", "drake", "--duration", "1.5", "--json",
                 "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    reduced = json.loads(capsys.readouterr().out)
    assert res == reduced
    assert set(res) >= {"max_dx_rel", "force_err_rel", "switches", "bounces",
                        "switch_time_diff_max", "arm"}
    assert res["max_dx_rel"] < 0.01  # the target: within 1 % of fd/ke
    assert res["force_err_rel"] < 0.01
    assert res["switches"] == {"reduced": 1, "arm": 1}
    assert res["bounces"] == {"reduced": 0, "arm": 0}
    assert res["switch_time_diff_max"] < 1e-3
    assert res["impact_velocity"]["arm"] == pytest.approx(2.5482, abs=1e-3)  # the paper's 2.55
    arm = res["arm"]
    assert arm["engine"] == "drake" and arm["plant_mass"] == 1.0
    # the OSC's closed form predicts SAP's force in the same step
    assert arm["max_force_prediction_error_n"] < 1e-6
    assert arm["physics_steps"] == 6000 and arm["saturated_steps"] == 0


@pytest.mark.drake
def test_hunt_crossley_on_the_shaped_drake_arm() -> None:
    """Drake's native Hunt-Crossley point contact: the shaped arm's press, the same-step force
    of the OSC's quadratic against ContactResults, and f = ke x1 (1 + d x2) identified from the
    end-of-step state (independent reference: the law's parameters)."""
    pytest.importorskip("pydrake")
    import math

    import numpy as np

    from hyforce_mj.arm.calibration import press_plan
    from hyforce_mj.drake.contact import SurfaceLaw
    from hyforce_mj.drake.plant import DrakeArmPlant

    cfg, x0, w1, w2, n = press_plan("panda", 10.0, 0.3, None, 0.3, None, 5.0, None)
    plant = DrakeArmPlant(cfg, 10.0, 0.3, mass=1.0, x1=x0,
                          law=SurfaceLaw("hunt_crossley", 10.0, 0.3, 0.02))
    rows, s, dt = [], plant.state(), cfg.timestep
    for i in range(n):
        xd = x0 * (1 + 0.2 * math.sin(w1 * s.t) + 0.2 * math.sin(w2 * s.t))
        vd = x0 * (0.2 * w1 * math.cos(w1 * s.t) + 0.2 * w2 * math.cos(w2 * s.t))
        plant.step(s.fc + 400.0 * (xd - s.x1) + 40.0 * (vd - s.x2), dt)
        e = plant.state()
        if i * dt > 0.1 and s.x1 > 0.0:
            rows.append((e.x1, e.x2, plant.last_applied_force))
        s = e
    r = np.array(rows)
    (k, kd), *_ = np.linalg.lstsq(np.column_stack([r[:, 0], r[:, 0] * r[:, 1]]), r[:, 2],
                                  rcond=None)
    assert k == pytest.approx(10.0, rel=1e-5) and kd / k == pytest.approx(0.02, rel=1e-5)
    assert np.ptp(r[:, 1]) > 5.0  # the rate was excited (mm/s)
    assert plant.metrics()["max_force_prediction_error_n"] < 1e-6


@pytest.mark.drake
def test_hydroelastic_plate_on_the_shaped_drake_arm() -> None:
    """A rigid tip sphere on a compliant-hydroelastic half-space (E = 3.21 N/mm^2, h = 10 mm,
    d = 0.02 s/mm): Drake's force within 2 % of the closed form (E/h) pi x1^2 (r - x1/3)
    (1 + d x2) of the end-of-step state (the sphere's mesh), the same-step force of the fixed
    point within 1e-6 N of Drake's."""
    pytest.importorskip("pydrake")
    from dataclasses import replace

    from hyforce_mj.drake.contact import SurfaceLaw
    from hyforce_mj.drake.plant import DrakeArmPlant

    cfg = replace(ArmConfig(), control_period=ArmConfig().timestep)
    law = SurfaceLaw("hydroelastic", 10.0, 0.3, 0.02, 3.21, 10.0, cfg.tip_radius)
    plant = DrakeArmPlant(cfg, 10.0, 0.3, mass=0.005, x1=0.4, law=law)  # a 5 kg plant
    errs, x1, x2 = [], [], []
    for _ in range(120):  # pushed in from 0.4 mm at rest with u = 6 N (3.2 N at the start)
        plant.step(6.0, cfg.timestep)
        s = plant.state()
        errs.append(abs(s.fc / law.force(s.x1, s.x2) - 1.0))
        x1.append(s.x1)
        x2.append(s.x2)
    assert max(x1) - min(x1) > 0.1 and max(x2) > 5.0  # mm, mm/s: the law seen over a range
    assert max(errs) < 0.02
    assert plant.metrics()["max_force_prediction_error_n"] < 1e-6
