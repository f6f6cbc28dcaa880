"""Stiffness sweep (Table I): design columns, verified boundaries, resume after SIGKILL,
worker/Dask parity. Units: N, mm, s."""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.cli import build_parser, main
from hyforce_mj.studies.sweep import PAPER, X0_STATUS
from hyforce_mj.studies.sweep_case import LAWS3, case_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
OLD = ROOT / "tests" / "data" / "sweep_c938db6"  # journal + tables written by main at c938db6
KE_ALL = (1.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)
KE_SMALL = (10.0, 50.0, 200.0)
KF_PAPER = {1: 432.9, 5: 80, 10: 40.04, 20: 20, 50: 8, 100: 4, 200: 2, 500: 0.8}


@pytest.fixture(scope="module")
def sc():
    return hy.load(NOMINAL)


@pytest.fixture(scope="module")
def full(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    res = hy.sweep(sc, hy.SweepParams(ke=KE_ALL), out, workers=2)
    return out, {(c["ke"], c["law"]): c for c in res.cases}, res


@pytest.fixture(scope="module")
def reference(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    hy.sweep(sc, hy.SweepParams(ke=KE_SMALL), out, workers=1)
    return out


@pytest.mark.slow
def test_design_columns_match_table1(full):
    out, cases, _ = full
    lines = (out / "table.csv").read_text().splitlines()
    assert lines[0].startswith("ke,x1d,v_max,kf,")
    assert [float(r.split(",")[0]) for r in lines[1:]] == list(KE_ALL)
    for ke in KE_ALL:
        c = cases[(ke, "hybrid")]
        x1d, v, _, _, _ = PAPER[int(ke)]
        assert round(c["x1d"], 4) == x1d
        assert round(c["v_max"], 4) == v
        assert c["kf"] == pytest.approx(KF_PAPER[int(ke)], rel=0.01)


def _bounced(sc, ke: float, law: str, x1: float) -> bool:
    """Independent check with a long run (60 s), straight through run()."""
    s = case_scenario(sc.raw, ke, law).with_values(
        initial={"x1": x1, "x2": 0.0, "q": 0}, run={"duration": 60.0, "output_dt": 0.05})
    m = hy.run(s).summary
    return m.bounces > 0 or m.termination != "time"


@pytest.mark.slow
def test_boundaries_verified_by_run(sc, full):
    _, cases, _ = full
    for (ke, law), c in cases.items():
        assert c["monotone_violations"] == []
        if c["status"] == "bisected":
            x0 = c["x0"]
            assert c["width"] <= min(1e-3, 1e-4 * abs(x0)) + 1e-15
            assert not _bounced(sc, ke, law, 0.99 * x0), (ke, law, x0)
            assert _bounced(sc, ke, law, 1.01 * x0), (ke, law, x0)
        elif c["status"] == "beyond_cap":
            assert c["x0"] == -1000.0 and not _bounced(sc, ke, law, -1000.0)
        else:  # threshold at ke = 1: gamma = gamma2 > fd, chatters (Zeno) from any start
            assert (ke, law) == (1.0, "threshold") and c["status"].startswith("fails_at_start")
            assert _bounced(sc, ke, law, -0.01)
    # what we measured: ke = 1 needs no bracket up to the cap for Hc and discontinuous
    assert cases[(1.0, "hybrid")]["status"] == "beyond_cap"
    assert cases[(10.0, "hybrid")]["x0"] == pytest.approx(-31.83, abs=0.01)
    assert cases[(10.0, "discontinuous")]["x0"] == pytest.approx(-41.16, abs=0.01)


def test_ours_farther_than_paper(full):
    """The spec: simulated boundaries are farther out than the paper's for both laws."""
    _, cases, _ = full
    for ke in KE_ALL:
        _, _, _, hc, disc = PAPER[int(ke)]
        assert cases[(ke, "hybrid")]["x0"] < hc
        assert cases[(ke, "discontinuous")]["x0"] < disc
    md = (full[0] / "table.md").read_text()
    assert "| 10 | 1.5843 | 1.5843 | 4.4007 | 4.4007 | 40.04 | 16 | -31.83 | -2.44 |" in md


def _cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "hyforce_mj.cli", "sweep", str(NOMINAL), "--ke", "10,50,200",
            "--out", str(out), "--workers", "1", "--no-progress"]


def _records(out: Path) -> list[str]:
    p = out / "journal.jsonl"
    return p.read_text().splitlines()[1:] if p.exists() else []


@pytest.mark.slow
def test_sigkill_and_restart_gives_identical_table(reference, tmp_path):
    out = tmp_path / "killed"
    # niced: the poll below must not lose the CPU to the sweep between the 2nd record and the
    # kill (9 cases of ~30 ms each; a loaded machine could otherwise let it finish first)
    proc = subprocess.Popen(_cmd(out), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=lambda: os.nice(15))
    t0 = time.monotonic()
    while len(_records(out)) < 2 and proc.poll() is None and time.monotonic() - t0 < 60:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(_records(out))
    assert 2 <= done < 9 and not (out / "table.csv").exists()
    with open(out / "journal.jsonl", "a") as f:  # as if killed mid-write
        f.write('{"type": "record", "key": "ke=200.0|law=hyb')
    r = subprocess.run(_cmd(out), cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"computed {9 - done} cases" in r.stdout
    assert (out / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()
    assert (out / "table.json").read_bytes() == (reference / "table.json").read_bytes()
    keys = [json.loads(line)["key"] for line in _records(out)]
    assert len(keys) == 9 == len(set(keys))


@pytest.mark.slow
def test_two_workers_equal_one(sc, reference, tmp_path):
    hy.sweep(sc, hy.SweepParams(ke=KE_SMALL), tmp_path, workers=2)
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()
    assert (tmp_path / "table.md").read_bytes() == (reference / "table.md").read_bytes()


@pytest.mark.slow
def test_dask_local_cluster_equals_local(sc, reference, tmp_path):
    hy.sweep(sc, hy.SweepParams(ke=KE_SMALL), tmp_path, workers=2, scheduler="local")
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()


@pytest.mark.slow
def test_dask_scheduler_address_equals_local(sc, reference, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                      silence_logs=40) as cluster:
        hy.sweep(sc, hy.SweepParams(ke=KE_SMALL), tmp_path, scheduler=cluster.scheduler_address)
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()


def test_different_command_in_same_dir_is_refused(sc, reference):
    before = (reference / "journal.jsonl").read_bytes()
    with pytest.raises(hy.InputError) as e:
        hy.sweep(sc, hy.SweepParams(ke=(10.0, 50.0)), reference, workers=1)
    assert e.value.field == "sweep.out"
    assert (reference / "journal.jsonl").read_bytes() == before


AFFINE_HC = ROOT / "scenarios" / "affine_hybrid.toml"  # the paper's Hc written as affine data
SOFTLAND = ROOT / "tests" / "data" / "softland.toml"  # a three-mode law: approach, land, force


def _manual_hc(sc: hy.Scenario) -> hy.Scenario:
    """The nominal Hc with its gains given (design = "manual"): a fixed law over ke."""
    raw = copy.deepcopy(sc.raw)
    d = sc.design
    raw["controller"].update(design="manual", kf=d.kf, x1d=d.x1d, gamma1=d.gamma1,
                             gamma2=d.gamma2)
    return hy.from_dict(raw, name="manual_hc")


def test_a_fixed_law_over_ke(sc, tmp_path):
    """A manual-design Hc and its affine encoding (scenarios/affine_hybrid.toml, its own law
    by default) keep their gains at every ke: the same boundaries, each checked by
    independent runs (no bounce from x0, a bounce from the nearest bouncing start), empty
    design columns, an x0 column per law and no design column in table.md."""
    p = hy.SweepParams(ke=(5.0, 10.0))
    man = hy.sweep(_manual_hc(sc), p, tmp_path / "manual", workers=1)
    aff = hy.sweep(hy.load(AFFINE_HC), p, tmp_path / "affine", workers=1)
    assert [c["law"] for c in man.cases] == ["hybrid"] * 2
    assert [c["law"] for c in aff.cases] == ["affine"] * 2
    for a, b in zip(man.cases, aff.cases, strict=True):
        assert (a["ke"], a["status"], a["x0"], a["x_bounce"], a["runs"]) == \
            (b["ke"], b["status"], b["x0"], b["x_bounce"], b["runs"])
        assert a["status"] == "bisected" and a["x1d"] is None and a["kf"] is None
        s = hy.load(AFFINE_HC).with_values(environment={"ke": a["ke"]})
        near = hy.run(s.with_values(initial={"x1": a["x0"]})).metrics
        assert near.contacts == 1 and near.bounces == 0
        assert hy.run(s.with_values(initial={"x1": a["x_bounce"]})).metrics.bounces > 0
    # the gains are the ke = 10 design's: at ke = 10 the settled test is the certificate
    assert next(c for c in aff.cases if c["ke"] == 10.0)["settling"].startswith("certified")
    rows = list(csv.DictReader((tmp_path / "affine" / "table.csv").open()))
    assert [r["x0_affine_status"] for r in rows] == ["ok", "ok"]
    assert all(r["kf"] == r["x1d"] == r["x0_hybrid"] == "" for r in rows)
    assert float(rows[1]["x0_affine"]) == aff.cases[0]["x0"]  # ke 10 (cases in key order)
    md = (tmp_path / "affine" / "table.md").read_text()
    assert md.startswith("| ke | x0 affine [mm] |\n|---|---|\n| 5 | ")
    assert "x1d" not in md.split("\n\n")[0]


def test_the_redesign_note_names_the_replaced_given_values(sc, reference):
    """paper_nominal gives gamma1 = 0.61 N; the per-ke design replaces it: table.json and
    table.md say so, with the design's own values (design() at each ke, gamma1 mid-range)."""
    meta = json.loads((reference / "table.json").read_text())
    (note,) = meta["notes"]
    assert note.startswith("design = 'auto': the per-ke re-design replaced the scenario's "
                           "given gamma1 = 0.61 N by ")
    for ke in KE_SMALL:
        g1 = sc.with_values(environment={"ke": ke}, controller={"gamma1": None}).design.gamma1
        assert f"{g1:.4g} at ke = {ke:g}" in note
    assert f"Note: {note}." in (reference / "table.md").read_text()


def test_cli_sweeps_affine_laws(tmp_path, capsys):
    """``hyforce sweep`` on an affine scenario (exit 0, no design re-run) and with a law file
    beside the re-designed laws: its columns, and the notes printed."""
    assert main(["sweep", str(SOFTLAND), "--ke", "5,10", "--out", str(tmp_path / "s")]) == 0
    assert "1 laws" in capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "s" / "table.csv").open()))
    assert [r["x0_affine_status"] for r in rows] == ["beyond_cap"] * 2  # 5 mm/s: no bounce
    short = tmp_path / "nominal.toml"
    short.write_text(NOMINAL.read_text().replace("duration = 10.0", "duration = 3.0"))
    assert main(["sweep", str(short), "--ke", "10", "--laws", f"hybrid,{AFFINE_HC}",
                 "--out", str(tmp_path / "m")]) == 0
    text = capsys.readouterr().out
    assert "sweep: note: design = 'auto'" in text and "run.duration = 10.0" in text
    (row,) = csv.DictReader((tmp_path / "m" / "table.csv").open())
    assert row["x0_affine_hybrid_status"] == "ok" and float(row["kf"]) == pytest.approx(40.04,
                                                                                          abs=0.01)


def test_cli_parser():
    top = build_parser()
    a = top.parse_args(["sweep", "x.toml", "--ke", "1,5", "--out", "d", "--workers", "2"])
    assert a.ke == (1.0, 5.0) and a.laws is None and a.tol == 1e-3 and callable(a.func)
    a = top.parse_args(["sweep", "x.toml", "--noise", "0.5,1", "--runs", "3", "--out", "d"])
    assert a.noise == (0.5, 1.0) and a.runs == 3 and a.ke is None
    for bad in (["--ke", "1,-5"], ["--ke", "a"], ["--ke", "1", "--laws", "pid"],
                ["--workers", "0"], ["--tol", "-1"]):
        with pytest.raises(hy.InputError) as e:
            top.parse_args(["sweep", "x.toml", "--out", "d", *bad])
        assert e.value.field == bad[-2]


def test_cli_names_the_flag_for_domain_errors(reference, capsys) -> None:
    """The journal refuses as ``sweep.out``; the command line reports ``--out``."""
    rc = main(["sweep", str(NOMINAL), "--ke", "10", "--out", str(reference), "--workers", "1",
               "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("hyforce: error: --out: ") and err.count("\n") == 1
    assert main(["sweep", str(NOMINAL), "--ke", "10", "--out", str(reference), "--tol", "0",
                 "--rtol", "0"]) == 2
    assert capsys.readouterr().err == "hyforce: error: --tol: --tol or --rtol must be > 0\n"


@pytest.mark.parametrize(("kw", "field"), [
    ({"ke": ()}, "sweep.ke"), ({"ke": (1.0, 1.0)}, "sweep.ke"), ({"ke": (-1.0,)}, "sweep.ke"),
    ({"laws": ("pid",)}, "sweep.laws"), ({"tol": 0.0}, "sweep.tol"), ({"rtol": -1.0}, "sweep.rtol"),
    ({"tol": math.inf, "rtol": 0.0}, "sweep.tol"), ({"start": 2000.0}, "sweep.start"),
    ({"plant": "robot"}, "sweep.plant"),
])
def test_bad_params_name_the_field(kw: dict, field: str) -> None:
    with pytest.raises(hy.InputError) as e:
        hy.SweepParams(**({"ke": (10.0,)} | kw))
    assert e.value.field == field and "\n" not in str(e.value)


NUMERIC = ("ke", "x1d", "v_max", "kf", "gamma1", "gamma2", "x0_hybrid", "x0_discontinuous",
           "x0_threshold", "xb_hybrid", "xb_discontinuous", "xb_threshold")


def test_table_csv_is_numbers_and_status_words(full):
    """table.csv reads as numbers (numpy): one status word per law; the in-memory table holds
    the same values as the case records."""
    out, cases, res = full
    arr = np.genfromtxt(out / "table.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    for c in NUMERIC:
        assert arr[c].dtype == np.float64, c
    with open(out / "table.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for law in LAWS3:
        assert {r[f"x0_{law}_status"] for r in rows} <= set(X0_STATUS)
    one = rows[0]  # ke = 1: no bounce up to the cap (Hc, disc); threshold zeno from -start
    assert float(one["ke"]) == 1.0
    assert float(one["x0_hybrid"]) == -1000.0 and one["x0_hybrid_status"] == "beyond_cap"
    assert one["xb_hybrid"] == ""
    assert one["x0_threshold"] == "" and one["x0_threshold_status"] == "zeno"
    assert float(one["xb_threshold"]) == -0.01
    assert np.isnan(arr["x0_threshold"][0]) and arr["xb_threshold"][0] == -0.01
    for i, ke in enumerate(KE_ALL):
        for law in LAWS3:
            c = cases[(ke, law)]
            x0 = res.table[f"x0_{law}"][i]
            assert x0 == c["x0"] or (c["x0"] is None and np.isnan(x0))
            assert arr[f"x0_{law}"][i] == x0 or np.isnan(x0) and np.isnan(arr[f"x0_{law}"][i])
            if c["status"] == "bisected":
                assert rows[i][f"x0_{law}_status"] == "ok"
    # the Markdown table keeps the human wording
    md = (out / "table.md").read_text()
    assert "| 1 | 14.5581 | 14.5581 | 16.1757 | 16.1757 | 432.9 | 430 | <-1000.0 |" in md
    assert "none:zeno |" in md


def test_resumes_a_journal_of_the_previous_version(tmp_path):
    """A journal written before the status columns resumes (nothing recomputed): table.md and
    the numbers are the old ones, table.csv has the new columns."""
    for f in ("journal.jsonl", "paper_nominal.toml"):
        shutil.copy(OLD / f, tmp_path / f)
    sc = hy.load(tmp_path / "paper_nominal.toml")
    with pytest.raises(hy.InputError, match=r"paper_nominal\.toml.*force=True"):  # the user's file
        hy.sweep(sc, hy.SweepParams(ke=(1.0, 50.0)), tmp_path, workers=1)
    res = hy.sweep(sc, hy.SweepParams(ke=(1.0, 50.0)), tmp_path, workers=1, force=True)
    assert res.computed == 0
    new_json = json.loads((tmp_path / "table.json").read_text())
    # the old tables and, since the re-design is noted, the note of the given gamma1 = 0.61
    (note,) = new_json.pop("notes")
    assert note.startswith("design = 'auto': the per-ke re-design replaced the scenario's "
                           "given gamma1 = 0.61 N by ")
    assert (tmp_path / "table.md").read_text() == (OLD / "table.md").read_text() + \
        f"\nNote: {note}.\n"
    assert new_json.pop("x0_status") == X0_STATUS
    sensor = new_json.pop("sensor")  # what shaped the measurement: nothing (the exact model)
    assert sensor["ideal"] and sensor["sample_time"] == 0.0 and sensor["stages"] == []
    assert new_json == json.loads((OLD / "table.json").read_text())
    with open(OLD / "table.csv", newline="") as fh:
        old = list(csv.DictReader(fh))
    new = list(res.table)
    for o, n in zip(old, new, strict=True):
        for law in LAWS3:
            text, x0, st = o[f"x0_{law}"], n[f"x0_{law}"], n[f"x0_{law}_status"]
            if text.startswith("<"):
                assert x0 == float(text[1:]) and st == "beyond_cap"
            elif text.startswith("none:"):
                assert x0 is None and st == text.split(":")[1]
            else:
                assert x0 == float(text) and st == "ok"
            assert n[f"xb_{law}"] == (float(o[f"xb_{law}"]) if o[f"xb_{law}"] else None)
        for c in NUMERIC[:6]:
            assert n[c] == float(o[c])


def test_without_out_nothing_is_written(sc, reference, tmp_path, monkeypatch):
    """In memory: no journal, no files; the same table as the journaled sweep."""
    monkeypatch.chdir(tmp_path)
    res = hy.sweep(sc, hy.SweepParams(ke=KE_SMALL), workers=1)
    assert list(tmp_path.iterdir()) == []
    assert res.table.to_csv() == (reference / "table.csv").read_text()
    assert res.markdown == (reference / "table.md").read_text()
    assert res.computed == 9


def test_what_a_study_measured_is_said_where_it_is_not_the_truth(sc) -> None:
    """describe_runs at the runs' period (sampled, the arm's period, the exact model) and
    with_sensor: the JSON object always, the markdown line only where the controller saw
    anything but the true state."""
    from hyforce_mj.sim.sensing import describe_runs
    from hyforce_mj.studies.lawset import with_sensor

    noisy = sc.replace(noise={"force_std": 0.2, "sample_time": 1e-3}, sensor={"delay": 1})
    d = describe_runs(noisy.noise, noisy.sensor, "reduced", 2.5e-3)
    assert (d["sample_time"], d["stages"], d["ideal"]) == (1e-3, ["noise", "delay"], False)
    assert describe_runs(sc.noise, sc.sensor, "arm", 2.5e-3)["sample_time"] == 2.5e-3
    exact = describe_runs(sc.noise, sc.sensor, "reduced", 2.5e-3)
    assert exact["sample_time"] == 0.0 and exact["ideal"]
    assert with_sensor((None, "md\n", {"a": 1}), d) == (None, f"md\n\n{d['text']}.\n",
                                                       {"a": 1, "sensor": d})
    assert with_sensor((None, "md\n", {}), exact) == (None, "md\n", {"sensor": exact})


@pytest.mark.slow
def test_a_noisy_sweep_says_what_its_runs_measured(sc, tmp_path) -> None:
    """A sweep of a scenario with its own noise and [sensor] stages (its runs have them)
    records them: table.json's sensor equals the scenario's, table.md has the line."""
    noisy = sc.replace(noise={"force_std": 0.2, "sample_time": 1e-3, "seed": 2},
                       sensor={"lowpass_hz": 80.0}, run={"duration": 3.0})
    res = hy.sweep(noisy, hy.SweepParams(ke=(10.0,), laws=("hybrid",), tol=0.5), tmp_path,
                   workers=1)
    s = json.loads((tmp_path / "table.json").read_text())["sensor"]
    assert s == res.meta["sensor"]
    assert (s["force_std"], s["sample_time"], s["lowpass_hz"], s["stages"]) == \
        (0.2, 1e-3, 80.0, ["noise", "lowpass"])
    line = "sensor: sigma 0.2 N, low-pass 80 Hz, every 1 ms"
    assert s["text"] == line and line + "." in (tmp_path / "table.md").read_text()
