"""Long runs keep flat memory (issue 6 item 6, issue 17): the slope of an arm run's memory
against its simulated duration (peak RSS after the plant build, malloc's bytes in use), the
bytes write_run allocates for a long trace (tracemalloc), the figure decimation's rows, and a
1000-run noise Monte Carlo against a run 10x smaller."""

from __future__ import annotations

import gc
import json
import subprocess
import sys
import time
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import psutil
import pytest
import tomli_w

from hyforce_mj.io.output import _decimated
from hyforce_mj.loop.run import run
from hyforce_mj.sim.trajectory import Trace
from hyforce_mj.viz import runfolder

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp: Path, name: str, src: str, **sections: dict) -> Path:
    doc = tomllib.loads((ROOT / "scenarios" / src).read_text())
    for sec, vals in sections.items():
        doc.setdefault(sec, {}).update(vals)
    p = tmp / f"{name}.toml"
    p.write_text(tomli_w.dumps(doc))
    return p


@pytest.fixture(autouse=True, scope="module")
def _native_built() -> None:
    """Build the compiled arm step first: a first-use compile (g++) is not the run's memory."""
    from hyforce_mj.arm import native

    if native.mode() != "0":
        native.build()


def _peak_rss_mb(cmds: list[list[str]]) -> list[float]:
    """Run the commands concurrently; peak RSS [MB] of each (process tree), sampled every
    20 ms with psutil (ru_maxrss would count the forked image of this large test process)."""
    procs = [subprocess.Popen(c, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for c in cmds]
    handles = [psutil.Process(p.pid) for p in procs]
    peaks = [0.0] * len(procs)
    while any(p.poll() is None for p in procs):
        for i, h in enumerate(handles):
            try:
                tree = [h, *h.children(recursive=True)]
                peaks[i] = max(peaks[i], sum(t.memory_info().rss for t in tree) / 2**20)
            except psutil.Error:
                pass
        time.sleep(0.02)
    for p in procs:
        assert p.returncode == 0, p.stderr.read().decode()[-2000:]
    return peaks


DURATIONS = (60.0, 150.0, 240.0)  #: simulated [s]; >= 50 s: 50 000 rows, the figures' cap
SLOPE_BOUND = 0.5  #: MB per simulated minute (see the test's docstring)


def _phase_peaks(durations: tuple[float, ...]) -> list[dict]:
    """Concurrent children doing what ``hyforce run`` does (``run()``, ``write_run``) for the
    arm at each duration; each reports its peak RSS per phase (benchmarks/memory_profile.py)."""
    procs = [subprocess.Popen([sys.executable, "-m", "benchmarks.memory_profile", "--child",
                               "arm", repr(d)], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for d in durations]
    out = []
    for p in procs:
        o, e = p.communicate(timeout=900)
        assert p.returncode == 0, e.decode()[-2000:]
        out.append(json.loads(o.decode().strip().splitlines()[-1]))
    return out


@pytest.mark.slow
def test_arm_run_memory_does_not_grow_with_duration() -> None:
    """Least-squares slopes against the simulated duration (60, 150, 240 s arm runs), each
    < 0.5 MB per simulated minute: of the peak RSS from the built plant to the figures (the
    loop with its trace, trajectory.csv, the decimation) over the RSS of the built plant, and
    (glibc) of malloc's bytes in use after the loop.

    Why not the whole run's peak: the MuJoCo + Pinocchio model build is a one-time transient
    (+83 MB, to ~230 MB, on MuJoCo 4.0.1 and 4.1.0) that is the whole run's peak up to ~10
    simulated minutes and hides any smaller growth: the figure decimation held the whole
    trace (3.8 MB per simulated minute, issue 17) and the old 600 s against 60 s test of the
    whole peak passed or failed by the environment. Why not the figures: they draw the
    <= 50 000 decimated rows (test_decimation_picks_evenly_spaced_rows_as_copies) and their
    RSS depends on the shape of those rows, not on the duration (19.6, 21.0, 18.9 MB at 60,
    150, 240 s, the same at each repetition). Why >= 60 s: from 50 000 rows on, what the
    result files and the decimation hold is fixed (4096-row pieces, 50 000 rows picked).
    Why 0.5 (measured, issue 17's closing note): the RSS measure repeats within 0.63 MB
    (two allocator states), so the slope of three runs is within +-0.21 MB/min (9 combinations
    of 3 repetitions: -0.15 to 0.00); the heap measure repeats within 0.005 MB. An artificial
    leak of 1 MB per simulated minute gave +0.67 (RSS: the leak first refills pages the build
    freed) and +0.999 (heap); the old decimation +3.8 (RSS)."""
    res = _phase_peaks(DURATIONS)
    for r, d in zip(res, DURATIONS, strict=True):
        assert r["termination"] == "time" and r["last_t"] == pytest.approx(d, abs=1e-6), r
    growth = [max(r["phases"][k]["peak_mb"] for k in ("simulation", "write", "decimate"))
              - r["phases"]["simulation"]["start_mb"] for r in res]
    whole = [max(p["peak_mb"] for p in r["phases"].values()) for r in res]
    slope = float(np.polyfit(np.asarray(DURATIONS) / 60.0, growth, 1)[0])
    for r in res:
        print(f"arm {r['duration']:g} s: " + ", ".join(
            f"{k} {v['start_mb']:.1f}/{v['peak_mb']:.1f}/{v['after_mb']:.1f}"
            for k, v in r["phases"].items()) + " MB (start/peak/after)")
    print(f"arm: peak from the built plant to the figures, over the built plant's RSS: "
          f"{[round(g, 2) for g in growth]} MB; whole run {[round(w, 1) for w in whole]} MB at "
          f"{DURATIONS} s: slope {slope:+.3f} MB per simulated minute")
    heap = [r["heap_after_simulation_mb"] for r in res]
    if None not in heap:  # glibc: malloc's bytes in use after the loop (no refilled pages)
        heap_slope = float(np.polyfit(np.asarray(DURATIONS) / 60.0, heap, 1)[0])
        print(f"arm: heap in use after the loop {[round(h, 3) for h in heap]} MB: slope "
              f"{heap_slope:+.4f} MB per simulated minute")
        assert heap_slope < SLOPE_BOUND, (heap_slope, heap)
    assert slope < SLOPE_BOUND, (slope, growth)


def _synthetic_trace(n: int) -> Trace:
    """A trace of ``n`` rows (1 ms apart, in 4096-row blocks as the arm's run hands them; past
    ``keep`` rows spilled to its temporary file) with finite, plottable values."""
    tr = Trace()
    for a in range(0, n, Trace.BLOCK):
        t = np.arange(a, min(n, a + Trace.BLOCK)) * 1e-3
        x1 = -1.0 + np.sin(t)
        tr.extend(np.column_stack([t, np.zeros_like(t), x1, np.cos(t), 10 * np.maximum(x1, 0),
                                   10 * np.maximum(x1, 0), (x1 >= 0).astype(float),
                                   np.full_like(t, 5.0)]))
    return tr


def test_decimation_picks_evenly_spaced_rows_as_copies() -> None:
    """A 120 000-row trace (mostly spilled) decimated to 50 000 rows: exactly the rows
    round(linspace(0, n - 1, 50 000)) of the whole array, first and last included, in arrays
    that own their memory (a view would keep a whole read-back block alive)."""
    tr = _synthetic_trace(120_000)
    assert tr._spilled > 0
    full = tr.array()
    got = _decimated(tr)
    want = full[np.linspace(0, len(full) - 1, 50_000).round().astype(int)]
    assert got.shape == (50_000, 8) and got.base is None
    np.testing.assert_array_equal(got, want)
    assert got[0, 0] == 0.0 and got[-1, 0] == full[-1, 0]
    small = _synthetic_trace(30_000)
    np.testing.assert_array_equal(_decimated(small), small.array())  # all rows of a short run


@pytest.mark.slow
def test_result_writing_memory_does_not_grow_with_the_trace(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Peak of the Python-tracked allocations (tracemalloc: numpy arrays, the CSV text, the
    read-back blocks) while ``write_run`` writes trajectory.csv and decimates a 60 000- and a
    150 000-row trace (1 and 2.5 simulated minutes at the arm's 1 kHz): equal within 0.5 MB
    (measured: 10.14 MB both, the decimated rows and their two copies). The decimation before
    issue 17 held every row (64 B each: +5.8 MB here), a leak of 1 MB per simulated minute
    would add 1.5 MB; tracemalloc counts bytes exactly (no noise). The figures themselves are
    left out here (their input is the <= 50 000 decimated rows; the arm test above covers
    their RSS)."""
    monkeypatch.setattr(runfolder, "draw", lambda *a, **k: [])
    res = run(ROOT / "scenarios" / "paper_nominal.toml")
    res.summary  # noqa: B018 -- computed before the trace is swapped (cached)
    peaks = []
    for n in (60_000, 150_000):
        res.solution.trace = _synthetic_trace(n)
        gc.collect()
        tracemalloc.start()
        base = tracemalloc.get_traced_memory()[0]
        runfolder.write_run(res, tmp_path / f"r{n}")
        peaks.append((tracemalloc.get_traced_memory()[1] - base) / 2**20)
        tracemalloc.stop()
        with open(tmp_path / f"r{n}" / "trajectory.csv", "rb") as f:
            assert sum(1 for _ in f) == n + 1
    print(f"write_run traced peak: {peaks[0]:.2f} MB at 60 000 rows, {peaks[1]:.2f} MB at 150 000")
    assert peaks[1] - peaks[0] < 0.5, peaks


@pytest.mark.slow
def test_thousand_run_montecarlo_has_flat_memory(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "mc", "paper_nominal.toml", run={"duration": 0.5})
    base = [sys.executable, "-m", "hyforce_mj.cli", "montecarlo", str(sc), "--sigma", "0.5",
            "--laws", "hybrid,threshold", "--workers", "1", "--no-progress"]
    big, small = _peak_rss_mb([base + ["--runs", "500", "--out", str(tmp_path / "B")],
                               base + ["--runs", "50", "--out", str(tmp_path / "S")]])
    rows = (tmp_path / "B/montecarlo.csv").read_text().splitlines()
    assert len(rows) == 3  # header + one row per law
    print(f"Monte Carlo peak RSS: 1000 runs {big:.1f} MB, 100 runs {small:.1f} MB")
    assert big - small < 15.0, (big, small)
