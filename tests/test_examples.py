"""examples/notebook_tour.py runs as a user would run it and prints the right numbers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow  # a user's whole tour in a subprocess


def test_notebook_tour(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "notebook_tour.py"),
                        str(tmp_path / "figs")], capture_output=True, text=True, timeout=600,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [ln.split(" = ", 1) for ln in r.stdout.splitlines()]
    pngs = [Path(v) for k, v in lines if k == "png"]
    v = {k: val for k, val in lines if k != "png"}
    # the changed parameter reached the design: fd = 8 N, ke = 10 N/mm
    assert float(v["fd_over_ke_mm"]) == 0.8
    # the exact reduced model settles at the force loop's equilibrium x1 = fd/ke, fc = fd
    assert abs(float(v["reduced.final_x1_mm"]) - 8.0 / 10.0) < 1e-6
    assert abs(float(v["reduced.final_fc_N"]) - 8.0) < 1e-5
    assert v["reduced.switches"] == "1" and v["arm.switches"] == "1"
    # the arm switches in the same millisecond control period as the exact model (+ one)
    assert abs(float(v["arm.switch_time_s"]) - float(v["reduced.switch_time_s"])) < 2e-3
    # impact below the design's v* (no bounce guaranteed), on both plants
    for plant in ("reduced", "arm"):
        assert 0 < float(v[f"{plant}.impact_velocity_mm_s"]) < float(v["design.v_max_mm_s"])
    assert v["arm.inner_loop"] in ("native", "python")
    assert float(v["arm.max_tangential_drift_mm"]) < 1e-3
    assert [p.name for p in pngs] == ["x1.png", "force.png", "phase.png"]
    for p in pngs:
        assert p.parent == tmp_path / "figs" and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > 10_000
    assert float(v["arm.final_x1_mm"]) == pytest.approx(0.8, abs=0.05)  # at 1.5 s, settling


def test_your_robot(tmp_path: Path) -> None:
    """examples/your_robot.py writes its own 6-joint URDF and the arm follows the reduced
    model on it within 1 % of fd/ke (and of fd)."""
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "your_robot.py"),
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=600,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    v = dict(ln.split(" = ", 1) for ln in r.stdout.splitlines())
    assert v["robot"] == "my_arm" and v["joints"] == "6"
    assert (tmp_path / "out" / "my_arm.urdf").is_file()
    assert float(v["fd_over_ke_mm"]) == 0.5
    assert float(v["max_dx_rel"]) < 0.01 and float(v["force_err_rel"]) < 0.01
    assert v["switches"] == "1 1"
    assert 0 < float(v["peak_torque_ratio"]) < 1
