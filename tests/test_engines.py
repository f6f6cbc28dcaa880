"""``hyforce engines``: one scenario on every engine, one table (issue 23 item 2).

The reduced/MuJoCo pair must be exactly what ``compare`` measures (the same alignment), each
engine's row must be its own run's metrics, and the engine list is validated by name."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.cli import main
from hyforce_mj.errors import InputError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import load
from hyforce_mj.studies import engines as eng
from hyforce_mj.studies.compare import compare

ARM = Path(__file__).resolve().parents[1] / "scenarios/arm_nominal.toml"


@pytest.mark.slow
def test_reduced_mujoco_pair_is_compare_and_within_one_percent(tmp_path: Path) -> None:
    res = eng.engines(ARM, ("reduced", "mujoco"), duration=1.5)
    ref = compare(ARM, duration=1.5)
    p = res.pair("mujoco", "reduced")
    assert p["max_dx"] == pytest.approx(ref.max_dx, rel=1e-12)
    assert p["force_err"] == pytest.approx(ref.force_err, rel=1e-12)
    assert p["max_dx_rel"] < 0.01 and p["force_err_rel"] < 0.02
    assert p["switch_time_diff_max"] < 1e-3
    arm = run(load(ARM).with_values(run={"duration": 1.5}, plant={"kind": "arm"}), plant="arm")
    row = res.runs["mujoco"]
    assert row.switch_times == list(arm.metrics.switch_times)
    assert row.peak_force == pytest.approx(float(np.max(arm.fc)), rel=1e-12)
    assert row.final_force == pytest.approx(arm.metrics.final_force, rel=1e-12)
    assert row.impact_velocity == pytest.approx(arm.metrics.impact_velocity, rel=1e-12)
    assert res.runs["reduced"].inner_loop is None and row.wall_per_sim_s > 0
    # the CLI writes both files and prints the same JSON
    out = tmp_path / "e"
    assert main(["engines", str(ARM), "--engines", "reduced,mujoco", "--duration", "1.5",
                 "--out", str(out)]) == 0
    data = json.loads((out / "engines.json").read_text())
    assert data[0]["pairs"][0]["max_dx"] == pytest.approx(p["max_dx"], rel=1e-12)
    assert "| reduced / mujoco |" in (out / "engines.md").read_text()


def test_engine_names_checked() -> None:
    with pytest.raises(InputError, match="unknown engine 'bullet'"):
        eng.check_engines(("reduced", "bullet"))
    with pytest.raises(InputError, match="given twice"):
        eng.check_engines(("reduced", "reduced"))
    with pytest.raises(InputError, match="at least two"):
        eng.check_engines(("mujoco",))
    assert main(["engines", str(ARM), "--engines", "reduced,bullet"]) == 2


def test_missing_engine_named_with_its_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(eng.importlib.util, "find_spec",
                        lambda name, *a: None if name == "pydrake" else real(name, *a))
    assert eng.available("drake") == 'drake is not installed (pip install ".[drake]")'
    with pytest.raises(InputError, match=r'pip install "\.\[drake\]"'):
        eng.check_engines(("reduced", "drake"))


HC_ARM = """
[plant]
kind = "arm"
mass = 1.0
[environment]
model = "hunt_crossley"
ke = 10.0
dissipation = 0.06
[controller]
law = "hybrid"
design = "auto"
design_be = 0.3
fd = 5.0
kp = 2.0
kd = 0.5
[initial]
x1 = -1.0
[run]
duration = 1.5
[arm]
engine = "drake"
"""


@pytest.mark.drake
@pytest.mark.slow
def test_three_engines_on_the_nominal_case() -> None:
    """The Drake arm against the reduced model and against MuJoCo, within 1 % of fd/ke."""
    pytest.importorskip("pydrake")
    res = eng.engines(ARM, duration=1.5)
    assert list(res.runs) == ["reduced", "mujoco", "drake"] and res.missing == {}
    for a, b in (("reduced", "drake"), ("mujoco", "drake"), ("reduced", "mujoco")):
        p = res.pair(a, b)
        assert p["max_dx_rel"] < 0.01 and p["force_err_rel"] < 0.02, (a, b, p)
        assert p["switch_time_diff_max"] < 1e-6
    assert res.runs["drake"].switches == res.runs["mujoco"].switches == 1
    assert res.runs["drake"].impact_velocity == pytest.approx(
        res.runs["reduced"].impact_velocity, rel=1e-3)


@pytest.mark.drake
@pytest.mark.slow
def test_hunt_crossley_on_the_drake_arm_follows_the_reduced_model(tmp_path: Path) -> None:
    """Drake's native Hunt-Crossley contact under the OSC against the reduced model's own
    Hunt-Crossley integrator (solve_ivp); MuJoCo is left out with the reason."""
    pytest.importorskip("pydrake")
    f = tmp_path / "hc_drake.toml"
    f.write_text(HC_ARM)
    res = eng.engines(f)
    assert "mujoco" in res.missing and "no Hunt-Crossley" in res.missing["mujoco"]
    p = res.pair("reduced", "drake")
    assert p["max_dx_rel"] < 0.01 and p["force_err_rel"] < 0.01
    assert p["switch_time_diff_max"] < 1e-6
    assert res.runs["drake"].bounces == 0 and res.runs["drake"].switches == 1
    with pytest.raises(InputError, match="mujoco cannot run this scenario"):
        eng.engines(f, ("reduced", "mujoco"))


@pytest.mark.slow
def test_each_engine_runs_its_own_engine_whatever_the_file_says(tmp_path: Path) -> None:
    """A scenario naming arm.engine = "drake" still runs MuJoCo on the mujoco row (the row's
    engine is set, not inherited); with Drake missing, a Hunt-Crossley scenario has fewer than
    two engines here and says so."""
    text = ARM.read_text().replace('robot = "panda"', 'robot = "panda"\nengine = "drake"')
    f = tmp_path / "drake_named.toml"
    f.write_text(text)
    res = eng.engines(f, ("reduced", "mujoco"), duration=1.0)
    ref = eng.engines(ARM, ("reduced", "mujoco"), duration=1.0)
    assert res.runs["mujoco"].peak_force == ref.runs["mujoco"].peak_force  # MuJoCo's, exactly
    assert res.pair("reduced", "mujoco")["max_dx"] == ref.pair("reduced", "mujoco")["max_dx"]


def test_fewer_than_two_engines_is_refused(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(eng.importlib.util, "find_spec",
                        lambda name, *a: None if name == "pydrake" else real(name, *a))
    f = tmp_path / "hc.toml"
    f.write_text(HC_ARM)
    with pytest.raises(InputError, match="fewer than two engines can run this scenario"):
        eng.engines(f)
