"""Controllers in Python (issue 13, item 2): the SampledController protocol on both plants,
and examples/custom_controller.py run as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
from custom_controller import controller_for  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["reduced", "arm"])
def test_unfiltered_python_law_is_the_built_in_law(plant: str) -> None:
    """tau = 0: the Python object decides as the built-in Hc at every sample (same noise,
    same seed): the same switch times exactly and the same final state."""
    sc = hy.load("paper_nominal").with_values(
        noise={"force_std": 1.0, "sample_time": 1e-3, "seed": 3}, run={"duration": 1.5})
    obj = controller_for(sc, 0.0, 1e-3)
    mine, ref = hy.run(sc, plant=plant, controller=obj), hy.run(sc, plant=plant)
    assert mine.summary.law == "filtered_hybrid" and mine.sample_time == pytest.approx(1e-3)
    assert mine.summary.switches == ref.summary.switches > 1
    assert mine.summary.switch_times == ref.summary.switch_times
    np.testing.assert_allclose(mine.x1, ref.x1, rtol=0, atol=1e-9)
    # reset() makes the object reusable: a second run is the same run
    again = hy.run(sc, plant=plant, controller=obj)
    assert again.summary.switch_times == mine.summary.switch_times


def test_python_controller_on_a_noise_free_reduced_scenario_runs_sampled() -> None:
    sc = hy.load("paper_nominal").with_values(run={"duration": 3.0})
    res = hy.run(sc, controller=controller_for(sc, 0.0, 1e-3))
    assert res.sample_time == pytest.approx(sc.run.output_dt)  # sampled at output_dt
    exact = hy.run(sc).summary
    assert res.summary.switches == 1
    assert abs(res.summary.switch_times[0] - exact.switch_times[0]) <= 1e-3


@pytest.mark.slow
def test_example_runs_on_both_plants(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "custom_controller.py")],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    v = dict(ln.split(" = ", 1) for ln in r.stdout.splitlines())
    for plant in ("reduced", "arm"):
        # the filter (tau = 10 ms) removes the chattering that sigma = 1 N causes
        assert int(v[f"{plant}.filtered.switches"]) == 1
        assert int(v[f"{plant}.unfiltered.switches"]) == int(v[f"{plant}.builtin.switches"]) > 5
        for law in ("filtered", "unfiltered"):
            assert v[f"{plant}.{law}.bounces"] == "0"
            assert abs(float(v[f"{plant}.{law}.final_fc_N"]) - 5.0) < 0.5
            assert float(v[f"{plant}.{law}.rms_fc_error_N"]) < 0.3
        assert v[f"{plant}.filtered.law"] == "filtered_hybrid"


@pytest.mark.slow
def test_affine_run_folder_draws_the_law_from_summary_json(tmp_path: Path, monkeypatch) -> None:
    """phase.png of an affine run (write_run, and hyforce plot from the saved folder) is drawn
    from summary.json's resolved law: its mode names, the law rebuilt with the same guards,
    the run's contact (the arm's unilateral); the built-in laws get neither."""
    from hyforce_mj.viz import plots, runfolder

    calls: list[dict] = []
    real = plots.phase_portrait

    def spy(*a, **kw):
        calls.append(kw)
        return real(*a, **kw)

    monkeypatch.setattr(plots, "phase_portrait", spy)
    sc = hy.load("law_guarded").with_values(run={"duration": 2.0})
    hy.write_run(hy.run(sc), tmp_path / "g")
    assert (tmp_path / "g" / "phase.png").stat().st_size > 10_000
    assert runfolder.plot_run(tmp_path / "g")[0].name == "phase.png"
    for kw in calls:
        assert kw["modes"] == ["approach", "hold"] and kw["contact"] == "bilateral"
        assert kw["law"].to_tables() == sc.affine.to_tables()
    summary = json.loads((tmp_path / "g" / "summary.json").read_text())
    summary["plant"] = "arm"
    runfolder.draw(tmp_path / "g", np.zeros((0, 8)), summary)
    assert calls[-1]["contact"] == "unilateral"
    hy.write_run(hy.run(hy.load("paper_nominal").with_values(run={"duration": 1.0})), tmp_path / "n")
    assert calls[-1]["law"] is None and calls[-1]["modes"] is None
