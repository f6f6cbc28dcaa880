"""Issue 3 acceptance: the arm along the normal against the reduced model, same controller.

`hyforce compare` semantics: both plants at the arm's control period, same sensor. Bounds:
max |dx1| <= 1 % of fd/ke, force error <= 2 % of fd outside 5 ms of events, equal switch and
bounce counts, switch times within 1 ms."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.cli import main
from hyforce_mj.scenario import load
from hyforce_mj.studies.compare import compare

ARM = Path(__file__).resolve().parents[1] / "scenarios/arm_nominal.toml"

CASES = {
    "nominal": {},
    "ke5": {"environment": {"ke": 5.0}},
    "ke25": {"environment": {"ke": 25.0}},
    "ke50": {"environment": {"ke": 50.0}},
    "tilt30": {"arm": {"plate_normal": [0.5, 0.0, 0.8660254037844386]}},
    "ur5": {"arm": {"robot": "ur5", "plate_position": [450.0, 100.0, 250.0]}},
}


def _scenario(changes: dict) -> object:
    sc = load(ARM)
    ch = {k: dict(v) for k, v in changes.items()}
    if "environment" in ch:  # gamma1 = 0.61 is the nominal pick; others use the design's
        ch["controller"] = {"gamma1": None}
    ch.setdefault("run", {})["duration"] = 3.0
    raw = json.loads(json.dumps(sc.raw))
    for sec, vals in ch.items():
        for k, v in vals.items():
            if v is None:
                raw.get(sec, {}).pop(k, None)
            else:
                raw.setdefault(sec, {})[k] = v
    from hyforce_mj.scenario import from_dict

    return from_dict(raw, name=sc.name)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_arm_matches_reduced(case: str) -> None:
    r = compare(_scenario(CASES[case]))
    assert r["switches"]["arm"] == r["switches"]["reduced"] == 1
    assert r["bounces"]["arm"] == r["bounces"]["reduced"] == 0
    assert r["contacts"]["arm"] == r["contacts"]["reduced"] == 1
    assert r["max_dx_rel"] <= 0.01, r["max_dx_rel"]
    assert r["force_err_rel"] <= 0.02, r["force_err_rel"]
    assert r["switch_time_diff_max"] <= 1e-3 + 1e-12
    arm = r["arm"]
    assert arm["saturated_steps"] == 0
    assert arm["max_tangential_drift_mm"] < 1e-3 and arm["max_orientation_drift_rad"] < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["discontinuous_bounce", "arm_nominal", "arm_soft", "arm_stiff",
                                  "arm_very_stiff", "arm_tilted", "arm_ur5", "fig8_ke25",
                                  "arm_natural_mass", "arm_noisy"])
def test_every_shipped_scenario_compares(name: str) -> None:
    """`hyforce compare` on the shipped files as a user runs them (the bounce row's switches
    fall on different samples on the two plants: rows are aligned by instant, not index)."""
    path = ARM.parent / f"{name}.toml"
    dur = 4.5 if name == "discontinuous_bounce" else 3.0
    r = compare(load(path).with_values(run={"duration": dur}))
    assert r["switches"]["arm"] == r["switches"]["reduced"] >= 1
    assert r["bounces"]["arm"] == r["bounces"]["reduced"]
    assert r["switch_time_diff_max"] is not None and r["switch_time_diff_max"] <= 1e-3 + 1e-12
    assert r["samples"] == round(dur / r["sample_time"]) + 1  # every instant, once
    if name not in ("discontinuous_bounce", "arm_natural_mass", "arm_noisy"):
        assert r["max_dx_rel"] <= 0.01 and r["force_err_rel"] <= 0.02, r


def test_rows_are_aligned_by_instant() -> None:
    """A jump's two rows at one instant count once (the later, post-jump row)."""
    from hyforce_mj.studies.compare import _on_grid

    k, rows = _on_grid(np.array([[0.0, 0, 1.0], [1e-3, 0, 2.0], [1e-3, 1, 2.0], [2e-3, 1, 3.0]]),
                       1e-3)
    assert k.tolist() == [0, 1, 2] and rows[:, 1].tolist() == [0, 1, 1]


@pytest.mark.slow
def test_bouncing_case_bounces_on_both() -> None:
    """Discontinuous law, ke = 50 N/mm, start 5 mm away: the reduced model bounces twice."""
    sc = _scenario({"environment": {"ke": 50.0}, "controller": {"law": "discontinuous"},
                    "initial": {"x1": -5.0}})
    sc = sc.with_values(run={"duration": 4.5})
    r = compare(sc)
    assert r["bounces"]["reduced"] >= 1
    assert r["bounces"]["arm"] == r["bounces"]["reduced"]
    assert r["switches"]["arm"] == r["switches"]["reduced"]
    assert r["switch_time_diff_max"] <= 1e-3 + 1e-12


#: the JSON object of ``hyforce compare --json`` (the dict compare returned before 0.x)
COMPARE_KEYS = ["scenario", "ke", "fd", "sample_time", "samples", "max_dx", "max_dx_rel",
                "force_err", "force_err_rel", "event_window", "switches", "bounces",
                "contacts", "switch_times", "switch_time_diff_max", "impact_velocity",
                "termination", "plant_mass", "arm", "sensor"]


def test_compare_result_is_typed_and_keeps_the_dict() -> None:
    """CompareResult of two identical sampled reduced runs (no arm): every difference 0, the
    counts the run's own; ``to_dict`` is the old dict key for key, ``res[key]`` still works."""
    import hyforce_mj as hy
    from hyforce_mj.loop.run import run
    from hyforce_mj.studies.compare import CompareResult, agreement

    sc = load(ARM).with_values(plant={"kind": "reduced"}, run={"duration": 1.0})
    a, b = (run(sc, plant="reduced", period=1e-3) for _ in range(2))
    res = agreement(a, b)
    assert isinstance(res, CompareResult) and hy.CompareResult is CompareResult
    assert "CompareResult" in hy.__all__
    assert list(res.to_dict()) == COMPARE_KEYS
    assert (res.max_dx, res.force_err, res.samples) == (0.0, 0.0, 1001)
    assert res.switches == {"reduced": a.metrics.switches, "arm": a.metrics.switches} \
        and a.metrics.switches == 1
    assert res.switch_time_diff_max == 0.0 and res.arm == {}
    for k in COMPARE_KEYS:
        assert res[k] == res.to_dict()[k] == getattr(res, k) and k in res
    assert "nope" not in res
    with pytest.raises(KeyError):
        res["nope"]


def test_compare_cli_json_keys(tmp_path: Path, capsys) -> None:
    assert main(["compare", str(ARM), "--duration", "1.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert list(d) == COMPARE_KEYS
    for k in ("max_dx_rel", "force_err_rel", "switches", "bounces", "switch_time_diff_max"):
        assert k in d
    assert set(d["switches"]) == {"reduced", "arm"} and set(d["bounces"]) == {"reduced", "arm"}


@pytest.mark.slow
def test_arm_run_summary_has_arm_keys(tmp_path: Path, capsys) -> None:
    assert main(["run", str(ARM), "--out", str(tmp_path / "a"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for k in ("switches", "bounces", "contacts", "impact_velocity", "final_position",
              "termination", "max_tangential_drift_mm", "max_orientation_drift_rad",
              "peak_torque_ratio"):
        assert k in s
    assert s["plant"] == "arm" and s["switches"] == 1 and s["bounces"] == 0
    assert s["final_position"] == pytest.approx(0.5, abs=5e-3)
    assert len(s["peak_torque_ratio"]) == 7 and max(s["peak_torque_ratio"]) < 1.0


@pytest.mark.slow
def test_arm_run_is_bit_reproducible(tmp_path: Path) -> None:
    sc = str(ARM)
    for d in ("a", "b"):
        assert main(["run", sc, "--out", str(tmp_path / d)]) == 0
    assert (tmp_path / "a/trajectory.csv").read_bytes() == (tmp_path / "b/trajectory.csv").read_bytes()


def test_calibrate_cli(capsys) -> None:
    assert main(["calibrate", "--ke", "25", "--be", "0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("ke_target", "ke_identified", "ke_error", "be_target", "be_identified",
              "be_error", "timestep"):
        assert k in d
    assert abs(d["ke_error"]) < 0.01 and abs(d["be_error"]) < 0.01
    assert d["timestep"] == 2.5e-4
    assert main(["calibrate", "--ke", "25", "--be", "0.3", "--robot", "kuka"]) == 2
    assert "valid: panda, ur5" in capsys.readouterr().err


def test_arm_timestep_too_large_for_stiffness_is_refused() -> None:
    from hyforce_mj.errors import InputError
    from hyforce_mj.loop.run import run

    sc = load(ARM).with_values(environment={"ke": 500.0}, controller={"gamma1": None},
                               arm={"timestep": 0.002, "control_period": 0.002},
                               initial={"x1": -0.01})
    with pytest.raises(InputError) as e:
        run(sc)
    assert e.value.field == "arm.timestep" and "use <=" in str(e.value)
    ok = float(str(e.value).rsplit("use <= ", 1)[1].split(" s")[0])
    assert 8e-4 < ok < 1e-3  # measured 8.85e-4 s = 0.3 / sqrt(5e5 N/m / 4.36 kg)


def test_compare_says_the_noise_both_plants_had(capsys) -> None:
    """arm_noisy: sigma = 0.5 N at the 1 ms control period on both plants, in the JSON and in
    the printed report (issue 25.2)."""
    r = compare(load(ARM.parent / "arm_noisy.toml").with_values(run={"duration": 0.5}))
    s = r["sensor"]
    assert (s["force_std"], s["sample_time"], s["stages"]) == (0.5, 1e-3, ["noise"])
    assert s["text"] == "sensor: sigma 0.5 N, every 1 ms"
    assert main(["compare", str(ARM.parent / "arm_noisy.toml"), "--duration", "0.5"]) == 0
    assert "  sensor: sigma 0.5 N, every 1 ms\n" in capsys.readouterr().out
