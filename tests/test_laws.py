"""The law comparison (issue 13, item 4): hyforce_mj.studies.laws and the ``hyforce laws`` verb."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.loop.run import RunResult
from hyforce_mj.sim.trajectory import Solution, Trace
from hyforce_mj.studies.laws import LawsParams, law_scenario, metrics, study

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def nominal() -> hy.Scenario:
    return hy.load(ROOT / "scenarios" / "paper_nominal.toml").with_values(run={"duration": 3.0})


@pytest.fixture(scope="module")
def table(nominal: hy.Scenario) -> dict[str, dict]:
    res = study(nominal, LawsParams())
    return {r["law"]: r for r in res.table}


def test_band_and_rms_definition_by_hand(nominal: hy.Scenario) -> None:
    """fc = 0, 5.3, 5.1, 4.9, 5.0 N at t = 0..4 s, fd = 5 N, band 0.25 N: in the band from
    t = 2 s on; rms after over time (trapezoids on t = 2, 3, 4 s):
    sqrt(((0.01 + 0.01)/2 + (0.01 + 0)/2) / 2); peak 5.3, overshoot 0.3."""
    tr = Trace()
    for t, x1, fc in ((0, -1.0, 0.0), (1, 0.53, 5.3), (2, 0.51, 5.1), (3, 0.49, 4.9), (4, 0.5, 5.0)):
        tr.add(float(t), 0, x1, 0.0, fc, fc, 1, 0.0)
    res = RunResult(nominal, Solution(tr, [], [], "time"), "reduced", 0.0)
    m = metrics(res, 5.0)
    assert m["t_band"] == 2.0
    assert m["rms_after"] == pytest.approx(math.sqrt(0.015 / 2), rel=1e-12)
    assert m["peak_force"] == 5.3 and m["overshoot"] == pytest.approx(0.3, abs=1e-12)
    tr2 = Trace()
    tr2.add(0.0, 0, 0.5, 0.0, 5.0, 5.0, 1, 0.0)
    tr2.add(1.0, 0, 0.6, 0.0, 6.0, 6.0, 1, 0.0)  # out of the band at the end: never settled
    m2 = metrics(RunResult(nominal, Solution(tr2, [], [], "time"), "reduced", 0.0), 5.0)
    assert m2["t_band"] is None and m2["rms_after"] is None


def test_nominal_table(table: dict[str, dict]) -> None:
    assert list(table) == ["hybrid", "discontinuous", "threshold", "impedance", "guarded", "spott"]
    h = table["hybrid"]
    assert h["impact_velocity"] == pytest.approx(2.5476816, abs=1e-6)  # README: 2.548 mm/s
    assert (h["switches"], h["bounces"], h["false_detections"]) == (1, 0, 0)
    assert h["overshoot"] == pytest.approx(h["peak_force"] - 5.0, abs=1e-12) and h["overshoot"] > 0
    assert 0.5 < h["t_band"] < 3.0 and h["rms_after"] < 0.25
    # hybrid and threshold (gamma = gamma2) take the same path without noise
    assert table["threshold"]["peak_force"] == h["peak_force"]
    imp = table["impedance"]
    assert (imp["switches"], imp["bounces"]) == (0, 1)
    assert imp["impact_velocity"] == pytest.approx(3.406, abs=1e-3)
    # guarded move: stops at fd and holds; the hold's closed form fc_switch + v*(ke/kv - be)
    # with v < 2 mm/s at the switch: above the band (5.25 N), so never "in band"
    g = table["guarded"]
    assert g["switches"] == 1 and g["bounces"] == 0
    assert 5.25 < g["peak_force"] < 5.0 + 2.0 * (10.0 / 20.0 - 0.3)
    assert g["t_band"] is None and g["rms_after"] is None
    # Spott et al.: detects at e = -x1 <= phi1 = 0.05 mm, i.e. before the contact: one
    # (intended) false detection by the definition
    s = table["spott"]
    assert (s["switches"], s["bounces"], s["false_detections"]) == (3, 0, 1)
    assert abs(s["peak_force"] - 5.0) < 0.3 and s["t_band"] is not None


def test_spott_detects_at_phi1(nominal: hy.Scenario) -> None:
    res = hy.run(law_scenario(nominal, "spott"))
    first = res.jumps[0]
    assert (first.q_from, first.q_to, first.signal) == (0, 1, "x1")
    assert first.value == pytest.approx(-0.05, abs=1e-12)
    assert res.modes == ("approach", "hold", "tighten", "loosen")


def test_noise_rows_match_the_montecarlo(nominal: hy.Scenario) -> None:
    """Same seeds as ``hyforce montecarlo`` (run_seed(seed, 0, i)): the switch counts agree
    with that independent implementation of the noisy runs."""
    sc = nominal.with_values(run={"duration": 2.0})
    res = study(sc, LawsParams(laws=("hybrid", "threshold"), sigma=0.5, runs=2, seed=0))
    mc = hy.montecarlo(sc, hy.MCParams(sigma=(0.5,), runs=2, laws=("hybrid", "threshold"),
                                       seed=0), workers=1)
    for row, ref in zip(res.table, mc.rows, strict=True):
        assert row["law"] == ref["law"] and row["runs"] == 2
        assert row["switches"] == ref["switches_mean"]
    assert [r["seed"] for r in res.records["hybrid"]] == [r["seed"] for r in res.records["threshold"]]


def test_montecarlo_takes_the_shipped_laws(nominal: hy.Scenario) -> None:
    """``hyforce montecarlo --laws guarded,spott``: the same runs as the law study's noisy
    rows (same seeds), and an unknown law is refused naming montecarlo.laws."""
    sc = nominal.with_values(run={"duration": 2.0})
    mc = hy.montecarlo(sc, hy.MCParams(sigma=(0.5,), runs=2, laws=("guarded", "spott"), seed=0),
                       workers=1)
    res = study(sc, LawsParams(laws=("guarded", "spott"), sigma=0.5, runs=2, seed=0))
    for row, ref in zip(res.table, mc.rows, strict=True):
        assert row["law"] == ref["law"] and row["switches"] == ref["switches_mean"]
        assert row["false_detections"] == ref["false_detections_mean"]
    assert mc.rows[1]["false_detections_mean"] == 1.0  # spott detects 0.05 mm early
    with pytest.raises(hy.InputError) as e:
        hy.MCParams(sigma=(0.5,), runs=1, laws=("bogus",))
    assert e.value.field == "montecarlo.laws"


def test_a_toml_law_and_the_arm(nominal: hy.Scenario, tmp_path: Path) -> None:
    law = ROOT / "scenarios" / "law_guarded.toml"
    res = study(nominal.with_values(run={"duration": 1.5}),
                LawsParams(laws=(str(law), "hybrid"), plant="arm"))
    rows = {r["law"]: r for r in res.table}
    assert set(rows) == {"law_guarded", "hybrid"} and rows["hybrid"]["plant"] == "arm"
    assert rows["hybrid"]["switches"] == 1 and rows["law_guarded"]["switches"] == 1
    red = study(nominal.with_values(run={"duration": 1.5}), LawsParams(laws=(str(law),)))
    # the arm's guarded move against the exact reduced model: the same peak within 1 %
    assert rows["law_guarded"]["peak_force"] == pytest.approx(
        list(red.table)[0]["peak_force"], rel=1e-2)


def test_cli_writes_the_table_and_refuses_bad_flags(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text((ROOT / "scenarios" / "paper_nominal.toml").read_text()
                  .replace("duration = 10.0", "duration = 2.0"))
    out = tmp_path / "laws"
    assert main(["laws", str(sc), "--laws", "hybrid,guarded", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".hyforce-files.json", "laws.csv",
                                                     "laws.json", "laws.md", "laws.png"]
    csv = (out / "laws.csv").read_text().splitlines()
    assert csv[0].startswith("law,plant,sigma,runs,impact_velocity,peak_force,overshoot")
    assert len(csv) == 3 and csv[1].startswith("hybrid,reduced,0.0,1,")
    assert (out / "laws.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["laws", str(sc), "--laws", "hybrid,bogus", "--out", str(out)]) == 2
    assert "--laws" in capsys.readouterr().err
    assert main(["laws", str(sc), "--noise", "0.5", "--out", str(out)]) == 2
    assert "--runs" in capsys.readouterr().err
    assert np.isfinite(float(csv[1].split(",")[5]))


NOISY_SENSOR = {"lowpass_hz": 50.0, "delay": 2}  #: the newcomer's [sensor] (issue 25 item 2)


def test_the_scenarios_noise_and_sensor_are_what_the_study_says(nominal: hy.Scenario,
                                                                 tmp_path: Path) -> None:
    """Without --noise the scenario's own sigma = 0.5 N, low-pass and delay act: laws.json,
    laws.md and the figure's title say so (never "no noise"), the rows' sigma is the
    scenario's, and the rms after is that of the scenario's own run (and not the
    noise-free one's)."""
    from hyforce_mj.studies.laws import title, write

    sc = nominal.with_values(noise={"force_std": 0.5, "sample_time": 1e-3, "seed": 1},
                             sensor=NOISY_SENSOR)
    res = study(sc, LawsParams(laws=("hybrid", "threshold")))
    clean = study(nominal, LawsParams(laws=("hybrid", "threshold")))
    s = res.to_dict()["sensor"]
    assert (s["force_std"], s["sample_time"], s["lowpass_hz"], s["delay"]) == \
        (sc.noise.force_std, sc.noise.sample_time, sc.sensor.lowpass_hz, sc.sensor.delay)
    assert s["stages"] == ["noise", "lowpass", "delay"]
    line = "sensor: sigma 0.5 N, low-pass 50 Hz, delay 2 samples (2 ms), every 1 ms"
    assert s["text"] == line and line in res.markdown and line in title(res)
    assert "no noise" not in res.markdown and res.to_dict()["noise_source"] == "scenario"
    assert [r["sigma"] for r in res.table] == [0.5, 0.5]
    # the rms claimed is the rms of the scenario's own (noisy, filtered, delayed) run
    own = metrics(hy.run(law_scenario(sc, "hybrid")), sc.fd)
    row = next(iter(res.table))
    assert row["rms_after"] == own["rms_after"] and row["switches"] == own["switches"]
    quiet = next(iter(clean.table))
    assert row["rms_after"] > 2 * quiet["rms_after"]  # 0.096 N against 0.042 N noise-free (3 s)
    assert quiet["sigma"] == 0.0 and "no noise" in clean.markdown
    assert clean.sensor["text"] == "sensor: exact (continuous, noise-free)"
    files = write(res, tmp_path / "laws")
    on_disk = json.loads(files[2].read_text())
    assert on_disk["sensor"] == s and line in files[1].read_text()


def test_noise_flag_keeps_the_sensor_stages_in_every_output(nominal: hy.Scenario) -> None:
    """--noise 0.5 --runs 2 on a scenario with a low-pass and a delay: the stages acted
    (fm of the first run is the low-passed, delayed noisy force) and are recorded."""
    sc = nominal.with_values(run={"duration": 2.0}, noise={"sample_time": 1e-3},
                             sensor=NOISY_SENSOR)
    res = study(sc, LawsParams(laws=("hybrid",), sigma=0.5, runs=2, seed=3))
    s = res.sensor
    assert (s["force_std"], s["lowpass_hz"], s["delay"]) == (0.5, 50.0, 2)
    assert res.to_dict()["noise_source"] == "params"
    assert "force noise sigma = 0.5 N, 2 seeded runs per law (mean)" in res.markdown
    assert "low-pass 50 Hz, delay 2 samples (2 ms)" in res.markdown
    assert "low-pass 50 Hz" in json.dumps(res.to_dict())



def test_lawset_names_refusals_and_notes(nominal: hy.Scenario, tmp_path: Path) -> None:
    """The study laws: 'affine' is a scenario's own affine law (refused on a built-in one,
    naming the field), two law files of one stem are refused, and a law file's note lists
    exactly its unused keys that differ from the scenario (given, or the default)."""
    from hyforce_mj.studies.lawset import check_laws, unused, with_law

    with pytest.raises(hy.InputError) as e:
        with_law(nominal.raw, "affine", field="montecarlo.laws")
    assert e.value.field == "montecarlo.laws" and "'hybrid'" in e.value.message
    with pytest.raises(hy.InputError) as e:
        check_laws(("a/x.toml", "b/x.toml"), "sweep.laws")
    assert e.value.field == "sweep.laws"
    with pytest.raises(hy.InputError) as e:
        check_laws(("hybrid", "pid"), "basin.laws")
    assert e.value.field == "basin.laws" and "'pid'" in e.value.message
    doc = {"controller": {"law": "hybrid", "design": "auto", "fd": 9.0},
           "environment": {"ke": 20.0, "be": 0.3}, "noise": {"force_std": 0.0},
           "run": {"output_dt": 0.001, "duration": 3.0}, "initial": {"q": 1, "x1": -1.0}}
    assert unused(nominal, doc, "f.toml") == (
        "law file f.toml: only its [controller] and initial.q are used; not used (the study "
        "scenario's values apply): environment.ke = 20.0 (scenario: 10.0)")
    doc["environment"]["ke"] = 10
    assert unused(nominal, doc, "f.toml") is None


def test_laws_on_an_affine_scenario(tmp_path: Path) -> None:
    """``hyforce laws`` on an affine scenario: its own law and the shipped affine laws by
    default; the three-mode law (approach, land, force) ends in the band without bouncing
    or detecting early."""
    sc = hy.load(ROOT / "tests" / "data" / "softland.toml")
    res = study(sc, LawsParams())
    rows = {r["law"]: r for r in res.table}
    assert list(rows) == ["affine", "impedance", "guarded", "spott"]
    own = rows["affine"]
    assert own["switches"] == 2 and own["bounces"] == 0 and own["false_detections"] == 0
    assert own["t_band"] is not None and own["impact_velocity"] == pytest.approx(5.0, rel=1e-3)
