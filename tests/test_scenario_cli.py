"""Scenario validation and the CLI contract: exit codes, one-line errors, JSON keys."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.cli import main
from hyforce_mj.errors import InputError
from hyforce_mj.io.results import read_trajectory
from hyforce_mj.scenario import from_dict, load

ROOT = Path(__file__).resolve().parents[1]

BASE = """
[plant]
kind = "reduced"
[environment]
ke = 10.0
be = 0.3
[controller]
law = "hybrid"
design = "auto"
fd = 5.0
[initial]
x1 = -1.0
[run]
duration = 3.0
"""


def _doc(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    ("[plant]\nkind = 'reduced'\n[controler]\n", "controler", "did you mean 'controller'"),
    (BASE.replace("ke = 10.0", "kee = 10.0"), "environment.kee", "did you mean 'ke'"),
    (BASE.replace("ke = 10.0", "ke = -10.0"), "environment.ke", "> 0"),
    (BASE.replace("be = 0.3", "be = 'soft'"), "environment.be", "must be a number"),
    (BASE.replace("ke = 10.0", "ke = inf"), "environment.ke", "finite"),
    (BASE.replace("fd = 5.0", "fd = 5.0\ngamma1 = 2.0\ngamma2 = 1.5"), "controller.gamma1", ""),
    (BASE.replace('design = "auto"', 'design = "manual"'), "controller.kf", "required"),
    (BASE.replace('design = "auto"', 'design = "manual"\nkf = 40\nx1d = 1.5\ngamma1 = 2\n'
                  'gamma2 = 2'), "controller.gamma1", "must be < controller.gamma2"),
    (BASE.replace("fd = 5.0", "fd = 5.0\nkf = 100.0"), "controller.kf", "admissible"),
    (BASE.replace("fd = 5.0", "fd = 5.0\np1 = 0.001"), "controller.p1", "(13)"),
    (BASE.replace('law = "hybrid"', 'law = "hybird"'), "controller.law", "one of"),
    (BASE.replace("x1 = -1.0", "x1 = -1.0\nq = 2"), "initial.q", "0 (position)"),
    (BASE + "[noise]\nforce_std = 0.5\n", "noise.sample_time", "> 0"),
    (BASE.replace("duration = 3.0", "duration = 0"), "run.duration", "> 0"),
    (BASE.replace("[plant]", "[plantx]"), "plantx", "did you mean 'plant'"),
    ("plant = 3\n", "plant", "must be a table"),
]


@pytest.mark.parametrize(("text", "field", "words"), BAD)
def test_bad_scenarios_are_refused_naming_the_field(tmp_path: Path, text: str, field: str,
                                                    words: str) -> None:
    with pytest.raises(InputError) as e:
        load(_doc(tmp_path, text))
    assert e.value.field == field
    assert words in str(e.value)


@pytest.mark.parametrize(("text", "field"), [(t, f) for t, f, _ in BAD[:8]])
def test_cli_bad_input_exit_2_one_line_no_output(tmp_path: Path, capsys, text: str,
                                                  field: str) -> None:
    out = tmp_path / "out"
    rc = main(["run", str(_doc(tmp_path, text)), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_missing_file_and_malformed_toml(tmp_path: Path, capsys) -> None:
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["run", str(_doc(tmp_path, "[plant\nkind=1"))]) == 2
    assert "malformed TOML" in capsys.readouterr().err


def test_design_json_contract(capsys) -> None:
    assert main(["design", "--ke", "10", "--be", "0.3", "--fd", "5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("kf", "kf_range", "P", "r_max", "v_max", "gamma1_range", "gamma2_range",
              "x1d_min", "x1d", "gamma1", "gamma2"):
        assert k in d
    assert d["kf"] == pytest.approx(40.04, abs=5e-3)
    assert d["v_max"] == pytest.approx(4.4007, abs=5e-5)


def test_design_cli_refuses_infeasible(capsys) -> None:
    assert main(["design", "--ke", "10", "--be", "0.3", "--fd", "5", "--kf", "100"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyforce: error: kf:") and err.count("\n") == 1
    assert main(["design", "--ke", "-1", "--be", "0.3", "--fd", "5"]) == 2
    assert "ke" in capsys.readouterr().err
    assert main(["design", "--ke", "x", "--be", "0.3", "--fd", "5"]) == 2


@pytest.mark.slow
def test_run_nominal_writes_results(tmp_path: Path, capsys, nominal_path: Path) -> None:
    out = tmp_path / "nom"
    assert main(["run", str(nominal_path), "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for k in ("switches", "bounces", "contacts", "impact_velocity", "switch_times",
              "final_position", "final_velocity", "final_force", "termination"):
        assert k in s
    assert s["switches"] == 1 and s["bounces"] == 0 and s["contacts"] == 1
    assert round(s["impact_velocity"], 2) == 2.55
    assert s["final_position"] == pytest.approx(0.5, abs=1e-6)
    assert s["termination"] == "time" and s["status"] == "ok"
    assert s["versions"]["mujoco"].startswith("4.") and len(s["scenario_sha256"]) == 64
    data = read_trajectory(out / "trajectory.csv")
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "j", "x1", "x2", "fc", "fm", "q"]
    assert data.shape[0] > 1000 and np.all(np.isfinite(data))
    for png in ("phase.png", "timeseries.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # plot redraws from the saved files
    (out / "phase.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "phase.png").stat().st_size > 10_000


@pytest.mark.slow
def test_trajectory_is_bit_reproducible(tmp_path: Path, nominal_path: Path) -> None:
    for d in ("a", "b"):
        assert main(["run", str(nominal_path), "--out", str(tmp_path / d)]) == 0
    assert (tmp_path / "a/trajectory.csv").read_bytes() == (tmp_path / "b/trajectory.csv").read_bytes()


@pytest.mark.slow
def test_console_script_entry_point(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "hyforce_mj.cli", "design", "--ke", "10",
                        "--be", "0.3", "--fd", "5", "--json"], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["x1d"] == pytest.approx(1.5843, abs=1e-4)


def test_with_values_redesigns() -> None:
    import tomllib

    sc = from_dict(tomllib.loads(BASE))
    sc5 = sc.with_values(environment={"ke": 5.0})
    assert sc5.controller.x1d == pytest.approx(4.1208, abs=1e-4)
    assert sc.controller.x1d == pytest.approx(1.5843, abs=1e-4)


def test_shipped_scenarios_load_by_name_from_anywhere(tmp_path: Path, monkeypatch) -> None:
    """A non-editable install has no scenarios/ folder at hand: shipped names resolve."""
    from hyforce_mj.scenario import SHIPPED, load, resolve, shipped

    monkeypatch.chdir(tmp_path)
    assert "paper_nominal" in shipped() and len(shipped()) == len(list(SHIPPED.glob("*.toml")))
    for name in ("paper_nominal", "paper_nominal.toml", "scenarios/paper_nominal.toml"):
        assert resolve(name) == SHIPPED / "paper_nominal.toml"
        assert load(name).name == "paper_nominal"
    assert resolve("elsewhere/scenarios/paper_nominal.toml") == \
        Path("elsewhere/scenarios/paper_nominal.toml")  # a path of the user's is never replaced
    own = (SHIPPED / "paper_nominal.toml").read_text().replace("duration = 10.0", "duration = 2.5")
    (tmp_path / "paper_nominal.toml").write_text(own)
    assert load("paper_nominal.toml").run.duration == 2.5  # a user's own file wins


@pytest.mark.slow
def test_bilateral_on_the_arm_is_said_once_and_recorded(tmp_path: Path, capsys) -> None:
    """--plant arm on a bilateral reduced scenario: one stderr line and summary notes."""
    out = tmp_path / "arm"
    sc = tmp_path / "bilateral.toml"
    sc.write_text((ROOT / "scenarios" / "paper_nominal.toml").read_text()
                  .replace("duration = 10.0", "duration = 1.0"))
    assert main(["run", str(sc), "--plant", "arm", "--out", str(out)]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "note:" in ln]
    assert len(err) == 1 and "'bilateral' runs as 'unilateral' on the arm" in err[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["notes"] == [err[0].split("note: ", 1)[1]]
    assert s["impact_exceeds_v_max"] is False  # 2.5 mm/s against v* = 4.4 mm/s


@pytest.mark.slow
def test_impact_above_v_star_is_flagged(tmp_path: Path) -> None:
    """arm_natural_mass hits at ~34 mm/s against its design's v* = 4.4 mm/s."""
    out = tmp_path / "nat"
    assert main(["run", str(ROOT / "scenarios" / "arm_natural_mass.toml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["impact_velocity"] > s["design"]["v_max"] and s["impact_exceeds_v_max"] is True


def _gamma1_max(ke: float, be: float, fd: float) -> float:
    """Sec. V's gamma1 bound by another route: the largest level set of P_f inside x1 >= 0 has
    r = x1F^2 / (P_f^-1)_11, and the least force on it is fd - sqrt(r n^T P_f^-1 n)."""
    from hyforce_mj.core.design import lyapunov_matrix

    Pinv = np.linalg.inv(lyapunov_matrix(ke, be, 2.0, 0.005))
    n = np.array([ke, be])
    r = (fd / ke) ** 2 / Pinv[0, 0]
    return fd - float(np.sqrt(r * n @ Pinv @ n))


def test_a_refused_given_gain_says_how_to_let_the_design_choose_it() -> None:
    """Issue 25.5: paper_nominal's gamma1 = 0.61 N does not fit a surface of 20 N/mm."""
    from hyforce_mj.errors import DesignError

    g1 = _gamma1_max(20.0, 0.3, 5.0)
    assert g1 == pytest.approx(0.209791, abs=1e-6)
    with pytest.raises(DesignError) as e:
        load("paper_nominal").with_values(environment={"ke": 20})
    assert e.value.field == "controller.gamma1"
    assert e.value.message == (
        f"0.61 N is outside its range [0, {g1:.6g}] N; to let the design choose it (gamma1 = "
        f"{g1 / 2:.4g} N): with_values(controller={{'gamma1': None}}) or remove gamma1 from the "
        "file's [controller]")
    sc = load("paper_nominal").with_values(environment={"ke": 20}, controller={"gamma1": None})
    assert sc.controller.gamma1 == pytest.approx(g1 / 2, rel=1e-9)  # the middle of its range
    # two given gains the surface refuses: the advice frees both, and following it works
    with pytest.raises(DesignError) as e:
        load("paper_nominal").with_values(environment={"ke": 20}, controller={"gamma2": 9.0})
    assert "to let the design choose them (gamma1 = " in e.value.message
    assert "with_values(controller={'gamma1': None, 'gamma2': None}) or remove gamma1 and " \
           "gamma2 from the file's [controller]" in e.value.message
    # kf, x1d, and the robust design too
    for ctrl, field in (({"kf": 100.0}, "kf = 40.04"), ({"x1d": 0.01}, "x1d = 1.584 mm"),
                        ({"design": "robust", "ke_range": [5.0, 20.0], "be_range": [0.2, 0.4]},
                         "gamma1 = ")):
        with pytest.raises(DesignError) as e:
            load("paper_nominal").with_values(controller=ctrl)
        assert f"to let the design choose it ({field}" in e.value.message, e.value.message


def test_no_design_advice_where_removing_the_gain_cannot_help() -> None:
    from hyforce_mj.errors import DesignError

    with pytest.raises(DesignError) as e:  # condition (13): no gain of the file is at fault
        load("paper_nominal").with_values(controller={"p1": 0.001})
    assert e.value.field == "controller.p1" and "let the design" not in e.value.message


def test_a_mistyped_shipped_name_gets_a_did_you_mean(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper_nominl"]) == 2
    assert capsys.readouterr().err == \
        "hyforce: error: paper_nominl: no such file; did you mean 'paper_nominal'?\n"
    assert main(["run", "scenarios/arm_sitff.toml"]) == 2
    assert capsys.readouterr().err.endswith("no such file; did you mean 'arm_stiff'?\n")
    assert main(["run", "zzzz"]) == 2  # nothing close: the shipped names, as before
    err = capsys.readouterr().err
    assert "did you mean" not in err and "shipped scenarios: affine_hybrid, " in err


SLIP = BASE.replace("ke = 10.0", "ke = 10000.0").replace("be = 0.3", "be = 300.0")
KE_NOTE = ("environment.ke: 10000 N/mm is above 1000 N/mm (as stiff as metal on metal); N/m "
           "typed as N/mm? 10000 N/m = 10 N/mm")
BE_NOTE = ("environment.be: 300 N*s/mm is above 100 N*s/mm (over 100x any real contact's "
           "damping); N*s/m typed as N*s/mm? 300 N*s/m = 0.3 N*s/mm")


@pytest.mark.slow
def test_a_surface_in_si_units_is_noted_on_the_reduced_model(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]
                                                             ) -> None:
    """Issue 25.8: ke = 10000, be = 300 (N/m, N*s/m typed as N/mm, N*s/mm) runs, with notes."""
    import tomllib

    assert from_dict(tomllib.loads(SLIP)).notes == (KE_NOTE, BE_NOTE)
    # at the bounds, and the stiffest shipped surface (arm_very_stiff, 500 N/mm): no note
    edge = BASE.replace("ke = 10.0", "ke = 1000.0").replace("be = 0.3", "be = 100.0")
    assert from_dict(tomllib.loads(edge)).notes == ()
    assert load("arm_very_stiff").notes == ()
    # the controller's belief and the box are checked too
    belief = from_dict(tomllib.loads(BASE.replace("fd = 5.0", "fd = 5.0\ndesign_ke = 2e4")))
    assert belief.notes == ("controller.design_ke: 20000 N/mm is above 1000 N/mm (as stiff as "
                            "metal on metal); N/m typed as N/mm? 20000 N/m = 20 N/mm",)
    out = tmp_path / "slip"
    assert main(["run", str(_doc(tmp_path, SLIP.replace("duration = 3.0", "duration = 1.0"))),
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"hyforce: note: {KE_NOTE}", f"hyforce: note: {BE_NOTE}"]
    assert json.loads((out / "summary.json").read_text())["notes"] == [KE_NOTE, BE_NOTE]


def test_a_surface_in_si_units_is_named_in_the_arms_refusal(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    """On the arm the 1 ms control period refuses it (before building): the refusal names the
    slip."""
    arm = SLIP.replace('kind = "reduced"', 'kind = "arm"')
    with pytest.raises(InputError) as e:
        load(_doc(tmp_path, arm))
    assert e.value.field == "arm.control_period"
    assert e.value.message.endswith(
        "; is the surface in SI units? environment.ke = 10000 N/mm (N/m typed as N/mm? 10 N/mm), "
        "environment.be = 300 N*s/mm (N*s/m typed as N*s/mm? 0.3 N*s/mm)")
    assert main(["run", str(_doc(tmp_path, arm)), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("hyforce: error: arm.control_period: ") and "SI units" in err[-1]
    assert not (tmp_path / "o").exists()
