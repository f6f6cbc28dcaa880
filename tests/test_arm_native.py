"""The compiled arm step (hyforce_mj.arm.native) against the Python reference loop.

The native step must build on a machine like CI's (g++ and the wheels' headers): these tests
fail, not skip, when it does not, unless ``HYFORCE_NATIVE=0`` asks for the Python loop.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hyforce_mj.arm import native
from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.errors import RunError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import load
from hyforce_mj.scenario.arm import ArmConfig

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(native.mode() == "0", reason="HYFORCE_NATIVE=0")


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_native_pinocchio_terms_match_python(robot: str) -> None:
    """The C++ model rebuilt from the Python one: M^-1, h, J, pose equal to ~1e-15."""
    p = ArmPlant(ArmConfig(robot=robot), ke=10.0, be=0.3)
    assert p.inner_loop == "native" and isinstance(p.loop, native.NativeStep)
    w = p.world
    pm, pd = w.pin_model, w.pin_data
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(w.q_lower, -np.pi), np.minimum(w.q_upper, np.pi)
    worst = dict.fromkeys(("minv", "bias", "jac", "pose"), 0.0)
    for _ in range(50):
        q, v = rng.uniform(lo, hi), rng.normal(scale=1.5, size=w.nv)
        t = p.loop.terms(q, v)
        minv = pin.computeMinverse(pm, pd, q)
        bias = pin.nonLinearEffects(pm, pd, q, v)
        jac = pin.computeFrameJacobian(pm, pd, q, w.tip_frame, pin.LOCAL_WORLD_ALIGNED)
        pin.framesForwardKinematics(pm, pd, q)
        omf = pd.oMf[w.tip_frame]
        pose = np.concatenate([omf.rotation.ravel(), omf.translation])
        for k, ref in (("minv", minv), ("bias", bias), ("jac", jac), ("pose", pose)):
            worst[k] = max(worst[k], _rel(t[k], ref))
    assert max(worst.values()) < 1e-13, worst


#: sliding: friction (condim 3, the cone's zones) and the moving held reference, on a circle
#: on the tilted plate from 1.23 s (settle 0.5 s) and on a line down it from 1.23 s
SLIDING = {"arm_slide_circle": {"task": {"settle": 0.5}},
           "arm_slide_v50_mu0p2": {"task": {"settle": 0.5, "length": 40.0}}}


def test_step_log3_is_pinocchios() -> None:
    """The step's pose-error log (Pinocchio's log3 without its always-evaluated near-pi branch)
    equals pin.log3 bit for bit: at identity, at tiny, small, large and near-pi angles (each
    branch: Taylor series, acos, pi - expansion, the singular axes) and off-orthonormal R."""
    from hyforce_mj.arm.native import _testing

    rng = np.random.default_rng(11)
    cases = [np.eye(3)]
    for angle in (1e-12, 1e-7, 5e-6, 1e-4, 0.3, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-7, np.pi):
        for _ in range(20):
            axis = rng.normal(size=3)
            cases.append(pin.exp3(angle * axis / np.linalg.norm(axis)))
    cases += [c + rng.normal(scale=1e-9, size=(3, 3)) for c in cases[1:40]]
    for rot in cases:
        mine, ref = _testing.log3(rot), pin.log3(rot)
        assert np.array_equal(mine, ref), (rot, mine, ref)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm_nominal", "arm_ur5", "arm_tilted", "arm_natural_mass",
                                  *SLIDING])
def test_native_run_matches_python_loop(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Whole runs (3 s: approach, impact, switch, regulation; sliding) on both inner loops."""
    sc = load(ROOT / "scenarios" / f"{name}.toml").with_values(run={"duration": 3.0},
                                                                  **SLIDING.get(name, {}))
    out = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("HYFORCE_NATIVE", mode)
        out[mode] = run(sc)
    py, nat = out["0"], out["1"]
    assert py.summary.to_dict()["inner_loop"] == "python" and nat.summary.to_dict()["inner_loop"] == "native"
    a, b = py.solution.trace.array(), nat.solution.trace.array()
    assert a.shape == b.shape
    assert [(j.t, j.q_from, j.q_to) for j in py.solution.jumps] == \
        [(j.t, j.q_from, j.q_to) for j in nat.solution.jumps]
    assert len(py.solution.jumps) >= 1
    x1_scale = max(np.abs(a[:, 2]).max(), 1e-3)
    assert np.abs(a[:, 2] - b[:, 2]).max() < 1e-9 * x1_scale  # x1 [mm]
    assert np.abs(a[:, 3] - b[:, 3]).max() < 1e-8 * max(np.abs(a[:, 3]).max(), 1.0)  # x2
    assert np.abs(a[:, 4] - b[:, 4]).max() < 1e-8 * max(np.abs(a[:, 4]).max(), 1.0)  # fc [N]
    sa, sb = py.summary.to_dict(), nat.summary.to_dict()
    for key in ("physics_steps", "saturated_steps", "other_constraint_steps"):
        assert sa[key] == sb[key], key
    for key in ("max_tangential_drift_mm", "max_force_prediction_error_n", "final_force"):
        if key == "max_force_prediction_error_n" and name in SLIDING:  # rounding: 2e-11 N
            assert sa[key] < 1e-9 and sb[key] < 1e-9
            continue
        assert sb[key] == pytest.approx(sa[key], rel=1e-6, abs=1e-12), key
    assert np.allclose(sb["peak_torque_ratio"], sa["peak_torque_ratio"], rtol=1e-9, atol=1e-15)
    if name in SLIDING:
        assert sa["max_friction_prediction_error_n"] < 1e-6
        assert sb["max_friction_prediction_error_n"] < 1e-6
        la, lb = sa["sliding"], sb["sliding"]
        assert la["window"] == lb["window"] and la["moving_complete"] == lb["moving_complete"]
        for key in ("force_band_max_n", "force_band_rms_n", "tracking_error_max_mm",
                    "tracking_error_rms_mm"):
            assert lb[key] == pytest.approx(la[key], rel=1e-6, abs=1e-12), key
        assert la["friction_ratio"]["min"] > 1 - 1e-12



def _eight_joint_urdf(path: Path) -> None:
    """examples/your_robot.py's arm with two more joints (a roll z after the shoulder, a pitch y
    in the wrist): 8 revolute joints, so nv = 8."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("your_robot", ROOT / "examples" / "your_robot.py")
    ex = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(ex)  # type: ignore[union-attr]
    parts = ['<?xml version="1.0"?>\n<robot name="eight">\n',
             ex.link("base", "cylinder", (0.07, 0.1), 0.05),
             ex.link("l1", "cylinder", (0.05, 0.1), 0.05),
             ex.link("l2", "box", (0.06, 0.06, 0.2), 0.1),
             ex.link("l2b", "box", (0.06, 0.06, 0.15), 0.075),
             ex.link("l3", "box", (0.05, 0.05, 0.3), 0.15),
             ex.link("l4", "cylinder", (0.035, 0.08), 0.04),
             ex.link("l5", "cylinder", (0.035, 0.08), 0.04),
             ex.link("l5b", "cylinder", (0.03, 0.05), 0.025),
             ex.link("l6", "cylinder", (0.03, 0.05), 0.025), '  <link name="tool"/>\n',
             ex.joint("j1", "base", "l1", 0.1, "0 0 1"), ex.joint("j2", "l1", "l2", 0.1, "0 1 0"),
             ex.joint("j2b", "l2", "l2b", 0.2, "0 0 1"), ex.joint("j3", "l2b", "l3", 0.15, "0 1 0"),
             ex.joint("j4", "l3", "l4", 0.3, "0 0 1"), ex.joint("j5", "l4", "l5", 0.08, "0 1 0"),
             ex.joint("j5b", "l5", "l5b", 0.05, "0 1 0"), ex.joint("j6", "l5b", "l6", 0.05, "0 0 1"),
             '  <joint name="tool_joint" type="fixed"><parent link="l6"/><child link="tool"/>'
             '<origin xyz="0 0 0.05"/></joint>\n</robot>\n']
    path.write_text("".join(parts))


@pytest.mark.slow
def test_native_any_nv_matches_python_loop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An 8-joint arm (the step's algebra at a size it does not unroll: 6 and 7 are) runs the
    nominal scenario alike on both inner loops: the same switches, x1 and fc to rounding."""
    from hyforce_mj.studies.robots import nominal_scenario

    path = tmp_path / "eight.urdf"
    _eight_joint_urdf(path)
    sc = nominal_scenario(None, urdf=str(path), tool_frame="tool").with_values(
        run={"duration": 2.0})
    out = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("HYFORCE_NATIVE", mode)
        out[mode] = run(sc)
    py, nat = out["0"], out["1"]
    assert nat.summary.to_dict()["inner_loop"] == "native" and py.arm is not None
    assert len(py.arm.peak_torque_ratio) == 8
    assert [(j.t, j.q_from, j.q_to) for j in py.solution.jumps] == \
        [(j.t, j.q_from, j.q_to) for j in nat.solution.jumps] and len(py.solution.jumps) == 1
    a, b = py.solution.trace.array(), nat.solution.trace.array()
    assert np.abs(a[:, 2] - b[:, 2]).max() < 1e-9 * max(np.abs(a[:, 2]).max(), 1e-3)
    assert np.abs(a[:, 4] - b[:, 4]).max() < 1e-8 * max(np.abs(a[:, 4]).max(), 1.0)

def test_native_divergence_raises_run_error() -> None:
    p = ArmPlant(ArmConfig(), ke=1.0, be=0.0, mass=1.0, x1=-1.0)
    assert p.inner_loop == "native"
    with pytest.raises(RunError, match=r"diverged at t=\d+\.\d+ s, physics step \d+"):
        for _ in range(3000):
            p.step(1e4, 1e-3)
    assert p.metrics()["physics_steps"] > 0


@pytest.mark.slow
def test_native_calibration_reads_applied_force() -> None:
    """calibrate() reads last_applied_force each physics step: same fit on both loops."""
    from hyforce_mj.arm.calibration import calibrate

    res = {}
    for mode in ("0", "1"):
        os.environ["HYFORCE_NATIVE"] = mode
        try:
            res[mode] = calibrate("panda", ke=10.0, be=0.3)
        finally:
            os.environ.pop("HYFORCE_NATIVE", None)
    assert res["1"].ke_identified == pytest.approx(res["0"].ke_identified, rel=1e-9)
    assert res["1"].be_identified == pytest.approx(res["0"].be_identified, rel=1e-7)
    assert res["1"].ke_error < 1e-3


def _fake_compiler(tmp_path: Path) -> Path:
    """A 'compiler' that sleeps, then writes its -o file: tests the lock and the atomic move."""
    script = tmp_path / "fakecxx"
    script.write_text(textwrap.dedent("""\
        #!/bin/sh
        if [ "$1" = "--version" ]; then echo fakecxx 1.0; exit 0; fi
        echo run >> "$(dirname "$0")/calls"
        sleep 1
        while [ "$#" -gt 0 ]; do if [ "$1" = "-o" ]; then shift; echo lib > "$1"; fi; shift; done
        """))
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return script


@pytest.mark.slow
def test_build_is_locked_and_atomic(tmp_path: Path) -> None:
    """Two processes building at once compile once; the cached file is whole."""
    cxx = _fake_compiler(tmp_path)
    env = dict(os.environ, CXX=str(cxx), HYFORCE_CACHE=str(tmp_path / "cache"))
    code = "from hyforce_mj.arm import native; print(native.build(quiet=True))"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              text=True) for _ in range(2)]
    paths = {p.communicate(timeout=120)[0].strip() for p in procs}
    assert all(p.returncode == 0 for p in procs)
    assert len(paths) == 1
    (path,) = paths
    assert Path(path).read_text() == "lib\n"
    assert (tmp_path / "calls").read_text().count("run") == 1
    assert not list((tmp_path / "cache").glob("*.tmp"))


def test_unavailable_compiler_falls_back_or_fails(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """auto: the Python loop with one warning; HYFORCE_NATIVE=1: a clear error."""
    bad = tmp_path / "badcxx"
    bad.write_text("#!/bin/sh\nif [ \"$1\" = --version ]; then echo bad; exit 0; fi\n"
                   "echo 'x.cpp:1:1: error: nothing works' >&2; exit 1\n")
    bad.chmod(0o755)
    monkeypatch.setenv("CXX", str(bad))
    monkeypatch.setenv("HYFORCE_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native.library, "_LIB", None)
    monkeypatch.setattr(native.step, "_WARNED", False)
    monkeypatch.setenv("HYFORCE_NATIVE", "1")
    with pytest.raises(native.NativeUnavailable, match="compilation failed: .*nothing works"):
        ArmPlant(ArmConfig(), ke=10.0, be=0.3)
    monkeypatch.setenv("HYFORCE_NATIVE", "auto")
    p = ArmPlant(ArmConfig(), ke=10.0, be=0.3)
    assert p.inner_loop == "python"
    p.step(0.0, 1e-3)
    assert not list((tmp_path / "cache").glob("*.so"))


def test_bad_native_mode_is_refused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.cli import main
    from hyforce_mj.errors import InputError

    monkeypatch.setenv("HYFORCE_NATIVE", "fast")
    with pytest.raises(InputError, match="HYFORCE_NATIVE"):
        native.mode()
    out = tmp_path / "o"
    assert main(["run", str(ROOT / "scenarios" / "arm_nominal.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "HYFORCE_NATIVE" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_self_check_refuses_a_disagreeing_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """A compiled step whose M^-1 disagrees with Pinocchio's Python one is not used."""
    terms = native.NativeStep.terms

    def bad(self: native.NativeStep, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
        t = terms(self, q, v)
        t["minv"] = t["minv"] * (1 + 1e-6)
        return t

    monkeypatch.setattr(native.NativeStep, "terms", bad)
    monkeypatch.setenv("HYFORCE_NATIVE", "1")
    with pytest.raises(native.NativeUnavailable, match="self-check failed: minv"):
        ArmPlant(ArmConfig(), ke=10.0, be=0.3)
    monkeypatch.setenv("HYFORCE_NATIVE", "auto")
    monkeypatch.setattr(native.step, "_WARNED", False)
    assert ArmPlant(ArmConfig(), ke=10.0, be=0.3).inner_loop == "python"


def test_native_built_when_expected() -> None:
    """With a C++ compiler on PATH (and HYFORCE_NATIVE not 0) the arm must run native: a
    failed build or self-check fails the suite instead of silently testing the Python loop."""
    from conftest import inner_loop_status

    st = inner_loop_status()
    if native.compiler() is None:
        assert st.inner_loop == "python" and "compiler" in st.reason
        return
    assert st.inner_loop == "native", st.reason
    assert st.self_check_error is not None and st.self_check_error <= native.SELF_CHECK_TOL
    assert set(st.robots) == {"panda", "ur5"}


def test_header_layout_is_the_librarys() -> None:
    """The Python side reads hystep.h; the library reports the same layout and ABI."""
    lib = native.load()
    lay = native.layout()
    assert lib.hy_abi_version() == lay.abi
    assert lib.hy_layout().decode() == lay.signature()
    names = [n for n, _ in lay.out]
    assert names[:2] == ["p", "twist"] and names[-1] == "peak"
    at = lay.offsets("out", 7, 7)
    assert at["peak"] == slice(at["steps"].stop, at["steps"].stop + 7)
    assert lay.offsets("config", 7, 7)["placement"].stop - \
        lay.offsets("config", 7, 7)["placement"].start == 84


def test_a_header_that_disagrees_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """A library built from another interface is not called."""
    lay = native.layout()
    other = native.Layout(lay.abi + 1, lay.config, lay.out)
    monkeypatch.setattr(native.abi, "layout", lambda: other)
    monkeypatch.setattr(native.library, "_LIB", None)
    with pytest.raises(native.NativeUnavailable, match="does not match hystep.h"):
        native.load()


def test_capture_restores_the_users_passive_callback() -> None:
    """The documented callback route to MuJoCo's raw model/data leaves a user's own
    mjcb_passive installed (and not called by the capture), and a step bound without a
    capture is refused."""
    import mujoco

    p = ArmPlant(ArmConfig(), ke=10.0, be=0.3, inner_loop="python")
    calls = []

    def mine(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        calls.append(d.time)

    mujoco.set_mjcb_passive(mine)
    try:
        p.set_inner_loop("native")
        assert mujoco.get_mjcb_passive() is mine and calls == []
        assert p.inner_loop == "native"
        p.step(0.0, 1e-3)  # MuJoCo's passive stage, inside the compiled step, calls it
        assert len(calls) == 4
    finally:
        mujoco.set_mjcb_passive(None)
    lib = native.load()
    buf = np.zeros(4)
    assert not lib.hy_create(7, 7, native.abi.dp(buf), native.abi.dp(buf))  # nothing captured


def test_prototypes_are_the_headers() -> None:
    """One table per symbol set, equal to hystep.h's extern "C" declarations (names, arity,
    types); the hooks are declared HY_TEST_API and named by no module but _testing."""
    decl = native.abi.declarations(native.HEADER.read_text())
    assert decl == {"HY_API": native.abi.PROTOTYPES, "HY_TEST_API": native.abi.TESTING}
    assert set(native.abi.TESTING) == {"hy_floor", "hy_capture_waiting", "hy_log3"}
    assert not set(native.abi.TESTING) & set(native.abi.PROTOTYPES)
    folder = native.HEADER.parent
    for py in folder.glob("*.py"):
        if py.name not in ("_testing.py", "abi.py"):
            text = py.read_text()
            assert not [n for n in native.abi.TESTING if n in text], py.name
    # the check sees a changed signature: hy_step with a third argument type and one more
    text = native.HEADER.read_text()
    assert "HY_API int hy_step(void* h, double u, int n);" in text
    for changed in ("HY_API int hy_step(void* h, double u, double n);",
                    "HY_API int hy_step(void* h, double u, int n, int k);",
                    "HY_API void hy_step(void* h, double u, int n);",
                    "HY_TEST_API int hy_step(void* h, double u, int n);"):
        other = native.abi.declarations(text.replace(
            "HY_API int hy_step(void* h, double u, int n);", changed))
        assert other != decl, changed
    with pytest.raises(native.NativeUnavailable, match="hy_step: C type 'float'"):
        native.abi.declarations(text.replace("double u, int n);", "float u, int n);"))


#: a damped pendulum of another user, stepped by another thread (dt = 2 ms)
_PENDULUM = """<mujoco><option timestep="0.002"/><worldbody><body><joint type="hinge"
  damping="0.1"/><geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.05" mass="1"/></body>
  </worldbody></mujoco>"""


def test_capture_leaves_another_threads_passive_callback(monkeypatch: pytest.MonkeyPatch) -> None:
    """mjcb_passive is process-global: while the capture's window is open (hy_capture
    installed), another thread steps its own model with its own callback. Forced into the
    window (its first step waits in hy_capture), its callback is still called once per step,
    at the step's start time k dt, never for the arm, and is installed afterwards."""
    import mujoco

    from hyforce_mj.arm.native import _testing
    from hyforce_mj.arm.native.step import _Relay

    p = ArmPlant(ArmConfig(), ke=10.0, be=0.3, inner_loop="python")
    m2 = mujoco.MjModel.from_xml_string(_PENDULUM)
    d2 = mujoco.MjData(m2)
    d2.qpos[0] = 0.5
    times: list[float] = []
    arm: list[float] = []

    def theirs(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        (times if m is m2 else arm).append(d.time)

    n, go, errors = 20, threading.Event(), []

    def stepper() -> None:
        go.wait(60)
        try:
            for _ in range(n):
                mujoco.mj_step(m2, d2)
        except Exception as e:  # noqa: BLE001  (reported below)
            errors.append(e)

    real, seen = mujoco.mj_passive, {}

    def window(m: mujoco.MjModel, d: mujoco.MjData) -> None:  # the capture's mj_passive
        seen["installed"] = mujoco.get_mjcb_passive()
        go.set()
        deadline = time.monotonic() + 60
        while _testing.capture_waiting() < 1:  # the other step is inside the window
            assert time.monotonic() < deadline, "the other thread never reached hy_capture"
            time.sleep(1e-3)
        seen["called_in_window"] = len(times)
        real(m, d)

    t = threading.Thread(target=stepper, daemon=True)
    mujoco.set_mjcb_passive(theirs)
    try:
        t.start()
        monkeypatch.setattr(mujoco, "mj_passive", window)
        p.set_inner_loop("native")
        monkeypatch.setattr(mujoco, "mj_passive", real)
        t.join(60)
        assert not t.is_alive() and errors == []
        assert isinstance(seen["installed"], _Relay) and seen["called_in_window"] == 0
        assert len(times) == n
        assert times == pytest.approx([k * m2.opt.timestep for k in range(n)], abs=1e-12)
        assert mujoco.get_mjcb_passive() is theirs and arm == []
        assert _testing.capture_waiting() == 0
        assert p.inner_loop == "native"
        p.step(0.0, 1e-3)  # the arm's own 4 physics steps call it too, now
        assert len(arm) == 4 and len(times) == n
    finally:
        mujoco.set_mjcb_passive(None)
    # a thread whose bindings trampoline read mjcb_passive just before the capture installed
    # the relay is handed the previous callback
    relay = _Relay(0)
    relay.prev = lambda m, d: times.append(-1.0)
    relay(m2, d2)
    assert times[-1] == -1.0


def test_cache_key_follows_the_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The cached library's name hashes hystep.cpp and hystep.h: an edit of either is a new
    build, and the same bytes are the same library."""
    src, hdr = tmp_path / "hystep.cpp", tmp_path / "hystep.h"
    monkeypatch.setattr(native.library, "SOURCE", src)
    monkeypatch.setattr(native.library, "HEADER", hdr)
    monkeypatch.setenv("HYFORCE_CACHE", str(tmp_path / "cache"))

    def key(cpp: str, h: str) -> Path:
        src.write_text(cpp)
        hdr.write_text(h)
        return native.library_path()

    cpp, h = native.SOURCE.read_text(), native.HEADER.read_text()
    first = key(cpp, h)
    assert first.parent == tmp_path / "cache" and first.name.startswith("hystep-")
    assert key(cpp + "\n// edited\n", h) != first
    assert key(cpp, h + "\n// edited\n") != first
    assert key(cpp, h) == first
