"""Every shipped scenario runs, and its headline result holds (issue 4, item 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.loop.run import run
from hyforce_mj.scenario import load
from hyforce_mj.viz.runfolder import write_run

DIR = Path(__file__).resolve().parents[1] / "scenarios"
ALL = sorted(p.stem for p in DIR.glob("*.toml"))


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Run every scenario once and write its result folder (summary, trajectory, figures)."""
    folder = tmp_path_factory.mktemp("runs")
    out = {}
    for name in ALL:
        sc = load(DIR / f"{name}.toml")
        if sc.plant.kind == "arm" and sc.task is None:  # the transients are over by 2.5 s
            sc = sc.with_values(run={"duration": min(sc.run.duration, 2.5)})
        res = run(sc)
        write_run(res, folder / name)
        out[name] = res.summary.to_dict() | {"_sc": sc, "_dir": folder / name}
    return out


def test_every_scenario_is_covered() -> None:
    assert set(ALL) == set(HEADLINES), set(ALL) ^ set(HEADLINES)


def _converges(s: dict, tol: float) -> None:
    sc = s["_sc"]
    assert s["final_position"] == pytest.approx(sc.controller.fd / sc.environment.ke, abs=tol)


def _nominal(s: dict) -> None:
    assert (s["switches"], s["bounces"], s["contacts"]) == (1, 0, 1)
    assert round(s["impact_velocity"], 2) == 2.55
    _converges(s, 1e-6)


def _clean_contact(tol: float):
    def check(s: dict) -> None:
        assert (s["switches"], s["bounces"], s["contacts"]) == (1, 0, 1)
        _converges(s, tol)
    return check


def _noisy(max_switches: int):
    def check(s: dict) -> None:
        assert s["bounces"] == 0 and s["contacts"] == 1
        assert 1 <= s["switches"] <= max_switches
        _converges(s, 0.05)
    return check


def _bounces(s: dict) -> None:
    assert s["bounces"] >= 1 and s["contacts"] == s["bounces"] + 1


def _arm(tol: float, noisy: bool = False, drift: float = 1e-3):
    def check(s: dict) -> None:
        assert s["bounces"] == 0 and s["contacts"] == 1
        assert s["switches"] == 1 or noisy
        _converges(s, tol)
        assert s["saturated_steps"] == 0 and max(s["peak_torque_ratio"]) < 1.0
        assert s["max_tangential_drift_mm"] < drift
    return check


def _arm_natural(s: dict) -> None:
    # at its own mass the loop settles more slowly (0.53 mm at 2.5 s), and without force
    # feedback the normal force couples into the held directions through Lambda^-1's
    # off-diagonal terms: 0.53 mm tangential drift measured (the shaped loop: 4e-7 mm)
    _arm(0.05, drift=1.0)(s)
    assert s["plant_mass"] == pytest.approx(s["natural_mass_kg"] * 1e-3, rel=1e-12)
    assert 3.0 < s["natural_mass_kg"] < 6.0  # the Panda's apparent mass at the tip


def _very_stiff(s: dict) -> None:
    """ke = 500: kf = 0.8, the force loop's poles are -0.12 +- 20i 1/s: slow, no bounce."""
    assert (s["switches"], s["bounces"], s["contacts"]) == (1, 0, 1)
    assert 0.0 < s["final_position"] < 2 * 5.0 / 500


def _slide(band: float, track: float):
    """A sliding case (run whole): clean contact, the motion done in force mode, the normal
    force within ``band`` [N] of fd while moving, the tangential error below ``track`` [mm]."""
    def check(s: dict) -> None:
        _arm(1e-4, drift=track)(s)
        sl = s["sliding"]
        assert sl["moving_complete"] and sl["false_releases"] == 0
        assert sl["force_band_max_n"] < band and sl["tracking_error_max_mm"] < track
        assert 1 - 1e-12 < sl["friction_ratio"]["min"] <= sl["friction_ratio"]["max"] < 1 + 1e-12
        assert s["max_force_prediction_error_n"] < 1e-9
        assert s["max_friction_prediction_error_n"] < 1e-6
    return check


def _static_press(s: dict) -> None:
    _arm(1e-6)(s)
    assert s["sliding"]["creep_max_mm"] < 1e-9 and s["sliding"]["false_releases"] == 0


def _surface_step(s: dict) -> None:
    """ke 10 -> 25 at t = 3 s: one loss of contact after the step, recovered at fd/25."""
    st = s["surface_step"]
    assert st["recovered"] and st["releases_after"] == 1 and st["switches_after"] == 2
    assert s["final_position"] == pytest.approx(5.0 / 25.0, abs=1e-9)


def _wrist(s: dict) -> None:
    """Wrist sensor with a 0.2 N bias: clean contact, the force near fd - b (1 - 1/kf)."""
    sc = s["_sc"]
    assert (s["switches"], s["bounces"], s["contacts"]) == (1, 0, 1)
    assert s["final_force"] == pytest.approx(sc.fd - 0.2 * (1 - 1 / sc.controller.kf), abs=0.02)
    assert s["scenario_resolved"]["sensor"]["source"] == "wrist"
def _hold_force(s: dict, kv: float = 20.0) -> float:
    """Closed form of a velocity-loop hold (u = fc - m*kv*x2: x2 decays at rate kv) entered
    at the last jump with velocity v: the force settles at fc_jump + v*(ke/kv - be)."""
    sc, t_jump = s["_sc"], s["switch_times"][-1]
    rows = np.loadtxt(s["_dir"] / "trajectory.csv", delimiter=",", skiprows=1)
    k = np.flatnonzero(rows[:, 0] == t_jump)[-1]  # the first row after the jump
    env = sc.environment
    return float(rows[k, 4] + rows[k, 3] * (env.ke / kv - env.be))


def _impedance(s: dict) -> None:
    """No switch; the underdamped impedance (kp + ke = 12 1/s^2, kd + be = 0.8 1/s) bounces
    once from the 3.4 mm/s impact, then settles at fd/ke (decay 0.4 1/s)."""
    assert (s["switches"], s["bounces"], s["contacts"]) == (0, 1, 2)
    assert s["impact_velocity"] == pytest.approx(3.406, abs=1e-3)
    _converges(s, 0.05)


def _guarded(s: dict) -> None:
    """Stops at fc = fd and holds: overshoots by v*(ke/kv - be) (0.36 N)."""
    assert (s["switches"], s["bounces"], s["contacts"]) == (1, 0, 1)
    assert s["impact_velocity"] == pytest.approx(2.0, abs=1e-3)  # the commanded 2 mm/s
    assert s["final_force"] == pytest.approx(_hold_force(s), abs=1e-9)
    assert 0.3 < s["final_force"] - 5.0 < 0.4


def _spott(s: dict) -> None:
    """Detect (x1 >= -0.05), tighten at 0.5 mm/s until fc >= fd - Delta1, hold: 3 jumps (two
    at one instant, hold -> tighten at once), final force in the dead band |e_f| <= Delta2."""
    assert (s["switches"], s["bounces"], s["contacts"]) == (3, 0, 1)
    assert s["switch_times"][0] == s["switch_times"][1] < s["impact_time"] < s["switch_times"][2]
    assert s["final_force"] == pytest.approx(_hold_force(s), abs=1e-8)
    assert abs(s["final_force"] - 5.0) <= 0.3 and s["final_mode"] == 1


def _flat_tool(s: dict) -> None:
    """The flat tool: four contact points, the face held flat (arm.shapes)."""
    _arm(5e-3)(s)
    assert s["contact_points"] == 4 and s["max_face_tilt_deg"] < 1e-4
    assert s["max_force_prediction_error_n"] < 1e-9


def _shape_slide(s: dict) -> None:
    """Across the cylinder: the normal force within 1 mN of fd while the normal turns."""
    _arm(1e-4, drift=0.1)(s)
    sl = s["sliding"]
    assert sl["moving_complete"] and sl["false_releases"] == 0
    assert sl["force_band_max_n"] < 1e-3 and s["max_force_prediction_error_n"] < 1e-9


HEADLINES = {
    "paper_nominal": _nominal,
    "affine_hybrid": _nominal,  # Hc written as data
    "law_impedance": _impedance,
    "law_guarded": _guarded,
    "law_spott": _spott,
    "fig8_ke5": _clean_contact(1e-6),
    "fig8_ke10": _clean_contact(1e-6),
    "fig8_ke25": _clean_contact(1e-6),
    "fig8_ke50": _clean_contact(1e-4),
    "fig9_sigma0p01": _noisy(1),
    "fig9_sigma0p5": _noisy(10),
    "fig9_sigma1p0": _noisy(60),
    "fig9_sigma2p0": _noisy(1000),
    "discontinuous_bounce": _bounces,
    "arm_nominal": _arm(5e-3),
    "arm_soft": _arm(5e-3),
    "arm_stiff": _arm(2e-3),
    "arm_very_stiff": _very_stiff,
    "arm_ke200": _very_stiff,  # kf = 2: slow too (the engines page's stiff case)
    "arm_tilted": _arm(5e-3),
    "arm_ur5": _arm(5e-3),
    "arm_ur10": _arm(5e-3),  # derived robots (tests/test_robots.py: their defaults, agreement)
    "arm_kinova": _arm(5e-3),
    "arm_xarm7": _arm(5e-3),
    "arm_noisy": _arm(0.05, noisy=True),
    "arm_natural_mass": _arm_natural,
    "mismatch_ke25": _clean_contact(1e-9),  # designed for ke = 10, settles at fd/25
    "robust_box": _clean_contact(1e-9),  # robust over [5, 20] x [0.2, 0.4], on ke = 20
    "arm_slide_v20_mu0p2": _slide(2e-4, 1e-3),
    "arm_slide_v20_mu0p5": _slide(5e-4, 1e-3),
    "arm_slide_v50_mu0p2": _slide(5e-4, 2.5e-3),
    "arm_slide_v50_mu0p5": _slide(1e-3, 2.5e-3),
    "arm_slide_circle": _slide(5e-4, 2e-3),
    "arm_slide_static": _static_press,
    "surface_step": _surface_step,
    "arm_wrist_sensor": _wrist,
    "arm_flat_tool": _flat_tool,
    "arm_sphere_surface": _arm(5e-3),
    "arm_cylinder_surface": _arm(5e-3),
    "arm_cylinder_slide": _shape_slide,
}


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_headline(results: dict, name: str) -> None:
    HEADLINES[name](results[name])


@pytest.mark.slow
def test_noise_raises_switching_monotonically(results: dict) -> None:
    sw = [results[f"fig9_sigma{s}"]["switches"] for s in ("0p01", "0p5", "1p0", "2p0")]
    assert sw == sorted(sw) and sw[-1] > 10 * sw[0]


@pytest.mark.slow
def test_arm_variants_agree_with_nominal(results: dict) -> None:
    """Same scenario on a tilted plate and on other robots: same switch time within 1 ms."""
    t0 = results["arm_nominal"]["switch_times"][0]
    for name in ("arm_tilted", "arm_ur5", "arm_ur10", "arm_kinova", "arm_xarm7"):
        assert abs(results[name]["switch_times"][0] - t0) <= 1e-3, name


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_figures_written(results: dict, name: str) -> None:
    from PIL import Image

    for png in ("phase.png", "timeseries.png"):
        with Image.open(results[name]["_dir"] / png) as im:
            assert im.format == "PNG" and im.size[0] >= 900 and im.size[1] >= 700
            assert len(np.unique(np.asarray(im.convert("L")))) > 20  # drawn, not blank
