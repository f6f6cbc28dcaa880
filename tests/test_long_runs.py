"""Long runs keep flat memory (issue 6, item 6): a 10-minute simulated arm run and a
1000-run noise Monte Carlo, each against a run 10x smaller, peak RSS from os.wait4."""

from __future__ import annotations

import subprocess
import sys
import time
import tomllib
from pathlib import Path

import psutil
import pytest
import tomli_w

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


def test_ten_minute_arm_run_has_flat_memory(tmp_path: Path) -> None:
    long = _scenario(tmp_path, "long", "arm_nominal.toml", run={"duration": 600.0})
    short = _scenario(tmp_path, "short", "arm_nominal.toml", run={"duration": 60.0})
    cli = [sys.executable, "-m", "hyforce_mj.cli", "run"]
    big, small = _peak_rss_mb([cli + [str(long), "--out", str(tmp_path / "L")],
                               cli + [str(short), "--out", str(tmp_path / "S")]])
    last = (tmp_path / "L/trajectory.csv").read_text().rstrip().rsplit("\n", 1)[1]
    assert last.startswith("600.0")
    print(f"arm peak RSS: 600 s {big:.1f} MB, 60 s {small:.1f} MB")
    # measured: see the closing note; 600k rows held in memory would add ~40 MB
    assert big - small < 15.0, (big, small)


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
