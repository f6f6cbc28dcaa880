"""Long runs keep flat memory (issue 6, item 6): a 10-minute simulated arm run and a
1000-run noise Monte Carlo, each against a run 10x smaller, peak RSS from os.wait4."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp: Path, name: str, src: str, **sections: dict) -> Path:
    doc = tomllib.loads((ROOT / "scenarios" / src).read_text())
    for sec, vals in sections.items():
        doc.setdefault(sec, {}).update(vals)
    p = tmp / f"{name}.toml"
    p.write_text(tomli_w.dumps(doc))
    return p


def _peak_rss_mb(cmds: list[list[str]]) -> list[float]:
    """Run the commands concurrently; peak RSS [MB] of each (with its children)."""
    procs = [subprocess.Popen(c, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for c in cmds]
    peaks = {}
    for _ in procs:
        pid, status, ru = os.wait4(-1, 0)
        peaks[pid] = (status, ru.ru_maxrss / 1024.0)
    out = []
    for p in procs:
        status, mb = peaks[p.pid]
        assert os.waitstatus_to_exitcode(status) == 0, p.stderr.read().decode()[-2000:]
        out.append(mb)
    return out


def test_ten_minute_arm_run_has_flat_memory(tmp_path: Path) -> None:
    long = _scenario(tmp_path, "long", "arm_nominal.toml", run={"duration": 600.0})
    short = _scenario(tmp_path, "short", "arm_nominal.toml", run={"duration": 60.0})
    cli = [sys.executable, "-m", "hyforce_mj.cli", "run"]
    big, small = _peak_rss_mb([cli + [str(long), "--out", str(tmp_path / "L")],
                               cli + [str(short), "--out", str(tmp_path / "S")]])
    last = (tmp_path / "L/trajectory.csv").read_text().rstrip().rsplit("\n", 1)[1]
    assert last.startswith("600.0")
    # measured: ~240 MB for both; 600k rows would hold ~40 MB more if kept in memory
    assert big - small < 15.0, (big, small)


def test_thousand_run_montecarlo_has_flat_memory(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "mc", "paper_nominal.toml", run={"duration": 0.5})
    base = [sys.executable, "-m", "hyforce_mj.cli", "montecarlo", str(sc), "--sigma", "0.5",
            "--laws", "hybrid,threshold", "--workers", "1", "--no-progress"]
    big, small = _peak_rss_mb([base + ["--runs", "500", "--out", str(tmp_path / "B")],
                               base + ["--runs", "50", "--out", str(tmp_path / "S")]])
    rows = (tmp_path / "B/montecarlo.csv").read_text().splitlines()
    assert len(rows) == 3  # header + one row per law
    assert big - small < 15.0, (big, small)
