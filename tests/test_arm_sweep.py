"""The stiffness sweep on the arm: its no-bounce boundary agrees with the reduced model's."""

from __future__ import annotations

from pathlib import Path

import pytest

import hyforce_mj as hy

ARM = Path(__file__).resolve().parents[1] / "scenarios/arm_nominal.toml"
pytestmark = pytest.mark.slow  # an arm sweep


def test_arm_boundary_matches_reduced(tmp_path: Path) -> None:
    sc = hy.load(ARM).with_values(run={"duration": 3.0})
    params = hy.SweepParams(ke=(25.0,), laws=("hybrid",), tol=0.01)
    arm = hy.sweep(sc, params, tmp_path / "arm", workers=1)
    red = hy.sweep(sc.with_values(plant={"kind": "reduced"}), params, workers=1)
    xa = arm.cases[0]["x0"]
    xr = red.cases[0]["x0"]
    assert arm.table["x0_hybrid"][0] == xa and arm.table["x0_hybrid_status"][0] == "ok"
    assert (tmp_path / "arm" / "table.csv").read_text() == arm.table.to_csv()
    # measured: arm -5.68 mm, reduced (unilateral) -5.82 mm: MuJoCo's Euler step runs
    # dt*x2/2 ahead, and the impact at the boundary is fast (~20 mm/s)
    assert xr < -1.0 and abs(xa / xr - 1.0) < 0.05
    assert arm.cases[0]["monotone_violations"] == []
