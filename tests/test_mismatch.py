"""Model mismatch (design_ke, design_be) and design = "robust" in scenarios (issue 14, 1-2).

References: the force law u = fc + kf (fd - fc) has the equilibrium fc = fd whatever the true
ke is, so the reduced plant settles at x1 = fd/ke_true exactly; the gains must be the
single-plant design() of the belief, or robust_design() of the box.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hyforce_mj.core.design import DesignRequest, design
from hyforce_mj.core.robust import robust_design
from hyforce_mj.errors import DesignError, ScenarioError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import from_dict, load, to_dict
from hyforce_mj.viz.runfolder import write_run

SCEN = Path(__file__).resolve().parents[1] / "scenarios"
FD = 5.0


def doc(**controller: Any) -> dict[str, Any]:
    return {"environment": {"ke": 25.0, "be": 0.3},
            "controller": {"law": "hybrid", "fd": FD, **controller},
            "initial": {"x1": -1.0}}


# ----------------------------------------------------------------------------- mismatch
def test_mismatch_gains_are_the_beliefs_design() -> None:
    sc = load(SCEN / "mismatch_ke25.toml")
    ref = design(DesignRequest(ke=10.0, be=0.3, fd=FD))
    c = sc.controller
    assert (c.kf, c.x1d, c.gamma1, c.gamma2) == (ref.kf, ref.x1d, ref.gamma1, ref.gamma2)
    assert sc.design == ref
    assert (sc.environment.ke, sc.environment.be) == (25.0, 0.3)
    assert (c.design_ke, c.design_be) == (10.0, 0.3)


@pytest.mark.slow
def test_mismatch_reduced_run_settles_at_the_true_equilibrium(tmp_path: Path) -> None:
    sc = load(SCEN / "mismatch_ke25.toml")
    res = run(sc)
    s = write_run(res, tmp_path / "run")
    assert (s["switches"], s["bounces"], s["final_mode"]) == (1, 0, 1)
    assert s["final_force"] == pytest.approx(FD, abs=1e-9)
    assert s["final_position"] == pytest.approx(FD / 25.0, abs=1e-9)
    # the designed-for (belief) equilibrium would be fd/10 = 0.5 mm: not where it ends
    assert abs(s["final_position"] - FD / 10.0) > 0.29
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["environment"] == {"ke": 25.0, "be": 0.3}
    assert (saved["design_ke"], saved["design_be"]) == (10.0, 0.3)
    assert (saved["design"]["design_ke"], saved["design"]["ke"]) == (10.0, 25.0)
    assert saved["scenario_resolved"]["controller"]["design_ke"] == 10.0


def test_no_mismatch_by_default_changes_nothing() -> None:
    a = from_dict(doc(design="auto"))
    b = from_dict(doc(design="auto", design_ke=25.0, design_be=0.3))
    assert a.controller == b.controller and a.design == b.design
    assert a.design == design(DesignRequest(ke=25.0, be=0.3, fd=FD))


def test_mismatch_on_the_arm_presses_on_the_true_surface() -> None:
    sc = load(SCEN / "mismatch_ke25.toml").with_values(run={"duration": 2.5})
    res = run(sc, plant="arm")
    s = res.summary()
    assert res.scenario.controller.kf == design(DesignRequest(ke=10.0, be=0.3, fd=FD)).kf
    assert (s["switches"], s["bounces"], s["final_mode"]) == (1, 0, 1)
    assert s["final_position"] == pytest.approx(FD / 25.0, abs=5e-3)


def test_sampling_check_uses_the_true_surface() -> None:
    """rate = max(kf be, sqrt(kf ke), ...): 20 1/s for the belief (ke = 10), 141 on ke = 500.
    A 5 ms sensor is fine for the first (0.1) and too coarse for the second (0.71)."""
    noisy = {"force_std": 0.1, "sample_time": 0.005}
    ok = doc(design="auto", design_ke=10.0)
    ok["environment"]["ke"] = 10.0
    from_dict({**ok, "noise": noisy})
    bad = doc(design="auto", design_ke=10.0)
    bad["environment"]["ke"] = 500.0
    with pytest.raises(ScenarioError) as e:
        from_dict({**bad, "noise": noisy})
    assert e.value.field == "noise.sample_time" and "rate*dt = 0.707" in str(e.value)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize(("controller", "field"), [
    ({"design": "manual", "design_ke": 10.0, "kf": 40.0, "x1d": 1.0, "gamma1": 0.1,
      "gamma2": 1.0}, "controller.design_ke"),
    ({"design": "robust", "design_be": 0.3, "ke_range": [5, 20], "be_range": [0.2, 0.4]},
     "controller.design_be"),
    ({"design": "auto", "design_ke": 0.0}, "controller.design_ke"),
    ({"design": "auto", "design_ke": "10"}, "controller.design_ke"),
    ({"design": "auto", "ke_range": [5, 20]}, "controller.ke_range"),
    ({"design": "auto", "certificate": "fixed"}, "controller.certificate"),
    ({"design": "robust", "be_range": [0.2, 0.4]}, "controller.ke_range"),
    ({"design": "robust", "ke_range": [5, 20]}, "controller.be_range"),
    ({"design": "robust", "ke_range": [20, 5], "be_range": [0.2, 0.4]}, "controller.ke_range"),
    ({"design": "robust", "ke_range": [0, 5], "be_range": [0.2, 0.4]}, "controller.ke_range"),
    ({"design": "robust", "ke_range": [5, 20, 30], "be_range": [0.2, 0.4]},
     "controller.ke_range"),
    ({"design": "robust", "ke_range": 5, "be_range": [0.2, 0.4]}, "controller.ke_range"),
    ({"design": "robust", "ke_range": [True, 5], "be_range": [0.2, 0.4]},
     "controller.ke_range"),
    ({"design": "robust", "ke_range": [5, 20], "be_range": [0.2, float("inf")]},
     "controller.be_range"),
    ({"design": "robust", "ke_range": [5, 20], "be_range": [0.2, 0.4], "certificate": "x"},
     "controller.certificate"),
    ({"design": "robust", "ke_range": [5, 20], "be_range": [0.2, 0.4],
      "certificate": "fixed"}, "controller.kf"),
    ({"design": "robust", "ke_range": [5, 20], "be_range": [0.2, 0.4], "gamma1": 0.5},
     "controller.gamma1"),
    ({"design": "robust", "ke_range": [5, 20], "be_range": [0.2, 0.4], "fd": None},
     "controller.fd"),
])
def test_bad_controller_keys_are_refused_naming_the_field(controller, field) -> None:
    d = doc(**controller)
    if d["controller"].get("fd", 0) is None:
        del d["controller"]["fd"]
    with pytest.raises((ScenarioError, DesignError)) as e:
        from_dict(d)
    assert e.value.field == field and "\n" not in str(e.value)


# ----------------------------------------------------------------------------- robust
def robust_doc(ke: float, be: float, **extra: Any) -> dict[str, Any]:
    d = doc(design="robust", ke_range=[5.0, 20.0], be_range=[0.2, 0.4], **extra)
    d["environment"] = {"ke": ke, "be": be}
    return d


@pytest.mark.slow
def test_robust_scenario_takes_the_robust_design(tmp_path: Path) -> None:
    sc = load(SCEN / "robust_box.toml")
    rd = robust_design((5.0, 20.0), (0.2, 0.4), FD)
    c = sc.controller
    assert sc.robust == rd and sc.design is None
    assert (c.kf, c.x1d, c.gamma1, c.gamma2) == (rd.kf, rd.x1d, rd.gamma1, rd.gamma2)
    again = from_dict(to_dict(sc))  # the resolved document reloads to the same design
    assert again.controller == sc.controller
    s = write_run(run(sc), tmp_path / "r")
    assert s["design"]["in_box"] is True
    assert s["design"]["robust"]["kf"] == rd.kf
    assert tuple(s["design"]["kf_range"]) == rd.kf_range
    # the portrait's level set is the true plant's own certificate (per-plant ratio)
    P = np.array(s["design"]["P"])
    assert P[0, 0] + P[1, 1] == pytest.approx(2.0 + 2.0 / rd.plant_ratio(20.0, 0.2), rel=1e-12)
    out = from_dict(robust_doc(30.0, 0.3))
    assert write_run(run(out), tmp_path / "o")["design"]["in_box"] is False


def test_robust_design_runs_clean_on_a_grid_of_true_surfaces() -> None:
    """Reduced plant, exact simulator, from x1(0) = -1 mm: one switch, no bounce, force mode,
    fc = fd and x1 = fd/ke at every plant of a 5 x 5 grid inside the box."""
    rows = []
    for ke in np.linspace(5.0, 20.0, 5):
        for be in np.linspace(0.2, 0.4, 5):
            s = run(from_dict(robust_doc(float(ke), float(be)))).summary()
            rows.append((ke, be, s["switches"], s["bounces"], s["final_mode"],
                         abs(s["final_force"] - FD), abs(s["final_position"] - FD / ke),
                         s["termination"]))
    bad = [r for r in rows if r[2:5] != (1, 0, 1) or r[5] > 1e-9 or r[6] > 1e-9
           or r[7] != "time"]
    assert bad == []


# ----------------------------------------------------------------------------- CLI
def test_design_cli_ranges_give_the_robust_design(capsys: pytest.CaptureFixture[str]) -> None:
    """``hyforce design --ke 5:20 --be 0.2:0.4 --fd 5 --json`` is robust_design() of the box;
    a single number on one side is the degenerate range; LO > HI is refused naming --ke."""
    from hyforce_mj.cli import main

    assert main(["design", "--ke", "5:20", "--be", "0.2:0.4", "--fd", "5", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    ref = robust_design((5.0, 20.0), (0.2, 0.4), 5.0)
    for k in ("kf", "x1d", "gamma1", "gamma2"):
        assert got[k] == getattr(ref, k)
    assert got["ke_range"] == [5.0, 20.0] and got["be_range"] == [0.2, 0.4]
    assert main(["design", "--ke", "5:20", "--be", "0.3", "--fd", "5", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["kf"] == robust_design((5.0, 20.0), (0.3, 0.3), 5.0).kf
    assert main(["design", "--ke", "20:5", "--be", "0.3", "--fd", "5"]) == 2
    assert "--ke" in capsys.readouterr().err


# ------------------------------------------------------------- the sweep's certificate
def _kf_interval(ke: float, be: float, p1: float, p2: float) -> tuple[float, float]:
    """Lemma 5.1's (k-, k+) per unit mass in closed form: (1 -+ sqrt(s))^2/(eps ke),
    eps = p2/p1, u = (be/ke)^2, s = (1 - eps) u/(1 + u)."""
    eps, u = p2 / p1, (be / ke) ** 2
    s = (1 - eps) * u / (1 + u)
    return (1 - s ** 0.5) ** 2 / (eps * ke), (1 + s ** 0.5) ** 2 / (eps * ke)


def test_sweep_certifies_on_the_true_surface() -> None:
    """mismatch_ke25's gains (designed for ke = 10) swept over the true ke: at ke = 20 the
    designed kf = 40.04 is outside (k-, k+) = (19.41, 20.60) of the true surface, so no state
    is certified, not even the true equilibrium x1 = fd/20 (the design's surface certified
    it: the sweep said x0 = -14.69 mm there); at ke = 10 (no mismatch) and 10.5 (kf inside
    (35.95, 40.30)) the true equilibrium is, and a start 1 mm out is clean at D."""
    from dataclasses import replace

    from hyforce_mj.studies.sweep_case import case_scenario, certified, classify

    raw = load(SCEN / "mismatch_ke25.toml").raw
    for ke, inside in ((20.0, False), (10.0, True), (10.5, True)):
        sc = case_scenario(raw, ke, "hybrid")
        c = sc.controller
        lo, hi = _kf_interval(ke, 0.3, c.p1, c.p2)
        assert (lo < c.kf < hi) is inside and c.kf == pytest.approx(40.0359, abs=1e-4)
        m = run(sc).metrics
        rest = replace(m, final_mode=1, final_position=FD / ke, final_velocity=0.0)
        assert certified(sc, rest) is inside
        o = classify(sc, -1.0, None)
        assert o["bounces"] == 0 and o["clean"] is inside
        # clean at D; uncertified after every rerun (it reports the next doubling, 128 D)
        assert o["duration"] == (sc.run.duration if inside else 128 * sc.run.duration)
