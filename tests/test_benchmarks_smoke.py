"""The benchmark command runs and prints its JSON contract (no timing is asserted here)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow  # the benchmark command and a Dask cluster, in subprocesses


def test_benchmark_command_prints_the_contract() -> None:
    r = subprocess.run([sys.executable, "-m", "benchmarks.run", "--json", "--quick", "--reps",
                        "1", "--only", "arm,reduced"], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout)
    for k in ("arm_step_ratio", "reduced_speedup", "sweep_scaling", "video_fps_ratio",
              "arm_peak_rss_mb"):
        assert k in d
    assert d["arm_step_ratio"] > 0.0 and d["reduced_speedup"] > 0.0
    # the compiled step ran (unless HYFORCE_NATIVE=0); the Python reference loop does the
    # floor's work and more
    from hyforce_mj.arm import native

    if native.mode() != "0":
        assert d["arm"]["inner_loop"] == "native"
        assert d["arm"]["python_loop_ratio"]["median"] > 1.0
    else:
        assert d["arm"]["inner_loop"] == "python" and d["arm_step_ratio"] > 1.0
    # the reduced reference reached the stated accuracy
    assert d["reduced"]["nominal"]["max_error"] <= 1e-8


def test_scaling_figures_with_a_dask_cluster_of_separate_processes() -> None:
    """The basin figure at a 4 x 4 grid: 1 worker, 2 workers and a Dask cluster (``dask
    scheduler`` + 2 ``dask worker`` subprocesses), all torn down afterwards."""
    import psutil

    r = subprocess.run([sys.executable, "-m", "benchmarks.run", "--json", "--repeat", "1",
                        "--only", "basin", "--basin-size", "4"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout)
    b = d["basin"]
    assert b["rows"] == 4 * 4 * 3 and b["grid"] == [4, 4]
    for k in ("scaling", "dask_scaling", "machine_scaling", "rows_per_s_1_worker",
              "rows_per_s_2_workers", "rows_per_s_dask_2_processes"):
        assert b[k]["n"] == 1 and b[k]["median"] > 0.0, k
    assert d["basin_scaling"] == b["scaling"]["median"]
    assert len(b["dask_pids"]) == 3  # scheduler + 2 workers, each its own process, all ended
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE
                   for p in b["dask_pids"])
