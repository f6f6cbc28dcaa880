"""Force-noise Monte Carlo: hysteresis vs threshold switching, seeds, journal. Units: N, mm, s."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.cli import main
from hyforce_mj.studies.montecarlo import MCTask, one_run, run_seed

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
AFFINE_HC = ROOT / "scenarios" / "affine_hybrid.toml"  # the paper's Hc written as affine data
SOFTLAND = ROOT / "tests" / "data" / "softland.toml"  # a three-mode law: approach, land, force
RUNS = 8


@pytest.fixture(scope="module")
def sc():
    return hy.load(NOMINAL)


@pytest.fixture(scope="module")
def mc(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    params = hy.MCParams(sigma=(0.5,), runs=RUNS, laws=("hybrid", "threshold"), seed=7,
                         sample_time=1e-3)
    res = hy.montecarlo(sc.with_values(run={"duration": 5.0}), params, out, workers=2)
    return out, params, {r["law"]: r for r in res.rows}


@pytest.mark.slow
def test_hysteresis_switches_far_less_than_threshold(mc):
    out, _, rows = mc
    h, t = rows["hybrid"], rows["threshold"]
    assert h["runs"] == t["runs"] == RUNS
    assert h["bounce_rate"] == 0.0 and h["failed"] == 0
    assert h["false_detections_mean"] == 0.0
    # measured (seed 7, 8 runs of 5 s): hybrid 3.0 switches/run (max 5), threshold 13.25
    # (ratio 4.4; 20 runs of 10 s, seed 0: 1.8 vs 14.3)
    assert t["switches_mean"] >= 3.0 * h["switches_mean"]
    assert h["switches_max"] <= 8
    # both settle at the force set-point fd = 5 N, x1F = 0.5 mm
    for r in (h, t):
        assert r["final_q1_rate"] == 1.0
        assert r["final_fc_mean"] == pytest.approx(5.0, abs=0.3)
        assert r["final_x1_mean"] == pytest.approx(0.5, abs=0.03)
        assert 0.0 < r["rms_error_mean"] < 0.5
    rows_csv = list(csv.DictReader((out / "montecarlo.csv").open()))
    assert [r["law"] for r in rows_csv] == ["hybrid", "threshold"]
    assert float(rows_csv[0]["switches_mean"]) == h["switches_mean"]
    assert "| hybrid | 0.5 | 8 | 0 |" in (out / "montecarlo.md").read_text()


@pytest.mark.slow
def test_seeds_reproduce_runs(sc, mc):
    out, params, _ = mc
    journal = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()[1:]]
    recs = {r["key"]: r["data"] for r in journal}
    assert len(recs) == 2 * RUNS
    base = sc.with_values(run={"duration": 5.0})
    t = MCTask(base, "hybrid", 0, 3, params)
    again = one_run(t)
    assert again == recs[t.key]  # bit for bit (floats round-trip through JSON)
    assert again["seed"] == run_seed(7, 0, 3)
    seeds = {run_seed(7, s, i) for s in range(3) for i in range(50)}
    assert len(seeds) == 150 and run_seed(8, 0, 3) != run_seed(7, 0, 3)
    other = one_run(MCTask(base, "hybrid", 0, 3,
                           hy.MCParams(sigma=(0.5,), runs=RUNS, seed=8)))
    assert other["rms_error"] != again["rms_error"]


def test_resume_and_refuse(sc, tmp_path):
    raw_sc = sc.with_values(run={"duration": 2.0})
    params = hy.MCParams(sigma=(1.0,), runs=2, laws=("hybrid",), seed=1)
    mem = hy.montecarlo(raw_sc, params, workers=1)  # in memory: the same table
    hy.montecarlo(raw_sc, params, tmp_path, workers=1)
    first = (tmp_path / "montecarlo.csv").read_bytes()
    j = tmp_path / "journal.jsonl"
    lines = j.read_text().splitlines(keepends=True)
    j.write_text("".join(lines[:-1]) + lines[-1][:20])  # drop one record, leave a partial line
    res = hy.montecarlo(raw_sc, params, tmp_path, workers=1)
    assert res.computed == 1
    assert (tmp_path / "montecarlo.csv").read_bytes() == first == mem.table.to_csv().encode()
    with pytest.raises(hy.InputError) as e:
        hy.montecarlo(raw_sc, hy.MCParams(sigma=(1.0,), runs=3, laws=("hybrid",), seed=1),
                      tmp_path, workers=1)
    assert e.value.field == "montecarlo.out"


@pytest.mark.parametrize(("kw", "field"), [
    ({"sigma": ()}, "montecarlo.sigma"), ({"sigma": (-1.0,)}, "montecarlo.sigma"),
    ({"runs": 0}, "montecarlo.runs"), ({"seed": -1}, "montecarlo.seed"),
    ({"laws": ("pid",)}, "montecarlo.laws"), ({"sample_time": 0.0}, "montecarlo.sample_time"),
])
def test_bad_params_name_the_field(kw: dict, field: str) -> None:
    with pytest.raises(hy.InputError) as e:
        hy.MCParams(**({"sigma": (0.5,), "runs": 2} | kw))
    assert e.value.field == field


def test_cli_reports_flags(capsys) -> None:
    for args, flag in ((["--runs", "0"], "--runs"), (["--runs", "2", "--seed", "-3"], "--seed"),
                       (["--runs", "2", "--laws", "pid"], "--laws")):
        rc = main(["montecarlo", str(NOMINAL), "--sigma", "0.5", "--out", "unused", *args])
        err = capsys.readouterr().err
        assert rc == 2 and err.startswith(f"hyforce: error: {flag}: ") and err.count("\n") == 1


# ----------------------------------------------------------------------------- surface box
@pytest.mark.slow
def test_surface_box_draws_the_truth_and_keeps_the_design(sc, tmp_path) -> None:
    """--ke 5:20 --be 0.2:0.4: each run's true (ke, be) is the documented uniform draw, the
    controller keeps the nominal design (belief ke = 10), and the force law's equilibrium
    fc = fd (any ke) puts the final x1 at fd/ke_true."""
    import numpy as np

    from hyforce_mj.studies.montecarlo import surface

    params = hy.MCParams(sigma=(0.0,), runs=4, laws=("hybrid",), seed=5,
                         ke_range=(5.0, 20.0), be_range=(0.2, 0.4))
    short = sc.with_values(run={"duration": 6.0})
    res = hy.montecarlo(short, params, tmp_path, workers=1)
    surf = res.meta["surfaces"]
    assert [s["run"] for s in surf] == [0, 1, 2, 3]
    for s in surf:
        ss = np.random.SeedSequence(entropy=5, spawn_key=(0, s["run"], 1))
        w = np.random.Generator(np.random.PCG64(ss)).random(2)
        assert (s["ke"], s["be"]) == (5.0 + 15.0 * w[0], 0.2 + 0.2 * w[1])
        assert (s["ke"], s["be"]) == surface(params, short, 0, s["run"])
        assert s["bounces"] == 0 and s["switches"] == 1
        rec = one_run(MCTask(short, "hybrid", 0, s["run"], params))
        assert rec["final_x1"] == pytest.approx(5.0 / s["ke"], rel=1e-6)
        assert rec["final_fc"] == pytest.approx(5.0, rel=1e-6)
    task_sc = hy.load(NOMINAL)  # the gains are those of ke = 10, not of the drawn surface
    from hyforce_mj.studies.montecarlo import task_scenario

    drawn = task_scenario(MCTask(short, "hybrid", 0, 0, params))
    assert drawn.controller.kf == task_sc.controller.kf
    assert drawn.environment.ke == surf[0]["ke"]
    assert "ke_range" not in hy.MCParams(sigma=(0.5,), runs=2).journal()


def test_surface_box_cli_flags(capsys, tmp_path) -> None:
    rc = main(["montecarlo", str(NOMINAL), "--sigma", "0", "--runs", "1", "--laws", "hybrid",
               "--ke", "20:5", "--out", str(tmp_path)])
    assert rc == 2 and "--ke" in capsys.readouterr().err


def test_time_rms_counts_time_not_rows() -> None:
    """A jump's two rows at one instant weigh nothing: the rows of a chattering run would
    otherwise pull the RMS towards the force at the switching instants."""
    from hyforce_mj.sim.trajectory import time_rms

    t = np.linspace(0.0, 1.0, 11)
    e = np.full(11, 0.3)
    assert time_rms(t, e) == pytest.approx(0.3, rel=1e-15)
    # a "jump" at t = 0.5: the same instant twice with a large error there
    t2, e2 = np.insert(t, 6, 0.5), np.insert(np.where(t == 0.5, 2.0, e), 6, 2.0)
    one = np.where(t == 0.5, 2.0, e)
    assert time_rms(t2, e2) == pytest.approx(time_rms(t, one), rel=1e-15)
    # by hand: e = 0, 1 at t = 0, 2: sqrt(((0 + 1)/2 * 2) / 2)
    assert time_rms(np.array([0.0, 2.0]), np.array([0.0, 1.0])) == pytest.approx(math.sqrt(0.5))
    assert math.isnan(time_rms(np.array([]), np.array([])))


def test_the_sensor_stages_are_recorded(sc, tmp_path) -> None:
    """montecarlo.json's ``sensor`` holds the scenario's [sensor] stages and x1 noise (they act
    in every run) with the rows' sigmas at the study's period; montecarlo.md says them."""
    noisy = sc.with_values(run={"duration": 1.0}, noise={"position_std": 0.001, "sample_time": 1e-3},
                           sensor={"lowpass_hz": 50.0, "delay": 2})
    params = hy.MCParams(sigma=(0.0, 0.5), runs=1, laws=("hybrid",), seed=1, sample_time=1e-3)
    res = hy.montecarlo(noisy, params, tmp_path / "mc", workers=1)
    s = json.loads((tmp_path / "mc" / "montecarlo.json").read_text())["sensor"]
    assert s == res.meta["sensor"]
    assert (s["force_std"], s["position_std"], s["lowpass_hz"], s["delay"], s["sample_time"]) \
        == ([0.0, 0.5], 0.001, 50.0, 2, 1e-3)
    line = ("sensor: sigma 0, 0.5 N (per row), x1 noise 0.001 mm, low-pass 50 Hz, "
            "delay 2 samples (2 ms), every 1 ms")
    assert s["text"] == line and line in (tmp_path / "mc" / "montecarlo.md").read_text()
    # the stages did act: the sigma = 0 run equals the scenario's own sampled run
    own = hy.run(noisy.with_values(noise={"seed": run_seed(1, 0, 0)}))
    rec = one_run(MCTask(noisy, "hybrid", 0, 0, params))
    assert rec["switches"] == own.metrics.switches and rec["final_fc"] == own.metrics.final_force


@pytest.mark.slow
def test_affine_encoding_of_hc_gives_the_builtin_rows(sc):
    """The paper's Hc as affine data, as a law file beside the built-in law and as the study
    scenario itself (its own law by default): the same rows, run by run the same switches
    and false detections, noise-free and at sigma = 1 N (where Hc switches and detects in
    free flight)."""
    short = sc.with_values(run={"duration": 3.0})
    params = hy.MCParams(sigma=(0.0, 1.0), runs=3, laws=("hybrid", str(AFFINE_HC)), seed=3)
    both = hy.montecarlo(short, params, workers=1)
    own = hy.montecarlo(hy.load(AFFINE_HC).with_values(run={"duration": 3.0}),
                        hy.MCParams(sigma=(0.0, 1.0), runs=3, seed=3), workers=1)
    rows = {(r["law"], r["sigma"]): r for r in both.rows + own.rows}
    assert set(rows) == {(law, s) for law in ("hybrid", "affine_hybrid", "affine")
                         for s in (0.0, 1.0)}
    for sigma in (0.0, 1.0):
        ref = {k: v for k, v in rows[("hybrid", sigma)].items() if k != "law"}
        for law in ("affine_hybrid", "affine"):
            assert {k: v for k, v in rows[(law, sigma)].items() if k != "law"} == ref
    assert rows[("hybrid", 0.0)]["switches_max"] == 1
    assert rows[("hybrid", 1.0)]["switches_mean"] > 2
    assert rows[("hybrid", 1.0)]["false_detections_mean"] > 0
    # of the file's other sections only its 10 s duration differs from the study's 3 s
    assert both.meta["notes"] == [f"law file {AFFINE_HC}: only its [controller] and initial.q "
                                  "are used; not used (the study scenario's values apply): "
                                  "run.duration = 10.0 (scenario: 3.0)"]


def test_three_mode_law_closed_form_end():
    """A three-mode law (start mode named "approach", force mode index 2): noise-free it
    switches approach -> land -> force, detects nothing early, never bounces and ends at
    the force loop's equilibrium x1 = fd/ke = 0.5 mm, fc = fd = 5 N, in its force mode."""
    res = hy.montecarlo(SOFTLAND, hy.MCParams(sigma=(0.0,), runs=1), workers=1)
    (row,) = res.rows
    assert row["law"] == "affine" and row["switches_max"] == 2
    assert row["false_detections_mean"] == 0 and row["bounce_rate"] == 0
    assert row["final_x1_mean"] == pytest.approx(0.5, abs=1e-9)
    assert row["final_fc_mean"] == pytest.approx(5.0, abs=1e-8)
    assert row["final_q1_rate"] == 1.0  # ends in mode 2, "force"


def test_cli_affine_laws_notes_and_refusals(tmp_path, capsys):
    """The CLI on an affine scenario (exit 0), a law file in --laws with its unused sections
    noted (.md, .json, printed), a changed law file refusing the old journal, and a bad law
    file refused in one line naming its field."""
    assert main(["montecarlo", str(SOFTLAND), "--sigma", "0", "--runs", "1",
                 "--out", str(tmp_path / "own")]) == 0
    capsys.readouterr()
    law = tmp_path / "soft.toml"
    law.write_text(SOFTLAND.read_text().replace("ke = 10.0", "ke = 20.0"))
    short = tmp_path / "nominal.toml"
    short.write_text(NOMINAL.read_text().replace("duration = 10.0", "duration = 2.0"))
    out = tmp_path / "mixed"
    cmd = ["montecarlo", str(short), "--sigma", "0.5", "--runs", "1", "--laws",
           f"hybrid,{law}", "--out", str(out)]
    assert main(cmd) == 0
    text = capsys.readouterr().out
    note = "environment.ke = 20.0 (scenario: 10.0)"
    assert note in text and note in (out / "montecarlo.md").read_text()
    meta = json.loads((out / "montecarlo.json").read_text())
    assert [r["law"] for r in meta["rows"]] == ["hybrid", "soft"] and note in meta["notes"][0]
    law.write_text(law.read_text().replace("const = -1.0", "const = -1.5"))
    assert main(cmd) == 2
    assert "--out" in capsys.readouterr().err
    law.write_text(SOFTLAND.read_text().replace("x2 = -20.0, const = 100.0", "x2 = nan"))
    assert main(cmd[:-1] + [str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hyforce: error: controller.mode[0].u.x2: must be finite, got nan (in the "
                   f"law file {law})"]
