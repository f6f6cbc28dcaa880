"""No-bounce maps: classes against independent runs and the sweep's boundaries, the early-stop
certificate against full-length runs, resume and parallel parity, the CSV contract, the CLI.
Units: N, mm, s."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.cli import main
from hyforce_mj.sim.trajectory import BOUNCE_DEFINITION, Metrics
from hyforce_mj.studies.basin_start import CSV_COLUMNS, STATUS, centres, classify
from hyforce_mj.studies.lawset import certificate_of

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
AFFINE_HC = ROOT / "scenarios" / "affine_hybrid.toml"  # the paper's Hc written as affine data
SOFTLAND = ROOT / "tests" / "data" / "softland.toml"  # a three-mode law: approach, land, force
WORDS = ("law", "status", "termination")
SMALL = hy.BasinParams(x1=(-40.0, 0.0, 5), x2=(0.0, 100.0, 4), block=4)  # 15 tasks


@pytest.fixture(scope="module")
def sc():
    return hy.load(NOMINAL)


@pytest.fixture(scope="module")
def fresh(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("fresh")
    res = hy.basin(sc, SMALL, out, workers=1)
    return out, res


def _metrics(**kw) -> Metrics:
    base = dict(switches=1, bounces=0, contacts=1, impact_velocity=1.0, impact_time=0.5,
                switch_times=(0.6,), final_time=10.0, final_position=0.5, final_velocity=0.0,
                final_force=5.0, final_mode=1, max_penetration=0.6, min_dwell=None,
                termination="time", message="", bounce_definition=BOUNCE_DEFINITION)
    return Metrics(**(base | kw))


def test_classes_in_their_stated_order():
    assert classify(_metrics(), 0, True) == "clean"
    assert classify(_metrics(), 0, False) == "failed"  # not certified by the end
    assert classify(_metrics(), 2, True) == "false_detection"
    assert classify(_metrics(bounces=1), 2, True) == "bounce"
    assert classify(_metrics(bounces=1, termination="zeno"), 0, False) == "zeno"
    assert classify(_metrics(bounces=1, termination="diverged"), 0, False) == "failed"
    assert classify(_metrics(termination="jumps"), 0, True) == "failed"
    assert set(STATUS) == {"clean", "bounce", "zeno", "false_detection", "failed"}


def test_certified_set_lies_in_contact_and_above_gamma1(sc):
    """Sample the boundary of the certified ellipse: x1 > 0 and fc > gamma1 everywhere, and
    the level equals half the tangency level found by brute force over the ellipse family."""
    c = certificate_of(sc)
    assert c is not None
    P = np.array(c.P)
    ke, be, g1 = sc.environment.ke, sc.environment.be, sc.controller.gamma1
    th = np.linspace(0, 2 * np.pi, 20001)
    w, V = np.linalg.eigh(P)

    def boundary(r: float) -> tuple[np.ndarray, np.ndarray]:
        u = V @ np.vstack([np.cos(th) / np.sqrt(w[0]), np.sin(th) / np.sqrt(w[1])])
        return c.x1F + math.sqrt(r) * u[0], math.sqrt(r) * u[1]

    x1, x2 = boundary(c.level)
    assert np.all(x1 > 0) and np.all(ke * x1 + be * x2 > g1)
    # the largest level still inside both: bisection on sampled boundaries (independent of
    # the closed forms r_max and (fd - g)^2 / n^T P^-1 n)
    lo, hi = 0.0, 10 * c.r_max
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        a, b = boundary(mid)
        lo, hi = (mid, hi) if np.all(a > 0) and np.all(ke * a + be * b > g1) else (lo, mid)
    assert c.level == pytest.approx(0.5 * lo, rel=1e-6)
    # the nominal design: r_max = 0.368 (EQUATIONS.md); gamma1 = 0.61 <= gamma1_max = 0.7087,
    # whose line is tangent to L(r_max), so r_max binds
    assert c.r_max == pytest.approx(0.368, abs=5e-4) and c.r_cert == c.r_max
    assert certificate_of(sc.with_values(noise={"force_std": 0.1,
                                                          "sample_time": 1e-3})) is None


def test_x2_zero_row_matches_the_sweep_boundaries(sc):
    """At x2_0 ~ 0 the clean starts are those inside Table I's x0 (the sweep bisects them with
    another code path; its rule drops the scenario's gamma1 = 0.61 for the mid-range one):
    hybrid -31.83, threshold -20.76 mm; discontinuous -41.16 (all clean)."""
    p = hy.BasinParams(x1=(-40.0, -20.0, 20), x2=(0.0, 2e-4, 1))
    res = hy.basin(sc.with_values(controller={"gamma1": None}), p)
    x1 = centres(p.x1)
    for law, x0 in (("hybrid", -31.83), ("threshold", -20.76), ("discontinuous", -41.16)):
        st = res.status(law)[0]
        assert list(st) == ["clean" if x > x0 else "bounce" for x in x1], law


@pytest.mark.slow
def test_cells_agree_with_long_independent_runs(sc, fresh):
    """Every start of the small map against a 60 s run straight through run()."""
    _, res = fresh
    for r in res.table:
        s = sc.with_values(controller={"law": r["law"]},
                           initial={"x1": r["x1_0"], "x2": r["x2_0"], "q": 0},
                           run={"duration": 60.0, "output_dt": 0.05})
        m = hy.run(s).metrics
        expect = "bounce" if m.bounces else ("clean" if m.final_mode == 1 else "failed")
        assert r["status"] == expect, r
        assert r["switches"] == m.switches and r["bounces"] == m.bounces
        if r["impact_velocity"] is not None:
            assert r["impact_velocity"] == pytest.approx(m.impact_velocity, rel=1e-12)
    counts = {law: s["counts"] for law, s in res.summary.items()}
    assert all(sum(c.values()) == 20 for c in counts.values())
    assert counts["hybrid"]["bounce"] > 0 and counts["hybrid"]["clean"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("sample_time", [0.0, 1e-3])
def test_early_stop_equals_full_length_runs(sc, sample_time):
    """The certificate against full-length runs, start by start (exact and sampled loop)."""
    s = sc.with_values(noise={"sample_time": sample_time})
    p = hy.BasinParams(x1=(-40.0, 0.0, 3), x2=(0.0, 80.0, 3), duration=3.0)
    early = hy.basin(s, p)
    full = hy.basin(s, hy.BasinParams(x1=p.x1, x2=p.x2, duration=3.0, early_stop=False))
    assert list(early.table["status"]) == list(full.table["status"])
    assert set(full.table["termination"]) == {"time"}
    stopped = [r for r in early.table if r["termination"] == "stopped"]
    if sample_time > 0:  # the sampled loop stops at the first certified sample
        assert len(stopped) > 10 and max(r["t_end"] for r in stopped) < 3.0
    assert all(r["certified"] == 1 for r in stopped)


@pytest.mark.slow
def test_arm_early_stop_and_agreement_with_reduced(sc):
    """On the arm (3x3, hybrid, 2.5 s): early-stopped statuses equal full-length ones, and
    the agreement with the reduced map is reported."""
    p = hy.BasinParams(x1=(-30.0, 0.0, 3), x2=(0.0, 60.0, 3), laws=("hybrid",), plant="arm",
                       duration=2.5)
    early = hy.basin(sc, p, workers=1)
    full = hy.basin(sc, hy.BasinParams(x1=p.x1, x2=p.x2, laws=p.laws, plant="arm",
                                       duration=2.5, early_stop=False), workers=1)
    assert list(early.table["status"]) == list(full.table["status"])
    assert any(r["termination"] == "stopped" for r in early.table)
    ref = hy.basin(sc.with_values(plant={"contact": "unilateral"}),
                   hy.BasinParams(x1=p.x1, x2=p.x2, laws=p.laws, duration=2.5))
    same = np.mean(np.array(early.table["status"]) == np.array(ref.table["status"]))
    assert early.meta["agreement"]["hybrid"] == pytest.approx(same)


@pytest.mark.slow
def test_resumed_map_equals_fresh(sc, fresh, tmp_path):
    out, res = fresh
    lines = (out / "journal.jsonl").read_text().splitlines()
    (tmp_path / "journal.jsonl").write_text("\n".join(lines[:4]) + "\n"
                                            + '{"type": "record", "key": "law=hyb')
    again = hy.basin(sc, SMALL, tmp_path, workers=1)
    assert res.computed == 15 and again.computed == 12
    for f in ("basin.csv", "basin.md", "basin.json"):
        assert (tmp_path / f).read_bytes() == (out / f).read_bytes(), f


@pytest.mark.slow
def test_two_workers_and_dask_equal_one(sc, fresh, tmp_path):
    out, _ = fresh
    hy.basin(sc, SMALL, tmp_path / "w2", workers=2, figures=False)
    assert (tmp_path / "w2" / "basin.csv").read_bytes() == (out / "basin.csv").read_bytes()
    hy.basin(sc, SMALL, tmp_path / "dask", workers=2, scheduler="local", figures=False)
    assert (tmp_path / "dask" / "basin.csv").read_bytes() == (out / "basin.csv").read_bytes()


def test_csv_numbers_only_in_numeric_columns(fresh):
    out, res = fresh
    with open(out / "basin.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 3 * 20
    for r in rows:
        assert r["status"] in STATUS
        for k in CSV_COLUMNS:
            if k not in WORDS and r[k] != "":
                float(r[k])
    assert res.table["x1_0"].dtype == float and res.table["impact_velocity"].dtype == float
    meta = json.loads((out / "basin.json").read_text())
    s = meta["summary"]["hybrid"]
    assert s["clean_area"] == pytest.approx(s["counts"]["clean"] * 8.0 * 25.0)  # 40/5 x 100/4
    assert s["clean_fraction"] == pytest.approx(s["counts"]["clean"] / 20)
    for law in ("hybrid", "discontinuous", "threshold"):
        assert (out / f"basin_{law}.png").stat().st_size > 10_000


def test_in_memory_writes_nothing(sc, fresh, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = hy.basin(sc, SMALL)
    assert list(tmp_path.iterdir()) == []
    assert res.table.to_csv() == (fresh[0] / "basin.csv").read_text()


@pytest.mark.slow
def test_cli(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["basin", str(NOMINAL), "--x1", "-40:0:3", "--x2", "0:100:2", "--laws",
                 "hybrid", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "hybrid: clean" in text and (out / "basin_hybrid.png").exists()
    assert len((out / "basin.csv").read_text().splitlines()) == 1 + 6


@pytest.mark.parametrize(("args", "flag"), [
    (["--x1", "0:-5:3"], "--x1"), (["--x1", "-5:1:3"], "--x1"), (["--x2", "0:1"], "--x2"),
    (["--laws", "pd"], "--laws"), (["--block", "0"], "--block"),
])
def test_cli_bad_input_names_the_flag(tmp_path, capsys, args, flag):
    assert main(["basin", str(NOMINAL), "--out", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"hyforce: error: {flag}:")


def test_other_params_in_the_same_folder_are_refused(sc, fresh):
    with pytest.raises(hy.InputError) as e:
        hy.basin(sc, hy.BasinParams(x1=(-40.0, 0.0, 6), x2=(0.0, 100.0, 4)), fresh[0])
    assert e.value.field == "basin.out"


@pytest.mark.slow
def test_sigkill_and_restart_gives_identical_files(tmp_path):
    """``hyforce basin`` killed (SIGKILL) mid-map and run again: the same files as a map that
    ran through (sampled loop, so each start takes a while)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    scen = tmp_path / "sampled.toml"
    scen.write_text(NOMINAL.read_text().replace("[run]", "[noise]\nsample_time = 0.001\n\n[run]"))

    def cmd(out: Path) -> list[str]:
        return [sys.executable, "-m", "hyforce_mj.cli", "basin", str(scen), "--x1", "-40:0:4",
                "--x2", "0:100:3", "--laws", "hybrid", "--block", "1", "--no-early-stop",
                "--workers", "1", "--no-progress", "--no-figures", "--out", str(out)]

    def records(out: Path) -> int:
        p = out / "journal.jsonl"
        return len(p.read_text().splitlines()) - 1 if p.exists() else 0

    killed = tmp_path / "killed"
    proc = subprocess.Popen(cmd(killed), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while records(killed) < 3 and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = records(killed)
    assert 3 <= done < 12 and not (killed / "basin.csv").exists()
    r = subprocess.run(cmd(killed), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"computed {12 - done} tasks" in r.stdout
    whole = tmp_path / "whole"
    assert subprocess.run(cmd(whole), cwd=ROOT, capture_output=True, timeout=300).returncode == 0
    for f in ("basin.csv", "basin.md", "basin.json"):
        assert (killed / f).read_bytes() == (whole / f).read_bytes(), f


def test_run_stop_ends_at_the_first_sample_and_keeps_the_prefix(sc):
    """``run(stop=...)``: the sampled loop ends at the first sample where it holds, with the
    rows of the full run up to there; the exact loop at the first event where it holds."""
    s = sc.with_values(noise={"sample_time": 1e-3}, run={"duration": 2.0})
    full = hy.run(s)
    cut = hy.run(s, stop=lambda t, q, x1, x2: t >= 0.5 - 1e-12)
    assert cut.metrics.termination == "stopped" and cut.t[-1] == pytest.approx(0.5)
    np.testing.assert_array_equal(cut.data, full.data[:len(cut.data)])
    exact = hy.run(sc, stop=lambda t, q, x1, x2: q == 1)  # stops right after the switch
    assert exact.metrics.termination == "stopped"
    assert exact.metrics.final_time == hy.run(sc).metrics.switch_times[0]


def test_map_estimated_and_refused_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The map's total (laws x starts full-length runs) is checked before the first run: over
    --max-runs it is refused in one line naming the grid, exit 2, nothing written."""
    from hyforce_mj.sim.budget import estimate_run
    from hyforce_mj.studies.basin import estimate

    sc = hy.load("paper_nominal")
    p = hy.BasinParams(x1=(-5.0, 0.0, 4), x2=(0.0, 20.0, 5), laws=("hybrid", "threshold"))
    est = estimate(sc, p)
    one = estimate_run(sc.with_values(controller={"law": "hybrid"}), "reduced", written=False)
    assert est.runs == 2 * 20 and est.rows == pytest.approx(40 * one.rows)
    with pytest.raises(hy.LimitError, match="basin.x1"):
        hy.basin(sc, p, tmp_path / "m", max_runs=39)
    # the README's 100 x 100 map (3e8 rows computed, none kept) is within the default limits:
    # max_rows bounds each run, max_runs the map
    big = estimate(sc, hy.BasinParams(x1=(-40.0, 0.0, 100), x2=(0.0, 100.0, 100)))
    assert big.rows > 1e8 and big.check() is big
    assert not (tmp_path / "m").exists()
    out = tmp_path / "cli"
    capsys.readouterr()
    assert main(["basin", "paper_nominal", "--x1", "-5:0:4", "--x2", "0:20:5", "--max-runs",
                 "10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--x1: would make 60 runs" in err, err
    assert not out.exists()


def test_affine_encoding_of_hc_gives_the_builtin_map(sc):
    """scenarios/affine_hybrid.toml (its own law by default) maps exactly as the built-in Hc:
    every cell's status, impact, switches, false detections, final state, early stop and
    certificate equal, on a grid with clean and bouncing starts."""
    p = hy.BasinParams(x1=(-40.0, 0.0, 6), x2=(0.0, 100.0, 5))
    aff = hy.basin(hy.load(AFFINE_HC), p)
    ref = hy.basin(sc, hy.BasinParams(x1=p.x1, x2=p.x2, laws=("hybrid",)))
    assert set(aff.table["law"]) == {"affine"}
    for a, b in zip(aff.table, ref.table, strict=True):
        assert {k: v for k, v in a.items() if k != "law"} == \
            {k: v for k, v in b.items() if k != "law"}
    counts = aff.summary["affine"]["counts"]
    assert counts == ref.summary["hybrid"]["counts"] and counts["clean"] > 0 < counts["bounce"]
    assert aff.meta["certificates"]["affine"] == ref.meta["certificates"]["hybrid"]


def _free_jumps_out_of(res: hy.RunResult, q0: int) -> int:
    """Jumps out of mode q0 while the true x1 < 0, counted here from the run's own rows."""
    return sum(1 for j in res.jumps if j.q_from == q0
               and res.x1[min(np.searchsorted(res.t, j.t), len(res.t) - 1)] < 0)


def test_three_mode_law_against_full_length_runs():
    """A three-mode law whose initial.q is a mode name ("approach"): each cell's status
    from full-length independent runs (10 s, no early stop): bounce if any, else false
    detection if it left "approach" in free flight, else clean iff it ends in "force" at
    fc = fd; the map's certificate (mode "force", leave at fc <= 0.3 N) agrees."""
    sc = hy.load(SOFTLAND)
    res = hy.basin(sc, hy.BasinParams(x1=(-4.0, 0.0, 4), x2=(0.0, 150.0, 4)))
    assert res.meta["certificates"]["affine"]["mode"] == 2
    for r in res.table:
        full = hy.run(sc.with_values(initial={"x1": r["x1_0"], "x2": r["x2_0"]},
                                     run={"duration": 10.0}))
        m = full.metrics
        false = _free_jumps_out_of(full, 0)
        expect = ("bounce" if m.bounces else "false_detection" if false else
                  "clean" if m.final_mode == 2 and abs(m.final_force - 5.0) < 1e-6 else "failed")
        assert r["status"] == expect, r
        assert r["impact_velocity"] == pytest.approx(m.impact_velocity, rel=1e-9)
    st = list(res.table["status"])
    assert st.count("clean") >= 4 and st.count("bounce") >= 4


def test_a_law_without_certificate_is_judged_by_the_band(sc, tmp_path):
    """A force mode with a velocity term (u = fc + 40 (fd - fc) - 0.1 x2) is no Lemma 5.1
    force loop: no certificate, no early stop; a run is clean iff it neither bounces nor
    detects early and its true force ends within 5 % of fd. The guarded move holds where
    it stopped, above the band (5.36 N from 1 mm at rest): failed."""
    damped = tmp_path / "damped.toml"
    damped.write_text(SOFTLAND.read_text().replace("u = { fc = -39.0, const = 200.0 }",
                                                   "u = { fc = -39.0, x2 = -0.1, const = 200.0 }"))
    res = hy.basin(hy.load(damped), hy.BasinParams(x1=(-4.0, 0.0, 4), x2=(0.0, 150.0, 4)))
    assert res.meta["certificates"]["affine"] is None and "no early stop" in res.markdown
    for r in res.table:
        assert r["termination"] == "time" and r["certified"] == 0
        if r["bounces"] == 0 and r["false_detections"] == 0:
            assert (r["status"] == "clean") == (abs(r["final_fc"] - 5.0) <= 0.25)
    st = list(res.table["status"])
    assert st.count("clean") >= 4 and st.count("bounce") >= 4
    g = hy.basin(sc, hy.BasinParams(x1=(-2.0, 0.0, 1), x2=(0.0, 0.1, 1), laws=("guarded",),
                                    duration=3.0))
    (row,) = list(g.table)
    assert row["status"] == "failed" and row["final_fc"] == pytest.approx(5.36, abs=0.01)


@pytest.mark.slow
def test_cli_runs_affine_laws_and_notes_law_files(tmp_path, capsys):
    """The CLI on an affine scenario (initial.q a name, or 0), and --laws FILE.toml on a
    built-in one: exit 0; the law file's sections the map does not use are noted."""
    q0 = tmp_path / "soft_q0.toml"
    q0.write_text(SOFTLAND.read_text().replace('q = "approach"', "q = 0"))
    grid = ["--x1", "-4:0:2", "--x2", "0:150:2", "--no-figures"]
    for f in (SOFTLAND, q0):
        assert main(["basin", str(f), *grid, "--out", str(tmp_path / f.stem)]) == 0
        assert "affine: clean 2/4" in capsys.readouterr().out
    out = tmp_path / "mixed"
    assert main(["basin", str(NOMINAL), "--laws", f"hybrid,{SOFTLAND}", "--x1", "-4:0:2",
                 "--x2", "0:150:2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "softland: clean 2/4" in text
    assert "initial.x1 = -2.0 (scenario: -1.0), run.duration = 5.0 (scenario: 10.0)" in text
    meta = json.loads((out / "basin.json").read_text())
    assert len(meta["notes"]) == 1 and "law file" in meta["notes"][0]
    assert (out / "basin_softland.png").read_bytes()[:4] == b"\x89PNG"
    bad = tmp_path / "bad.toml"
    bad.write_text(SOFTLAND.read_text().replace('to = "land"', 'to = "lnad"', 1))
    assert main(["basin", str(NOMINAL), "--laws", str(bad), *grid, "--out",
                 str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hyforce: error: controller.guard[0].to: "
                                               "unknown mode 'lnad'")
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_arm_map_of_the_affine_encoding_equals_the_builtin(sc):
    """On the arm (2 starts, 2.5 s): the affine encoding of Hc maps as the built-in law,
    every column (early stop included), and agrees with its reduced map."""
    p = hy.BasinParams(x1=(-30.0, 0.0, 2), x2=(0.0, 60.0, 1), plant="arm", duration=2.5)
    aff = hy.basin(hy.load(AFFINE_HC), p, workers=1)
    ref = hy.basin(sc, hy.BasinParams(x1=p.x1, x2=p.x2, laws=("hybrid",), plant="arm",
                                      duration=2.5), workers=1)
    for a, b in zip(aff.table, ref.table, strict=True):
        assert {k: v for k, v in a.items() if k != "law"} == \
            {k: v for k, v in b.items() if k != "law"}
    assert aff.meta["agreement"]["affine"] == ref.meta["agreement"]["hybrid"]


def test_a_noisy_map_says_what_its_runs_measured(tmp_path) -> None:
    """basin.json's sensor is the scenario's noise and stages (its runs have them), and
    basin.md says them; a noise-free map records the exact measurement and no line."""
    sc = hy.load(NOMINAL).replace(run={"duration": 3.0})
    noisy = sc.replace(noise={"force_std": 0.3, "sample_time": 1e-3, "seed": 5},
                       sensor={"delay": 2})
    p = hy.BasinParams(x1=(-2.0, 0.0, 2), x2=(0.0, 1.0, 1), laws=("hybrid",))
    res = hy.basin(noisy, p, tmp_path / "n", workers=1, figures=False)
    s = res.meta["sensor"]
    assert (s["force_std"], s["delay"], s["stages"]) == (0.3, 2, ["noise", "delay"])
    assert s["text"] + "." in (tmp_path / "n" / "basin.md").read_text()
    clean = hy.basin(sc, p, tmp_path / "c", workers=1, figures=False)
    assert clean.meta["sensor"]["ideal"] and "sensor:" not in clean.markdown
