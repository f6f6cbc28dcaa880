"""Jobs that cannot fit are refused before they start (issue 16, item 1): the estimate of rows,
bytes and physics steps against closed forms and against the files a run actually writes; the
limits and their flags on run, sweep, montecarlo and video."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import hyforce_mj as hy
from hyforce_mj.cli import main
from hyforce_mj.sim.budget import (
    FIXED_BYTES,
    NO_LIMITS,
    Estimate,
    LimitError,
    Limits,
    count,
    estimate_run,
    size,
    sweep_runs_bound,
)

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"


def _slip(tmp: Path, duration: str = "1e9") -> Path:
    """paper_nominal with ``[run] duration = 1e9`` (meant 1e1), the issue's slip."""
    p = tmp / "slip.toml"
    p.write_text((SC / "paper_nominal.toml").read_text()
                 .replace("duration = 10.0", f"duration = {duration}"))
    return p


def _err_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("hyforce: estimate:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _folder_bytes(p: Path) -> int:
    return sum(f.stat().st_size for f in p.iterdir())


# ----------------------------------------------------------------------------- the estimate
def test_counts_follow_the_closed_forms() -> None:
    nom = hy.load(SC / "paper_nominal.toml")  # exact: floor(10/0.001) + 1 grid rows
    e = estimate_run(nom)
    assert (e.rows, e.physics_steps) == (10001, 0)
    e = estimate_run(nom.with_values(noise={"sample_time": 2e-3}))  # sampled: round(10/2e-3)+1
    assert (e.rows, e.physics_steps) == (5001, 0)
    arm = hy.load(SC / "arm_nominal.toml")  # 5 s: 1 ms control, 2.5e-4 s physics
    e = estimate_run(arm)
    assert (e.rows, e.physics_steps) == (5001, 20000)
    e = estimate_run(nom, plant="arm")  # the default [arm] section
    assert (e.rows, e.physics_steps) == (10001, 40000)
    big = estimate_run(nom.with_values(run={"duration": 1e9}))
    assert big.rows == 1e12 + 1


@pytest.mark.slow
@pytest.mark.parametrize("name,dur", [("paper_nominal", None), ("fig9_sigma0p5", None),
                                      ("discontinuous_bounce", None), ("arm_nominal", 2.0)])
def test_estimate_against_the_files_a_run_writes(tmp_path: Path, name: str, dur: float | None
                                                 ) -> None:
    """Rows: the grid, plus 2 per jump and up to 2 per contact change (exact) or 1 per jump
    (sampled); bytes within 20 % of the run folder's (trajectory.csv alone, too)."""
    sc = hy.load(SC / f"{name}.toml")
    if dur is not None:
        sc = sc.with_values(run={"duration": dur})
    e = estimate_run(sc)
    res = hy.run(sc)
    n, sw, ct = len(res.data), res.metrics.switches, len(res.contacts)
    assert e.rows <= n <= e.rows + 2 * sw + 2 * ct
    hy.write_run(res, tmp_path / "r")
    total = _folder_bytes(tmp_path / "r")
    assert abs(e.bytes - total) / total < 0.20, (e.bytes, total)
    csv = (tmp_path / "r" / "trajectory.csv").stat().st_size
    assert abs((e.bytes - FIXED_BYTES) - csv) / csv < 0.20, (e.bytes - FIXED_BYTES, csv)


def test_words_and_sums() -> None:
    assert count(10001) == "10001" and count(1e12) == "1.0e12" and count(2.5e7) == "2.5e7"
    assert size(81e12) == "81 TB" and size(1.06e6) == "1.1 MB" and size(512) == "512 B"
    e = Estimate(rows=100, bytes=0, physics_steps=10) * 3 + Estimate(1, 0, 0)
    assert (e.rows, e.physics_steps, e.runs) == (301, 30, 4)
    assert Limits().raised(max_rows=7, max_steps=None) == Limits(max_rows=7)
    with pytest.raises(hy.InputError) as ex:
        Limits(max_rows=0)
    assert ex.value.field == "limits.max_rows"


def test_sweep_runs_bound_by_hand() -> None:
    # bracket 0.01 * 2**k up to 1000 mm: 1 + ceil(log2(1e5)) = 18; bisection to 1e-3 mm from
    # up to 1000 mm: ceil(log2(1e6)) = 20 (1/rtol = 1e4 is the smaller); 8 checks
    assert sweep_runs_bound(0.01, 1000.0, 1e-3, 1e-4, 8) == 18 + 20 + 8
    assert sweep_runs_bound(0.01, 1000.0, math.inf, 1e-4, 8) == 18 + 14 + 8  # log2(1e4) = 13.3
    assert sweep_runs_bound(0.01, 1000.0, 0.01, 0.0, 0) == 18 + 17  # log2(1e5) = 16.6


def test_a_sweep_stays_within_its_bound() -> None:
    from hyforce_mj.studies.sweep import estimate

    sc = hy.load(SC / "paper_nominal.toml").with_values(run={"duration": 5.0})
    params = hy.SweepParams(ke=(10.0, 50.0), laws=("hybrid",))
    est = estimate(sc, params)
    assert est.runs == 2 * 46 and est.rows == 2 * 46 * 201 and est.bytes == 0
    assert est.upper is not None  # every start also at 2, 4, ... 64 x 5 s: 7 runs of 201 rows
    assert (est.upper.runs, est.upper.rows, est.upper.largest_run_rows) == (
        2 * 46 * 7, 2 * 46 * 7 * 201, 201)
    res = hy.sweep(sc, params)
    assert sum(c["runs"] for c in res.cases) <= est.runs
    assert max(c["max_duration"] for c in res.cases) <= 64 * 5.0


def test_sweep_upper_bound_counts_the_reruns_on_the_arm() -> None:
    """The arm at 1 ms control, 0.25 ms physics, D = 2 s: a start costs 8000 steps and 2001
    rows at D; with its reruns sum_k 8000 * 2**k = 127 * 8000 steps and 127 * 2000 + 7 rows,
    its largest run 64 * 2000 + 1 rows. The limits check the estimate, not the bound."""
    from hyforce_mj.studies.sweep import estimate

    sc = hy.load(SC / "arm_nominal.toml").with_values(run={"duration": 2.0})
    params = hy.SweepParams(ke=(10.0,), laws=("hybrid",), tol=0.01)
    b = sweep_runs_bound(0.01, 1000.0, 0.01, 1e-4, 8)
    est = estimate(sc, params)
    assert (b, est.runs, est.rows, est.physics_steps) == (43, 43, 43 * 2001, 43 * 8000)
    u = est.upper
    assert u is not None
    assert (u.runs, u.rows, u.physics_steps, u.largest_run_rows) == (
        43 * 7, 43 * (127 * 2000 + 7), 43 * 127 * 8000, 64 * 2000 + 1)
    assert est.describe() == ("43 runs, 86043 rows, 3.4e5 physics steps (with reruns at most "
                              "301 runs, 1.1e7 rows, 4.4e7 physics steps)")
    est.check(Limits(max_steps=43 * 8000))  # the bound (4.4e7) is said, not refused
    half = est * 0.5  # what a half-done sweep announces: both halved
    assert half.upper is not None and half.upper.physics_steps == 43 * 127 * 4000


def test_montecarlo_estimate() -> None:
    from hyforce_mj.studies.montecarlo import estimate

    sc = hy.load(SC / "paper_nominal.toml").with_values(run={"duration": 2.0})
    p = hy.MCParams(sigma=(0.5, 1.0), runs=3)  # 2 laws x 2 sigma x 3 runs of 2001 samples
    e = estimate(sc, p)
    assert (e.runs, e.rows, e.physics_steps) == (12, 12 * 2001, 0)
    seen: list[Estimate] = []
    with pytest.raises(LimitError) as ex:
        hy.montecarlo(sc, p, max_runs=10, announce=seen.append)
    assert ex.value.field == "montecarlo.runs" and seen == []  # refused: nothing said
    hy.montecarlo(sc, p, max_runs=12, announce=seen.append, workers=1)
    assert seen == [e]


# ----------------------------------------------------------------------------- the Python API
def test_run_refuses_above_its_limits_before_it_starts() -> None:
    sc = hy.load(SC / "paper_nominal.toml").with_values(run={"duration": 1.0})  # 1001 rows
    with pytest.raises(LimitError) as ex:
        hy.run(sc, max_rows=1000)
    assert ex.value.field == "run.duration" and ex.value.limit == "max_rows"
    assert "1001 rows" in ex.value.message and "raise run.output_dt" in ex.value.message
    assert len(hy.run(sc, max_rows=1001).data) >= 1001
    assert len(hy.run(sc, limits=Limits(max_rows=2000)).data) >= 1001
    arm = hy.load(SC / "arm_nominal.toml")  # refused before the arm is built
    with pytest.raises(LimitError) as ex:
        hy.run(arm, max_steps=19999)
    assert ex.value.limit == "max_steps" and "20000 physics steps" in ex.value.message
    with pytest.raises(LimitError):
        hy.run(sc.with_values(run={"duration": 1e9}))  # the default limits
    assert NO_LIMITS.max_rows == math.inf


def test_limit_error_pickles() -> None:
    import pickle

    e = pickle.loads(pickle.dumps(LimitError("run.duration", "too long", "max_rows")))
    assert (e.field, e.message, e.limit) == ("run.duration", "too long", "max_rows")


# ----------------------------------------------------------------------------- the command
def test_the_duration_slip_is_one_line_exit_2(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", str(_slip(tmp_path)), "--out", str(out)]) == 2
    line = _err_line(capsys)
    assert line.startswith("hyforce: error: run.duration: would write 1.0e12 rows (~")
    assert "TB)" in line and "raise run.output_dt or shorten run.duration" in line
    assert line.endswith("or pass --max-rows")
    assert not out.exists() and list(tmp_path.iterdir()) == [tmp_path / "slip.toml"]


@pytest.mark.slow
def test_max_rows_flag_raises_and_lowers_the_limit(tmp_path: Path, capsys) -> None:
    sc = _slip(tmp_path, "1.0")  # 1001 grid rows
    assert main(["run", str(sc), "--out", str(tmp_path / "a"), "--max-rows", "1000"]) == 2
    assert "--max-rows" in _err_line(capsys)
    assert main(["run", str(sc), "--out", str(tmp_path / "b"), "--max-rows", "1001"]) == 0
    assert (tmp_path / "b" / "trajectory.csv").is_file()
    assert main(["run", str(_slip(tmp_path)), "--out", str(tmp_path / "c"), "--max-rows", "inf",
                 "--plant", "arm", "--max-steps", "1e6"]) == 2
    line = _err_line(capsys)
    assert "4.0e12 physics steps" in line and line.endswith("or pass --max-steps")


def test_studies_say_their_total_and_refuse_it(tmp_path: Path, capsys) -> None:
    nom = str(SC / "paper_nominal.toml")
    out = tmp_path / "mc"
    assert main(["montecarlo", nom, "--sigma", "0.5,1", "--runs", "30000", "--out", str(out),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.splitlines()  # refused: one line, nothing else
    assert len(err) == 1 and err[0].startswith("hyforce: error: --runs: would make 1.2e5 runs")
    assert "lower --runs or give fewer --sigma or --laws, or pass --max-runs" in err[0]
    assert not out.exists()
    short = str(_slip(tmp_path, "1.0"))  # accepted: its total said once, before it starts
    assert main(["montecarlo", short, "--sigma", "0.5,1", "--runs", "2", "--out", str(out),
                 "--no-progress", "--workers", "1"]) == 0
    assert capsys.readouterr().err == "hyforce: estimate: 8 runs, 8008 rows, 0 physics steps\n"
    assert main(["montecarlo", short, "--sigma", "0.5,1", "--runs", "2", "--out", str(out),
                 "--no-progress", "--workers", "1"]) == 0  # resumed: nothing left to compute
    assert capsys.readouterr().err == "hyforce: estimate: 0 runs, 0 rows, 0 physics steps\n"
    assert main(["sweep", str(_slip(tmp_path)), "--ke", "5,10", "--plant", "arm",
                 "--out", str(tmp_path / "sw"), "--no-progress"]) == 2
    line = _err_line(capsys)
    # a study keeps no trajectory: max_rows bounds each run (a 1e9 s arm run), max_steps the total
    assert line.startswith("hyforce: error: run.duration: a run would compute ")
    assert "shorten run.duration" in line and not (tmp_path / "sw").exists()
    assert main(["sweep", str(_slip(tmp_path, "1.0")), "--ke", "10", "--laws", "hybrid",
                 "--out", str(tmp_path / "ok"), "--no-progress", "--max-runs", "45"]) == 2
    assert "would make 46 runs" in _err_line(capsys)


@pytest.mark.parametrize("argv,line", [
    (["compare", str(SC / "arm_nominal.toml"), "--duration", "1.5", "--max-steps", "5999"],
     "hyforce: error: --duration: would take 6000 physics steps, above --max-steps = 5999; "
     "shorten --duration or raise arm.timestep, or pass --max-steps"),
    (["compare", str(SC / "arm_nominal.toml"), "--duration", "1.5", "--max-rows", "1500"],
     "hyforce: error: --duration: would write 1501 rows (~305 kB), above --max-rows = 1500; "
     "raise arm.control_period or shorten --duration, or pass --max-rows"),
    # ke = 10, be = 0.3: w2 = 2 ke/be = 66.7 rad/s, duration max(0.4, 0.1 + 4 pi/w2) = 0.4 s
    (["calibrate", "--ke", "10", "--be", "0.3", "--max-steps", "1599"],
     "hyforce: error: --timestep: would take 1600 physics steps, above --max-steps = 1599; "
     "use a longer --timestep, or pass --max-steps"),
    (["calibrate", "--ke", "10", "--be", "0.3", "--timestep", "1e-4", "--max-rows", "3999"],
     "hyforce: error: --timestep: would compute 4000 rows, above --max-rows = 3999; "
     "use a longer --timestep, or pass --max-rows"),
], ids=["compare-steps", "compare-rows", "calibrate-steps", "calibrate-rows"])
def test_compare_and_calibrate_take_the_limit_flags(argv: list[str], line: str, capsys) -> None:
    assert main(argv) == 2
    assert _err_line(capsys) == line
    if argv[0] == "compare":  # the Python API: the same refusal, before the arm is built
        with pytest.raises(LimitError) as ex:
            hy.compare(argv[1], duration=1.5, max_steps=5999, max_rows=1500)
        assert ex.value.field == "run.duration"


@pytest.mark.slow
def test_slide_checks_its_total_before_the_arm_runs(tmp_path: Path, capsys) -> None:
    """The default study: speeds 20, 50 x mu 0, 0.2, 0.5 slides and 3 static presses (9 arm
    runs of D at 0.25 ms) and the reduced twin: 10 runs, 9 * D/0.25 ms physics steps."""
    from hyforce_mj.studies.slide import _check, duration_for

    path = SC / "arm_slide_v20_mu0p5.toml"
    d = duration_for(_check(hy.load(path), (20.0, 50.0), (0.2, 0.5)), (20.0, 50.0))
    steps = 9 * round(d / 2.5e-4)
    out = tmp_path / "s"
    assert main(["slide", str(path), "--out", str(out), "--max-runs", "9"]) == 2
    assert _err_line(capsys).startswith("hyforce: error: --speeds: would make 10 runs, above "
                                        "--max-runs = 9; give fewer --speeds or --mu, or pass")
    assert main(["slide", str(path), "--out", str(out), "--max-steps", str(steps - 1)]) == 2
    assert f"would take {count(steps)} physics steps, above --max-steps" in _err_line(capsys)
    assert not out.exists()


def test_video_frames_are_refused_before_filming(tmp_path: Path, capsys) -> None:
    out = tmp_path / "f.mp4"
    nom = str(SC / "paper_nominal.toml")
    assert main(["video", nom, "--out", str(out), "--duration", "100", "--fps", "30",
                 "--max-frames", "2999", "--no-progress"]) == 2
    assert capsys.readouterr().err == (
        "hyforce: error: --duration: would render 3000 frames, above --max-frames = 2999; "
        "shorten --duration or lower --fps, or pass --max-frames\n")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with pytest.raises(LimitError) as ex:
        hy.video(nom, out, hy.VideoOptions(fps=30), max_frames=299)  # 10 s x 30 fps
    assert ex.value.field == "run.duration" and "300 frames" in ex.value.message


def test_run_announces_its_estimate_once_accepted() -> None:
    sc = hy.load(SC / "paper_nominal.toml").with_values(run={"duration": 1.0})
    seen: list[Estimate] = []
    hy.run(sc, announce=seen.append)
    assert seen == [estimate_run(sc)] and seen[0].rows == 1001 and not seen[0].notable
    with pytest.raises(LimitError):
        hy.run(sc, max_rows=10, announce=seen.append)
    assert len(seen) == 1
    assert estimate_run(sc.with_values(run={"duration": 1000.0})).notable  # 1e6 + 1 rows
