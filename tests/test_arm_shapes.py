"""Issue 22 item 3: the flat tool and the sphere / cylinder surfaces on the MuJoCo arm.

References: closed-form geometry (penetration and normal of a sphere or cylinder, the
centripetal term n'.p'), a bisection root of the contact set's force equation, MuJoCo's own
efc_force (the several-row prediction), the reduced model (``hyforce compare``: max_dx_rel,
force_err_rel within 1 % of fd/ke), the press test (identified ke of the contact set)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.arm.calibration import calibrate
from hyforce_mj.arm.native import NativeUnavailable
from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.arm.shapes import NATIVE_REASON, contact_set_force
from hyforce_mj.arm.surfaces import contact_set_size, make_surface
from hyforce_mj.cli import main
from hyforce_mj.errors import ScenarioError
from hyforce_mj.loop.run import LoopOptions, run
from hyforce_mj.scenario import from_dict, load
from hyforce_mj.scenario.arm import ArmConfig, arm_config_from_dict, check_friction
from hyforce_mj.studies.compare import compare

SCENARIOS = Path(__file__).resolve().parents[1] / "hyforce_mj" / "scenarios"
HALF = (0.25, 0.25, 0.01)
TILT30 = (0.5, 0.0, math.sqrt(3.0) / 2.0)


@pytest.mark.parametrize(("table", "key", "text"), [
    ({"tool": "flat", "tip_radius": 15.0}, "arm.tip_radius", "only with tool = 'sphere'"),
    ({"tool_radius": 5.0}, "arm.tool_radius", "only with tool = 'flat'"),
    ({"tool": "cone"}, "arm.tool", "unknown tool 'cone'"),
    ({"surface": "torus"}, "arm.surface", "unknown surface 'torus'"),
    ({"surface": "sphere"}, "arm.surface_radius", "required"),
    ({"surface": "sphere", "surface_radius": 0.0}, "arm.surface_radius", "must be > 0"),
    ({"surface": "cylinder", "surface_radius": -60.0}, "arm.surface_radius", "must be > 0"),
    ({"surface_radius": 60.0}, "arm.surface_radius", "only with surface"),
    ({"surface": "sphere", "surface_radius": 60.0, "surface_axis": [0, 1, 0]},
     "arm.surface_axis", "only with surface = 'cylinder'"),
    ({"surface": "cylinder", "surface_radius": 60.0, "surface_axis": [0, 0, 2]},
     "arm.surface_axis", "perpendicular to plate_normal"),
    ({"surface": "cylinder", "surface_radius": 60.0, "surface_axis": [0, 0, 0]},
     "arm.surface_axis", "non-zero"),
    ({"surface": "cylinder", "surface_radius": 60.0, "surface_axis": [1, 0]},
     "arm.surface_axis", "3 numbers"),
    ({"tool": "flat", "tool_radius": 60.0, "surface": "sphere", "surface_radius": 50.0},
     "arm.tool_radius", "too large for the sphere"),
    ({"tool": "flat", "tool_radius": 0.0}, "arm.tool_radius", "must be > 0"),
    ({"tool": "flat", "inertia": "natural"}, "arm.inertia", "needs inertia = 'shaped'"),
])
def test_bad_shape_keys_are_refused_by_name(table: dict, key: str, text: str) -> None:
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict(table)
    assert str(e.value).startswith(f"{key}:") and text in str(e.value), str(e.value)
    assert "\n" not in str(e.value)


def test_friction_needs_the_sphere_on_a_plane() -> None:
    cfg = ArmConfig(surface="cylinder", surface_radius=60.0)
    with pytest.raises(ScenarioError, match=r"^environment\.mu: friction .* needs arm.tool"):
        check_friction(0.5, cfg)
    check_friction(0.0, cfg)  # frictionless is fine


def test_axis_default_and_normalised() -> None:
    """The cylinder's default axis is t2 of the plate frame (y for n = z); a given axis is
    normalised; an axis off perpendicular by 1e-6 rad is accepted, by 1e-3 refused."""
    s = make_surface(ArmConfig(surface="cylinder", surface_radius=60.0), HALF)
    assert s.axis is not None and np.allclose(s.axis, [0, 1, 0], atol=1e-15)
    c = arm_config_from_dict({"surface": "cylinder", "surface_radius": 60,
                              "surface_axis": [0, 3, 0]})
    assert c.surface_axis == (0.0, 1.0, 0.0) and c.surface_radius == 60.0
    arm_config_from_dict({"surface": "cylinder", "surface_radius": 60,
                          "surface_axis": [0, 1, 1e-7]})
    with pytest.raises(ScenarioError, match="surface_axis"):
        arm_config_from_dict({"surface": "cylinder", "surface_radius": 60,
                              "surface_axis": [0, 1, 1e-3]})


@pytest.mark.parametrize(("cfg", "k"), [
    (ArmConfig(tool="flat"), 4),
    (ArmConfig(tool="flat", plate_normal=TILT30), 4),
    (ArmConfig(tool="flat", surface="cylinder", surface_radius=60.0), 2),
    (ArmConfig(tool="flat", surface="sphere", surface_radius=100.0), 1),
    (ArmConfig(surface="sphere", surface_radius=100.0), 1),
    (ArmConfig(surface="cylinder", surface_radius=60.0), 1),
])
def test_contact_points_mujoco_makes(cfg: ArmConfig, k: int) -> None:
    """MuJoCo 4.0.1's collider: a cylinder face on a box makes 4 rim points, on a cylinder
    2 (along the axis), on a sphere 1; a sphere makes one contact on anything."""
    assert contact_set_size(cfg, HALF) == k


def test_surface_geometry_closed_forms() -> None:
    """x1 and n on the sphere and the cylinder; x1'' = -n.p'' - n'.p' along a curve (central
    differences of the closed-form x1 against Surface.curvature)."""
    sph = make_surface(ArmConfig(surface="sphere", surface_radius=100.0, plate_normal=TILT30),
                       HALF)
    cyl = make_surface(ArmConfig(surface="cylinder", surface_radius=60.0), HALF)
    n0 = np.array(TILT30)
    p_touch = np.array([0.45, 0.0, 0.3])
    assert sph.centre is not None and np.allclose(sph.centre, p_touch - 0.1 * n0, atol=1e-15)
    x1, n = sph.contact(p_touch + n0 * (0.02 - 0.001))  # tip centre 1 mm inside
    assert x1 == pytest.approx(0.001, abs=1e-15) and np.allclose(n, n0, atol=1e-15)
    p = p_touch + np.array([0.0, 0.3, 0.0]) + np.array([0, 0, 1]) * 0.02
    x1, n = cyl.contact(p)  # along the axis: the distance to it is unchanged
    assert x1 == pytest.approx(0.0, abs=1e-15) and np.allclose(n, [0, 0, 1])
    for s in (sph, cyl):
        def path(t: float) -> np.ndarray:
            return p_touch + np.array([0.03 * math.sin(3 * t), 0.02 * t, 0.025 + 0.004 * t * t])
        t, h = 0.4, 1e-4
        x = [s.contact(path(t + k * h))[0] for k in (-1, 0, 1)]
        x1dd = (x[0] - 2 * x[1] + x[2]) / h ** 2
        pd = (path(t + h) - path(t - h)) / (2 * h)
        pdd = (path(t + h) - 2 * path(t) + path(t - h)) / h ** 2
        _, n = s.contact(path(t))
        assert x1dd == pytest.approx(-n @ pdd - s.curvature(path(t), pd, n), abs=1e-5)


def test_wrapped_path_keeps_lengths() -> None:
    """The [task] path's wrap: points stay on the surface through the held point, and a
    line's length is its arc length (a geodesic: great circle, cylinder's circle)."""
    for cfg in (ArmConfig(surface="cylinder", surface_radius=60.0),
                ArmConfig(surface="sphere", surface_radius=100.0, plate_normal=TILT30)):
        s = make_surface(cfg, HALF)
        hold = s.point + s.normal0 * 0.021
        wrap = s.wrapper(hold)
        t1 = np.cross([0.0, 1.0, 0.0], s.normal0)
        t1 /= np.linalg.norm(t1)
        line = hold + np.outer(np.linspace(0.0, 0.05, 5001), t1)
        w = wrap(line)
        rho = s.radius + 0.021
        assert s.centre is not None
        d = w - s.centre
        if s.axis is not None:
            d -= np.outer(d @ s.axis, s.axis)
        assert np.allclose(np.linalg.norm(d, axis=1), rho, rtol=0, atol=1e-15)
        assert np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1)) == pytest.approx(0.05,
                                                                                   rel=1e-8)
        assert np.allclose(w[0], hold, atol=1e-15)


def test_contact_set_force_is_the_root() -> None:
    """The active-set solution equals a bisection root of F = sum c max(0, (w + gu F)/r)
    (the rows turn off one by one as F grows)."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        k = int(rng.integers(1, 6))
        w = rng.normal(0.0, 1.0, k)
        gu = -rng.uniform(0.1, 2.0, k)
        r = rng.uniform(0.05, 1.0, k)
        c = rng.uniform(0.9, 1.0, k)
        big_f, f = contact_set_force(w, gu, r, c)

        def g(x: float, w=w, gu=gu, r=r, c=c) -> float:
            return float(c @ np.maximum(0.0, (w + gu * x) / r)) - x

        lo, hi = 0.0, 1e3
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g(mid) > 0 else (lo, mid)
        assert big_f == pytest.approx(lo, abs=1e-9)
        assert np.all(f >= 0) and float(c @ f) == pytest.approx(big_f, abs=1e-12)


def test_flat_tool_prediction_is_mujocos_force() -> None:
    """The flat tool pressed into the plate: four contact rows, the same-step prediction
    equals MuJoCo's efc_force row by row (to rounding), each row carries a quarter of the
    Kelvin-Voigt force; the Python loop runs, with its reason; native is refused."""
    cfg = ArmConfig(tool="flat")
    plant = ArmPlant(cfg, ke=10.0, be=0.3, x1=0.5, inner_loop=None)
    assert plant.inner_loop == "python"
    plant.step(5.0, 0.05)
    s = plant.state()
    m = plant.metrics()
    assert m["contact_points"] == 4 and m["inner_loop_reason"] == NATIVE_REASON
    assert m["max_force_prediction_error_n"] < 1e-9
    assert m["max_face_tilt_deg"] < 1e-4
    d = plant.world.mj_data
    rows = d.efc_force[d.contact.efc_address[:d.ncon]]
    assert d.ncon == 4 and np.allclose(rows, rows.mean(), rtol=1e-6)
    assert s.fc == pytest.approx(10.0 * s.x1 + 0.3 * s.x2, rel=1e-3)
    with pytest.raises(NativeUnavailable, match="sphere tool on a plane only"):
        ArmPlant(cfg, ke=10.0, be=0.3, inner_loop="native")


def test_shipped_shape_scenarios_load() -> None:
    """The shipped files (the top-level scenarios/ is a link to the package's) and their keys."""
    assert (SCENARIOS.parents[1] / "scenarios" / "arm_flat_tool.toml").is_file()
    want = {"arm_flat_tool": ("flat", "plane"), "arm_sphere_surface": ("sphere", "sphere"),
            "arm_cylinder_surface": ("sphere", "cylinder"),
            "arm_cylinder_slide": ("sphere", "cylinder")}
    for name, (tool, surface) in want.items():
        a = load(SCENARIOS / f"{name}.toml").arm
        assert (a.tool, a.surface) == (tool, surface)
    sph = load(SCENARIOS / "arm_sphere_surface.toml").arm
    assert sph.surface_radius == 100.0 and math.degrees(math.acos(sph.plate_normal[2])) == \
        pytest.approx(30.0, abs=1e-12)
    assert load(SCENARIOS / "arm_cylinder_surface.toml").arm.surface_radius == 60.0


def test_plane_sphere_keeps_the_plate_path() -> None:
    """Today's sphere on a plane builds no shape (the plate code path, bit-identical:
    tests/test_arm_parity.py, tests/test_arm_native.py)."""
    sc = from_dict({"plant": {"kind": "arm"}, "environment": {"ke": 10.0, "be": 0.3},
                    "controller": {"law": "hybrid", "design": "auto", "fd": 5.0}})
    assert sc.arm is not None and not sc.arm.shaped_contact


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm_sphere_surface", "arm_cylinder_surface", "arm_flat_tool"])
def test_shapes_follow_the_reduced_model(name: str) -> None:
    """`hyforce compare` on the shipped files (3 s): the arm follows the reduced model along
    the current normal within 1 % of fd/ke (measured 0.13 %, as the plate's arm_nominal),
    force within 1 % of fd; same single switch; the force prediction exact."""
    r = compare(load(SCENARIOS / f"{name}.toml").with_values(run={"duration": 3.0}))
    assert r.switches == {"reduced": 1, "arm": 1} and r.bounces == {"reduced": 0, "arm": 0}
    assert r.max_dx_rel is not None and r.max_dx_rel <= 0.002, r.max_dx_rel
    assert r.force_err_rel <= 0.002, r.force_err_rel
    assert r.switch_time_diff_max is not None and r.switch_time_diff_max <= 1e-3 + 1e-12
    a = r.arm
    assert a["max_force_prediction_error_n"] < 1e-9 and a["saturated_steps"] == 0
    assert a["max_tangential_drift_mm"] < 1e-3 and a["inner_loop"] == "python"
    if name == "arm_flat_tool":
        assert a["contact_points"] == 4 and a["max_face_tilt_deg"] < 1e-4


@pytest.mark.slow
def test_flat_tool_set_calibration(capsys: pytest.CaptureFixture[str]) -> None:
    """Press test of the flat tool: the set's identified ke (total normal force of its four
    points over the face's penetration) within 1 % (measured -1.4e-4 at ke 10 through
    ``hyforce calibrate --tool flat``, -6.4e-6 at ke 500)."""
    assert main(["calibrate", "--ke", "10", "--be", "0.3", "--tool", "flat", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["contact_points"] == 4
    assert abs(c["ke_error"]) < 1e-3 and abs(c["be_error"]) < 1e-3, c
    c500 = calibrate("panda", 500.0, 2.0, config=ArmConfig(tool="flat"))
    assert c500.contact_points == 4
    assert abs(c500.ke_error) < 1e-4 and abs(c500.be_error) < 1e-4, (c500.ke_error, c500.be_error)


@pytest.mark.slow
def test_slide_across_the_cylinder_keeps_the_band() -> None:
    """arm_cylinder_slide: 40 mm across the 60 mm cylinder at 20 mm/s; the contact normal
    turns by 28 degrees while |fc - fd| stays below 1 mN (measured 8e-5 N) and the tip tracks
    the wrapped path within 0.1 mm (measured 0.037 mm)."""
    normals: list[np.ndarray] = []

    def watch(plant: ArmPlant, t: float, q: int, meas: object, u: float) -> None:
        normals.append(plant.osc.normal.copy())  # type: ignore[attr-defined]

    r = run(load(SCENARIOS / "arm_cylinder_slide.toml"), plant="arm",
            loop=LoopOptions(observer=watch))
    assert r.arm is not None and r.arm.sliding is not None
    sl = r.arm.sliding
    assert sl["started"] and sl["moving_complete"] and sl["false_releases"] == 0
    assert sl["force_band_max_n"] < 1e-3, sl["force_band_max_n"]
    assert sl["min_force_n"] > 5.0 - 1e-3
    assert r.arm.max_tangential_drift_mm < 0.1
    turn = math.degrees(math.acos(float(np.clip(normals[0] @ normals[-1], -1, 1))))
    assert turn == pytest.approx(math.degrees(0.04 / 0.081), abs=0.2), turn
