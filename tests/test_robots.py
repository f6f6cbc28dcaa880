"""Every example-robot-data arm and the user's own URDF/MJCF: derived defaults, the refusals
(one line naming the key), and the arm following the reduced model on them.

The agreement bound is the issue's: ``max_dx_rel = max |x1_arm - x1_red| / (fd/ke) < 1 %``
(and the force error < 1 % of fd), on the nominal scenario with the derived plate point.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.errors import ScenarioError
from hyforce_mj.scenario import load
from hyforce_mj.scenario.arm import REFUSED_ROBOTS, ROBOT_NAMES, ArmConfig, arm_config_from_dict

ROOT = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("your_robot", ROOT / "examples" / "your_robot.py")
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


MJCF = """<mujoco model="six">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base">
      <inertial pos="0 0 0.05" mass="4" diaginertia="0.01 0.01 0.01"/>
      <geom type="cylinder" size="0.07 0.05" pos="0 0 0.05"/>
      <body name="l1" pos="0 0 0.1">
        <joint name="j1" axis="0 0 1" range="-6.28 6.28"/>
        <inertial pos="0 0 0.05" mass="2" diaginertia="0.004 0.004 0.002"/>
        <geom type="cylinder" size="0.05 0.05" pos="0 0 0.05"/>
        <body name="l2" pos="0 0 0.1">
          <joint name="j2" axis="0 1 0" range="-6.28 6.28"/>
          <inertial pos="0 0 0.175" mass="3.4" diaginertia="0.036 0.036 0.002"/>
          <geom type="box" size="0.03 0.03 0.175" pos="0 0 0.175"/>
          <body name="l3" pos="0 0 0.35">
            <joint name="j3" axis="0 1 0" range="-6.28 6.28"/>
            <inertial pos="0 0 0.15" mass="2.0" diaginertia="0.015 0.015 0.001"/>
            <geom type="box" size="0.025 0.025 0.15" pos="0 0 0.15"/>
            <body name="l4" pos="0 0 0.3">
              <joint name="j4" axis="0 0 1" range="-6.28 6.28"/>
              <inertial pos="0 0 0.04" mass="0.8" diaginertia="0.0007 0.0007 0.0005"/>
              <body name="l5" pos="0 0 0.08">
                <joint name="j5" axis="0 1 0" range="-6.28 6.28"/>
                <inertial pos="0 0 0.04" mass="0.8" diaginertia="0.0007 0.0007 0.0005"/>
                <body name="l6" pos="0 0 0.08">
                  <joint name="j6" axis="0 0 1" range="-6.28 6.28"/>
                  <inertial pos="0 0 0.025" mass="0.4" diaginertia="0.0002 0.0002 0.0002"/>
                  <site name="tool" pos="0 0 0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="j1"/></actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("urdf") / "my_arm.urdf"
    _example().write_urdf(p)
    return p


@pytest.fixture(scope="module")
def mjcf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("mjcf") / "six.xml"
    p.write_text(MJCF)
    return p


def _refusal(exc: pytest.ExceptionInfo[ScenarioError], key: str, words: str) -> None:
    assert exc.value.field == key, str(exc.value)
    assert words in exc.value.message, exc.value.message
    assert "\n" not in str(exc.value)


# -- example-robot-data ---------------------------------------------------------------------------
def test_panda_and_ur5_keep_their_hand_set_defaults() -> None:
    from hyforce_mj.arm.model import ROBOTS, robot_model

    for name, point in (("panda", (450.0, 0.0, 300.0)), ("ur5", (450.0, 100.0, 250.0))):
        rm = robot_model(ArmConfig(robot=name))
        assert rm.plate_point_mm == point and rm.home == ROBOTS[name].home
        assert rm.tool_frame == ROBOTS[name].tip_parent


def test_derived_defaults_of_ur10_kinova_xarm7_z1() -> None:
    """Tool frame, controlled joints, a reachable non-singular home with the tool along -z."""
    import pinocchio as pin

    from hyforce_mj.arm.model import build_world, robot_model

    expect = {"ur10": ("tool0", 6), "kinova": ("j2s6s200_end_effector", 6),
              "xarm7": ("link_eef", 7), "z1": ("gripperMover", 6)}
    for name, (tool, nj) in expect.items():
        w = build_world(ArmConfig(robot=name))
        assert w.nv == nj
        pm, pd = w.pin_model, w.pin_data
        pin.framesForwardKinematics(pm, pd, w.q_home)
        tip = pd.oMf[w.tip_frame]
        # the home puts the tip centre one tip radius above the plate point, tool axis down
        np.testing.assert_allclose(tip.translation, w.plate_point + [0, 0, 0.02], atol=1e-7)
        np.testing.assert_allclose(tip.rotation[:, 2], [0, 0, -1], atol=1e-7)
        assert np.all(w.q_home >= w.q_lower) and np.all(w.q_home <= w.q_upper)
        assert np.all(np.isfinite(w.tau_limit) & (w.tau_limit > 0))
        assert robot_model(ArmConfig(robot=name)).tool_frame == tool
        # the tip centre is 30 mm beyond the tool frame (derived arms, as UR's tool0)
        assert np.linalg.norm(tip.translation - pd.oMf[pm.getFrameId(tool)].translation) == \
            pytest.approx(0.03, abs=1e-12)
        assert w.plate_point[2] >= 0.1  # above the floor


def test_kinova_dae_meshes_and_continuous_joints_are_said() -> None:
    from hyforce_mj.arm.model import robot_model

    notes = robot_model(ArmConfig(robot="kinova")).notes
    assert "3 continuous joint(s) run as revolute in [-2 pi, 2 pi]" in notes
    assert any(n.startswith("11 collision mesh(es) MuJoCo cannot read (.dae) replaced") for n in notes)
    from hyforce_mj.loop.summary import run_notes

    said = run_notes(load("arm_kinova"), "arm")  # each run says it, one line per change
    assert said == tuple(f"arm.robot: {n}" for n in notes)
    assert run_notes(load("arm_nominal"), "arm") == ()  # the Panda: nothing changed


@pytest.mark.parametrize("name,words", [("so100", "floating base"), ("talos", "floating base"),
                                        ("finger_edu", "3 arm joints"),
                                        ("double_pendulum", "2 arm joints")])
def test_refused_robots_say_why(name: str, words: str) -> None:
    from hyforce_mj.arm.source import Refused, erd_model

    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict({"robot": name})
    _refusal(e, "arm.robot", words)
    with pytest.raises(Refused) as r:  # the derivation says the same
        erd_model(name)
    _refusal(r, "arm.robot", words)


@pytest.mark.slow
def test_robot_lists_match_the_derivation() -> None:
    """ROBOT_NAMES derive; every REFUSED_ROBOTS entry is refused by the derivation with the
    same kind of reason; together they are every loader."""
    from hyforce_mj.arm.source import Refused, erd_model, erd_names

    assert set(ROBOT_NAMES) | set(REFUSED_ROBOTS) == set(erd_names())
    for name in ROBOT_NAMES:
        assert len(erd_model(name).joints) >= 6
    slow = [n for n, r in REFUSED_ROBOTS.items() if "plate point" in r]
    for name, reason in REFUSED_ROBOTS.items():
        if name in slow and name != "bravo7_no_ee":  # (each search takes seconds: one of them)
            continue
        with pytest.raises(Refused) as e:
            erd_model(name)
        kind = ("floating base" if reason.startswith("floating base") else "arm joints"
                if "arm joints" in reason else "no plate point")
        assert kind in e.value.message, (name, e.value.message)
        if "effort limit" in reason:
            assert "effort limit" in e.value.message


AGREE = 0.01  #: 1 % of fd/ke (and of fd)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur3", "z1"])  # (ur10, kinova, xarm7: their scenarios)
def test_new_robots_follow_the_reduced_model(name: str) -> None:
    from hyforce_mj.studies.compare import compare
    from hyforce_mj.studies.robots import nominal_scenario

    r = compare(nominal_scenario(name))
    assert r.switches == {"reduced": 1, "arm": 1}
    assert r.max_dx_rel < AGREE and r.force_err_rel < AGREE
    assert max(r.arm["peak_torque_ratio"]) < 1.0 and r.arm["saturated_steps"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm_ur10", "arm_kinova", "arm_xarm7"])
def test_shipped_robot_scenarios_headline(name: str) -> None:
    """The headline of each shipped robot scenario: one switch, agreement within 1 %."""
    from hyforce_mj.studies.compare import compare

    sc = load(name)
    assert sc.arm.robot == name.removeprefix("arm_")
    r = compare(sc)
    assert r.switches == {"reduced": 1, "arm": 1}
    assert r.max_dx_rel < AGREE and r.force_err_rel < AGREE


# -- the user's robot ----------------------------------------------------------------------------
def _user(path: Path, **kw: object) -> ArmConfig:
    key = "urdf" if path.suffix == ".urdf" else "mjcf"
    return arm_config_from_dict({key: str(path), **kw})


def test_user_urdf_builds_both_engines_alike(urdf: Path) -> None:
    """Same joints, same M(q), same tip pose in MuJoCo and Pinocchio; inertias from the
    example's closed forms (a 0.06 x 0.06 x 0.35 m aluminium box: 3.402 kg)."""
    import mujoco
    import pinocchio as pin

    from hyforce_mj.arm.model import build_world

    w = build_world(_user(urdf, tool_frame="tool"))
    assert w.robot == "my_arm" and w.nv == 6
    m, d, pm = w.mj_model, w.mj_data, w.pin_model
    assert m.body("l2").mass[0] == pytest.approx(2700 * 0.06 * 0.06 * 0.35)
    q = np.array([0.3, 0.5, -0.4, 0.2, 0.7, -0.1])
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    mm = np.zeros((6, 6))
    mujoco.mj_fullM(m, mm, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, mm)
    np.testing.assert_allclose(mm, pin.crba(pm, w.pin_data, q), atol=1e-12)
    pin.framesForwardKinematics(pm, w.pin_data, q)
    np.testing.assert_allclose(w.pin_data.oMf[w.tip_frame].translation, d.xpos[w.tip_body],
                               atol=1e-12)
    np.testing.assert_allclose(w.tau_limit, 150.0)


def test_user_mjcf_builds_both_engines_alike(mjcf: Path) -> None:
    import mujoco
    import pinocchio as pin

    from hyforce_mj.arm.model import build_world

    w = build_world(_user(mjcf, tool_frame="tool"))
    m, d, pm = w.mj_model, w.mj_data, w.pin_model
    assert m.nu == 0  # the file's actuators are removed (the OSC applies the torques)
    assert m.body("hyforce_tip").mass[0] == 0.0
    q = np.array([0.3, 0.5, -0.4, 0.2, 0.7, -0.1])
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    pin.framesForwardKinematics(pm, w.pin_data, q)
    # the site "tool" is 0.05 m along l6's z: the tip centre
    np.testing.assert_allclose(w.pin_data.oMf[w.tip_frame].translation, d.xpos[w.tip_body],
                               atol=1e-12)
    np.testing.assert_allclose(d.xpos[w.tip_body], d.site("tool").xpos, atol=1e-12)
    assert np.all(np.isinf(w.tau_limit))  # no effort limits in the file: none


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_user_robot_calibrate_run_compare(kind: str, urdf: Path, mjcf: Path) -> None:
    from hyforce_mj.arm.calibration import calibrate
    from hyforce_mj.loop.run import run
    from hyforce_mj.studies.compare import compare
    from hyforce_mj.studies.robots import nominal_scenario

    path = urdf if kind == "urdf" else mjcf
    sc = nominal_scenario(None, **{kind: str(path), "tool_frame": "tool"})
    cal = calibrate(sc.arm.robot, 10.0, 0.3, config=sc.arm)
    assert abs(cal.ke_error) < 1e-3 and abs(cal.be_error) < 1e-3
    res = run(sc, plant="arm")
    assert res.summary.switches == 1
    assert res.summary.final_force == pytest.approx(5.0, rel=0.01)
    r = compare(sc)
    assert r.max_dx_rel < AGREE and r.force_err_rel < AGREE


def test_relative_paths_are_relative_to_the_scenario_file(tmp_path: Path, urdf: Path) -> None:
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "a.urdf").write_text(urdf.read_text())
    text = (ROOT / "scenarios" / "arm_nominal.toml").read_text()
    text = text.replace('robot = "panda"', 'urdf = "robots/a.urdf"\ntool_frame = "tool"')
    text = text.replace("plate_position = [450.0, 0.0, 300.0]", "")
    (tmp_path / "s.toml").write_text(text)
    sc = load(tmp_path / "s.toml")
    assert sc.arm.urdf == str((tmp_path / "robots" / "a.urdf").resolve())
    assert sc.arm.robot == "a"


def test_user_refusals_name_the_key(tmp_path: Path, urdf: Path, mjcf: Path) -> None:
    from hyforce_mj.arm.model import build_world

    def refused(cfg: dict, key: str, words: str) -> None:
        with pytest.raises(ScenarioError) as e:
            build_world(arm_config_from_dict(cfg))
        _refusal(e, key, words)

    refused({"urdf": str(tmp_path / "nope.urdf"), "tool_frame": "tool"}, "arm.urdf",
            f"no such file: {tmp_path / 'nope.urdf'}")
    refused({"urdf": str(urdf), "tool_frame": "flange"}, "arm.tool_frame",
            "unknown frame 'flange'")
    refused({"mjcf": str(mjcf), "tool_frame": "flange"}, "arm.tool_frame",
            "unknown frame 'flange'")
    refused({"urdf": str(urdf), "tool_frame": "tool", "joints": ["j1", "j9"]}, "arm.joints",
            "unknown joint 'j9'")
    refused({"urdf": str(urdf), "tool_frame": "tool", "joints": ["j1", "j2"]}, "arm.joints",
            "2 controlled joints")
    refused({"urdf": str(urdf), "tool_frame": "tool", "joints": ["j1", "j2", "j3", "j4"]},
            "arm.joints", "needs >= 6")
    # floating base
    text = urdf.read_text().replace('<joint name="j1" type="revolute">',
                                    '<joint name="j1" type="floating">')
    (tmp_path / "float.urdf").write_text(text)
    refused({"urdf": str(tmp_path / "float.urdf"), "tool_frame": "tool"}, "arm.urdf",
            "floating base: joint 'j1' is floating")
    (tmp_path / "free.xml").write_text(MJCF.replace('<body name="base">',
                                                    '<body name="base"><freejoint name="f"/>'))
    refused({"mjcf": str(tmp_path / "free.xml"), "tool_frame": "tool"}, "arm.mjcf",
            "floating base")
    # a mesh that is not there: the path
    text = urdf.read_text().replace('<geometry><box size="0.06 0.06 0.35"/></geometry>',
                                    '<geometry><mesh filename="meshes/l2.stl"/></geometry>')
    (tmp_path / "mesh.urdf").write_text(text)
    refused({"urdf": str(tmp_path / "mesh.urdf"), "tool_frame": "tool"}, "arm.urdf",
            f"mesh not found: {tmp_path / 'meshes' / 'l2.stl'}")


def _stl(path: Path) -> None:
    """A binary STL tetrahedron (10 mm)."""
    import struct

    v = [(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<3f", 0, 0, 0)
        for i in f:
            data += struct.pack("<3f", *v[i])
        data += b"\0\0"
    path.write_bytes(data)


def test_package_meshes_are_found_in_package_dirs(tmp_path: Path, urdf: Path) -> None:
    from hyforce_mj.arm.model import build_world

    (tmp_path / "pkgs" / "my_arm_description" / "meshes").mkdir(parents=True)
    _stl(tmp_path / "pkgs" / "my_arm_description" / "meshes" / "l2.stl")
    text = urdf.read_text().replace(
        '<geometry><box size="0.06 0.06 0.35"/></geometry>',
        '<geometry><mesh filename="package://my_arm_description/meshes/l2.stl"/></geometry>')
    (tmp_path / "pkg.urdf").write_text(text)
    w = build_world(_user(tmp_path / "pkg.urdf", tool_frame="tool",
                          package_dirs=[str(tmp_path / "pkgs")]))
    assert w.mj_model.nmesh == 1 and w.mj_model.body("l2").mass[0] == pytest.approx(3.402)
    with pytest.raises(ScenarioError) as e:
        build_world(_user(tmp_path / "pkg.urdf", tool_frame="tool"))
    _refusal(e, "arm.urdf", "mesh not found: package://my_arm_description/meshes/l2.stl")


def test_scenario_key_refusals() -> None:
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict({"urdf": "a.urdf"})
    _refusal(e, "arm.tool_frame", "missing")
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict({"urdf": "a.urdf", "robot": "ur5", "tool_frame": "t"})
    _refusal(e, "arm.robot", "give either robot or urdf")
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict({"robot": "ur5", "tool_frame": "t"})
    _refusal(e, "arm.tool_frame", "only with arm.urdf or arm.mjcf")
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict({"urdf": "a.urdf", "mjcf": "b.xml", "tool_frame": "t"})
    _refusal(e, "arm.mjcf", "either urdf or mjcf")


def test_unreachable_plate_is_refused(urdf: Path) -> None:
    from hyforce_mj.arm.plant import ArmPlant

    cfg = _user(urdf, tool_frame="tool", plate_position=[2000.0, 0.0, 300.0])
    with pytest.raises(ScenarioError) as e:
        ArmPlant(cfg, ke=10.0, be=0.3)
    _refusal(e, "arm.plate_position", "cannot reach the plate point")


def test_robots_verb_json() -> None:
    r = subprocess.run([sys.executable, "-m", "hyforce_mj.cli", "robots", "--json"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    obj = json.loads(r.stdout)
    runs = {x["name"]: x for x in obj["runs"]}
    assert set(runs) == set(ROBOT_NAMES)
    assert runs["panda"]["joints"] == 7 and runs["panda"]["plate_point_mm"] == [450.0, 0.0, 300.0]
    assert runs["ur5"]["tool_frame"] == "tool0"
    refused = {x["name"]: x["reason"] for x in obj["refused"]}
    assert refused["so100"].startswith("floating base")


def test_a_loader_neither_list_knows_is_derived(monkeypatch: pytest.MonkeyPatch) -> None:
    """A newer example-robot-data's loader (here: xarm7's loader under a new name) is accepted
    by the scenario and derived when the arm is built, as the listed ones are."""
    from example_robot_data import robots_loader

    from hyforce_mj.arm.source import erd_model

    monkeypatch.setitem(robots_loader.ROBOTS, "newarm7", robots_loader.ROBOTS["xarm7"])
    cfg = arm_config_from_dict({"robot": "newarm7"})
    assert cfg.robot == "newarm7"
    new, ref = erd_model("newarm7"), erd_model("xarm7")
    assert new.joints == ref.joints and new.tool_frame == ref.tool_frame
    assert new.plate_point_mm == ref.plate_point_mm
    with pytest.raises(ScenarioError, match="unknown robot 'kuka'"):
        arm_config_from_dict({"robot": "kuka"})


@pytest.mark.slow
def test_a_user_urdf_runs_every_verb(tmp_path: Path, urdf: Path) -> None:
    """The user's URDF (a scenario naming it, relative to the file) through every verb that
    runs an arm: each exits 0 and writes what it says, the runs on the user robot."""
    import json as _json

    from hyforce_mj.cli import main

    (tmp_path / "a.urdf").write_text(urdf.read_text())
    text = (ROOT / "scenarios" / "arm_nominal.toml").read_text()
    text = text.replace('robot = "panda"', 'urdf = "a.urdf"\ntool_frame = "tool"')
    text = text.replace("plate_position = [450.0, 0.0, 300.0]", "")
    text = text.replace("duration = 5.0", "duration = 1.2")
    s = tmp_path / "mine.toml"
    s.write_text(text)
    out = tmp_path / "out"
    q = ["--quiet"]
    assert main(["run", str(s), "--out", str(out / "run")]) == 0
    summary = _json.loads((out / "run" / "summary.json").read_text())
    assert summary["switches"] == 1 and summary["bounces"] == 0
    assert main(["compare", str(s), "--out", str(out / "compare.json")]) == 0
    cmp_ = _json.loads((out / "compare.json").read_text())
    assert cmp_["max_dx_rel"] < AGREE
    assert main(["engines", str(s), "--engines", "reduced,mujoco", "--out",
                 str(out / "engines")]) == 0
    assert main(["calibrate", "--ke", "10", "--be", "0.3", "--urdf", str(s.parent / "a.urdf"),
                 "--tool-frame", "tool", "--out", str(out / "cal.json")]) == 0
    assert abs(_json.loads((out / "cal.json").read_text())["ke_error"]) < 1e-3
    assert main(["sweep", str(s), "--ke", "10", "--laws", "hybrid", "--plant", "arm",
                 "--workers", "1", "--out", str(out / "sweep"), *q]) == 0
    assert main(["montecarlo", str(s), "--sigma", "0.5", "--runs", "1", "--laws", "hybrid",
                 "--plant", "arm", "--workers", "1", "--out", str(out / "mc"), *q]) == 0
    assert main(["basin", str(s), "--x1", "-2:-1:2", "--x2", "0:5:1", "--laws", "hybrid",
                 "--plant", "arm", "--workers", "1", "--out", str(out / "basin"), *q]) == 0
    assert main(["laws", str(s), "--laws", "hybrid,threshold", "--plant", "arm", "--out",
                 str(out / "laws")]) == 0
    assert main(["video", str(s), "--duration", "0.2", "--width", "160", "--height", "120",
                 "--out", str(out / "film.mp4"), *q]) == 0
    assert (out / "film.mp4").stat().st_size > 0
    for folder, name in (("sweep", "table.csv"), ("mc", "montecarlo.csv"), ("basin", "basin.csv"),
                         ("laws", "laws.csv")):
        assert any(p.name == name for p in (out / folder).iterdir()), (folder, name)
