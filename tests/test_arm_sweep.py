"""The stiffness sweep on the arm: its no-bounce boundary agrees with the reduced model's."""

from __future__ import annotations

from pathlib import Path

from hyforce_mj.scenario import load
from hyforce_mj.sweep import SweepParams, sweep

ARM = Path(__file__).resolve().parents[1] / "scenarios/arm_nominal.toml"


def test_arm_boundary_matches_reduced(tmp_path: Path) -> None:
    sc = load(ARM).with_values(run={"duration": 3.0})
    params = SweepParams(ke=(25.0,), laws=("hybrid",), tol=0.01)
    arm = sweep(sc, params, tmp_path / "arm", workers=1, progress=False)
    red = sweep(sc.with_values(plant={"kind": "reduced"}), params, tmp_path / "red", workers=1,
                progress=False)
    xa = arm["cases"][0]["x0"]
    xr = red["cases"][0]["x0"]
    # measured: arm -5.68 mm, reduced (unilateral) -5.82 mm: MuJoCo's Euler step runs
    # dt*x2/2 ahead, and the impact at the boundary is fast (~20 mm/s)
    assert xr < -1.0 and abs(xa / xr - 1.0) < 0.05
    assert arm["cases"][0]["monotone_violations"] == []
