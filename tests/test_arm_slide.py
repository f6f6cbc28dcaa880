"""Force regulation while sliding on the arm (issue 15, item 2): [task], environment.mu.

Independent references: the quintic ramp's closed form and finite differences; the path's
geometry (plane, radius, centripetal acceleration); a 1-D semi-implicit Euler simulation of the
PD with feed-forward (the tracking error); MuJoCo's own mj_contactForce and solver (the friction
on the cone, the closed-form same-step force); MuJoCo's documented elliptic middle-zone force
(the sliding-speed normal shift ``(mu b_t v - mu^2 fd / impratio) / ke``); today's code path
(bit-identical traces without friction and task); the reduced model (compare's bounds).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hyforce_mj.arm.model import plate_rotation
from hyforce_mj.arm.sliding import samples
from hyforce_mj.errors import InputError, ScenarioError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import from_dict, load
from hyforce_mj.scenario.task import Motion, TaskConfig, ramp_profile, task_config_from_dict
from hyforce_mj.studies.compare import compare
from hyforce_mj.studies.slide import Case, run_case

ROOT = Path(__file__).resolve().parents[1]
SLIDE = ROOT / "scenarios" / "arm_slide_v50_mu0p5.toml"
#: a shorter line (40 mm at 50 mm/s: 1.3 s of motion from t0 = 2.73 s) to keep the runs short
SHORT = {"task": {"length": 40.0}, "run": {"duration": 4.25}}


def _sc(**changes: dict) -> object:
    sc = load(SLIDE).with_values(**SHORT)
    return sc.with_values(**changes) if changes else sc


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple]:
    """The short line at 50 mm/s: mu 0 and 0.5, and the static press at mu 0 and 0.5."""
    sc = _sc()
    out = {}
    for case in (Case("slide", 50.0, 0.0), Case("slide", 50.0, 0.5), Case("static", 0.0, 0.0),
                 Case("static", 0.0, 0.5)):
        out[case.label] = run_case(sc, case, 4.25)
    return out


# ------------------------------------------------------------------------------- the schema
@pytest.mark.parametrize("table, field", [
    ({"path": "spiral"}, "task.path"),
    ({"pat": "line"}, "task.pat"),
    ({"path": "line", "speed": 0.0}, "task.speed"),
    ({"path": "line", "speed": -5.0}, "task.speed"),
    ({"path": "line", "speed": "fast"}, "task.speed"),
    ({"path": "line", "ramp": 0.0}, "task.ramp"),
    ({"path": "line", "start": "later"}, "task.start"),
    ({"path": "line", "start": -1.0}, "task.start"),
    ({"path": "line", "settle": -1.0}, "task.settle"),
    ({"path": "line", "length": 5.0, "speed": 20.0, "ramp": 0.5}, "task.length"),
    ({"path": "circle", "radius": 0.0}, "task.radius"),
    ({"path": "line", "direction_deg": math.inf}, "task.direction_deg"),
])
def test_task_validation_names_the_field(table: dict, field: str) -> None:
    with pytest.raises(ScenarioError) as e:
        task_config_from_dict(table)
    assert e.value.field == field and "\n" not in str(e.value)


@pytest.mark.parametrize("changes, field", [
    ({"environment": {"mu": -0.1}}, "environment.mu"),
    ({"environment": {"mu": 1e-7}}, "environment.mu"),
    ({"environment": {"mu": 20.0}}, "environment.mu"),
    ({"environment": {"mu": 0.5}, "arm": {"inertia": "natural"}}, "environment.mu"),
    ({"arm": {"friction_damping": 0.0}}, "arm.friction_damping"),
    ({"arm": {"impratio": 0.5}}, "arm.impratio"),
    ({"task": {"speed": 2000.0}}, "task.speed"),
])
def test_scenario_refuses_bad_friction_and_task(changes: dict, field: str) -> None:
    with pytest.raises(InputError) as e:
        load(SLIDE).with_values(**changes)
    assert e.value.field == field


def test_cli_bad_task_exit_2_nothing_written(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(SLIDE.read_text().replace('path = "line"', 'path = "zigzag"'))
    out = tmp_path / "o"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "task.path" in err[0]
    assert not out.exists()


def test_defaults_and_resolved_length() -> None:
    t = task_config_from_dict({"path": "circle", "radius": 40.0})
    assert t.length == pytest.approx(2 * math.pi * 40.0) and t.start == "switch"
    assert t.settle == 2.0 and t.ramp == 0.5 and t.speed == 20.0
    assert task_config_from_dict({"path": "line"}).length == 100.0
    assert task_config_from_dict({}).moving is False
    sc = load(SLIDE)
    assert sc.task.path == "line" and sc.environment.mu == 0.5
    from hyforce_mj.scenario import to_dict

    assert to_dict(sc)["task"]["length"] == 100.0


# ---------------------------------------------------------------------------- the reference
def test_ramp_profile_closed_form_and_derivatives() -> None:
    v, ramp, length = 0.05, 0.5, 0.1
    end = ramp + length / v
    t = np.linspace(-0.2, end + 0.2, 200_001)
    s, sd, sdd = ramp_profile(t, v, ramp, length)
    h = t[1] - t[0]
    assert s[0] == 0.0 and s[-1] == pytest.approx(length, rel=1e-15)
    assert sd.max() == pytest.approx(v, rel=1e-15) and sd.min() == 0.0
    # derivatives by central differences (the profile is C^2: s'' continuous, 0 at the ends)
    assert np.max(np.abs(np.gradient(s, h) - sd)) < 1e-8
    assert np.max(np.abs(np.gradient(sd, h) - sdd)) < 1e-5 * v / ramp
    assert np.max(np.abs(np.diff(sdd))) < 1e-3 * v / ramp  # no jump in the feed-forward
    assert sdd.max() == pytest.approx(1.875 * v / ramp, rel=1e-6)  # S'(1/2) = 15/8
    i = np.searchsorted(t, ramp)
    assert s[i] == pytest.approx(0.5 * v * ramp + v * (t[i] - ramp), rel=1e-12)


@pytest.mark.parametrize("path", ["line", "circle"])
def test_reference_lies_in_the_tilted_plane(path: str) -> None:
    n = np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))])
    rot = plate_rotation(n)
    cfg = task_config_from_dict({"path": path, "speed": 30.0, "radius": 40.0,
                                 "direction_deg": 25.0, "start": 1.0})
    p0 = np.array([0.45, 0.0, 0.32])
    mo = Motion(cfg, p0, rot, dh=40.0)
    t = np.linspace(0.0, 1.0 + cfg.duration + 0.5, 20_001)
    ref = mo.reference(t)
    p, v, a = ref[:, :3], ref[:, 3:6], ref[:, 6:9]
    s, sd, sdd = ramp_profile(t - 1.0, 0.03, 0.5, cfg.length * 1e-3)
    assert np.max(np.abs((p - p0) @ n)) < 1e-14 and np.max(np.abs(v @ n)) < 1e-15
    assert np.max(np.abs(a @ n)) < 1e-14
    assert np.allclose(np.linalg.norm(v, axis=1), sd, rtol=0, atol=1e-15)
    d = math.cos(math.radians(25)) * rot[:, 0] + math.sin(math.radians(25)) * rot[:, 1]
    assert np.allclose(v[t < 1.05], np.outer(sd[t < 1.05], d), rtol=0, atol=1e-7)  # along d
    if path == "line":
        assert np.allclose(p, p0 + np.outer(s, d), rtol=0, atol=1e-15)
    else:
        c = p0 - 0.04 * np.cross(d, n)
        assert np.allclose(np.linalg.norm(p - c, axis=1), 0.04, rtol=0, atol=1e-15)
        assert np.allclose(p[-1], p0, atol=1e-12)  # one full turn
        radial = (c - p) / 0.04
        assert np.allclose(np.sum(a * radial, axis=1), sd ** 2 / 0.04, atol=1e-12)
        assert np.cross(v[t > 1.6][0], a[t > 1.6][0]) @ n > 0  # counter-clockwise about n
    held = mo.held(t)
    assert np.allclose(held[:, 3:], a + 40.0 * v, rtol=0, atol=1e-15)


# ------------------------------------------------------------------- today's code path kept
@pytest.mark.slow
def test_frictionless_static_task_is_bit_identical_to_no_task() -> None:
    """mu = 0 and [task] path = "none" change nothing: the trace is bit for bit today's
    (the code path without both); the task only adds the summary's sliding block."""
    sc = load(ROOT / "scenarios" / "arm_tilted.toml").with_values(run={"duration": 2.0})
    plain = run(sc)
    dressed = run(sc.with_values(environment={"mu": 0.0}, task={"path": "none",
                                                                 "settle": 0.5}))
    a, b = plain.solution.trace.array(), dressed.solution.trace.array()
    assert a.shape == b.shape and np.array_equal(a, b)
    sa, sb = plain.summary(), dressed.summary()
    assert "sliding" not in sa and sb["sliding"]["started"] is True
    for k in ("max_tangential_drift_mm", "max_force_prediction_error_n", "peak_torque_ratio",
              "physics_steps", "switch_times"):
        assert sa[k] == sb[k], k


@pytest.mark.slow
def test_static_task_with_friction_changes_no_trace() -> None:
    """With mu > 0 a static [task] only records: the trace equals the one without [task]."""
    sc = load(ROOT / "scenarios" / "arm_slide_static.toml").with_values(run={"duration": 2.0})
    raw = {k: dict(v) for k, v in sc.raw.items() if k != "task"}
    a = run(from_dict(raw)).solution.trace.array()
    b = run(sc).solution.trace.array()
    assert np.array_equal(a, b)


# --------------------------------------------------------------------------- the tracking
def _discrete_pd(t0: float, t_end: float, dt: float, kh: float, dh: float, v: float,
                 ramp: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The tangential error of a unit mass under a_k = a_ref - kh (p - p_ref) - dh (v - v_ref)
    with MuJoCo's semi-implicit Euler (v += dt a; p += dt v) at the physics rate [m]."""
    n = int(round((t_end - t0) / dt)) + 1
    tk = t0 + dt * np.arange(n)
    s, sd, sdd = ramp_profile(tk - t0, v, ramp, length)
    p, w = np.zeros(n), np.zeros(n)
    for k in range(n - 1):
        a = sdd[k] - kh * (p[k] - s[k]) - dh * (w[k] - sd[k])
        w[k + 1] = w[k] + dt * a
        p[k + 1] = p[k] + dt * w[k + 1]
    return tk, p - s


@pytest.mark.slow
@pytest.mark.parametrize("case", ["v50_mu0", "v50_mu0.5"])
def test_tracking_error_is_the_discrete_pd(runs: dict, case: str) -> None:
    """The arm's tangential error follows the 1-D semi-implicit Euler PD model (the half-step
    velocity offset through the damping: ~dh dt a/(2 kh), 0 at constant speed) within 2 % of
    its peak, below dt v/2; friction does not change it (the shaped loop cancels it)."""
    res, lg = runs[case]
    sc = res.scenario
    t0 = res.summary()["sliding"]["window"][0]
    dt, kh, dh = sc.arm.timestep, sc.arm.hold_stiffness, sc.arm.hold_damping
    tk, e = _discrete_pd(t0, sc.run.duration, dt, kh, dh, 0.05, 0.5, 0.04)
    m = lg[:, 0] >= t0
    e_arm = lg[m, 1] - lg[m, 3]  # along t1 = the direction (direction_deg = 0) [mm]
    e_ref = 1e3 * np.interp(lg[m, 0], tk, e)
    peak = np.abs(e_ref).max()
    assert 1.5e-3 < peak < 2.5e-3  # mm
    assert np.max(np.abs(e_arm - e_ref)) < 0.02 * peak
    assert np.max(np.abs(lg[m, 2] - lg[m, 4])) < 0.01 * peak  # across the path
    sl = res.summary()["sliding"]
    assert sl["tracking_error_max_mm"] < 1e3 * dt * 0.05 / 2
    other = runs["v50_mu0" if case.endswith("0.5") else "v50_mu0.5"][0].summary()["sliding"]
    assert sl["tracking_error_max_mm"] == pytest.approx(other["tracking_error_max_mm"], rel=1e-5)


# ------------------------------------------------------------------------------ the contact
@pytest.mark.slow
def test_friction_on_the_cone_and_the_same_step_force() -> None:
    """Mid-cruise: MuJoCo's own solve (mj_forward under the OSC torque, mj_contactForce)
    gives |f_t| = mu f_n (elliptic cone, sliding) opposite to the contact point's tangential
    velocity, and equals the closed-form same-step force (osc.cone_force)."""
    sc = _sc().with_values(run={"duration": 3.4})  # cruise: [t0 + 0.5, t0 + 0.8], t0 = 2.73 s
    box: list = []
    res = run(sc, observer=lambda plant, *a: box.append(plant) if not box else None)
    assert res.summary()["switches"] == 1
    plant = box[0]
    plant.set_inner_loop("python")
    w, o = plant.world, plant.osc
    m, d = w.mj_model, w.mj_data
    u = plant.command
    fn, f1, f2 = o.forces(u)
    o.torque_into(d.qfrc_applied, u)
    mujoco.mj_forward(m, d)
    f = np.zeros(6)
    mujoco.mj_contactForce(m, d, 0, f)
    assert d.efc_state[o.c_row] == int(mujoco.mjtConstraintState.mjCNSTRSTATE_CONE)
    assert np.hypot(f[1], f[2]) == pytest.approx(0.5 * f[0], rel=1e-12)
    assert f[0] == pytest.approx(5.0, abs=2e-3)
    assert np.max(np.abs(f[:3] - (fn, f1, f2))) < 1e-9
    # MuJoCo's contact frame: rows normal (from geom1 = tip to geom2 = plate), t1, t2; f acts
    # on geom2, -f on the tip
    frame = d.contact.frame[0].reshape(3, 3)
    assert frame[0] @ w.plate_normal == pytest.approx(-1.0, abs=1e-12)
    vel = np.zeros(6)  # the tip's (angular, linear) velocity, world frame, at the geom centre
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, w.tip_geom, vel, 0)
    v_t = frame[1:] @ (vel[3:] + np.cross(vel[:3], d.contact.pos[0] - d.geom_xpos[w.tip_geom]))
    assert np.linalg.norm(v_t) == pytest.approx(0.05, rel=1e-3)  # cruising at 50 mm/s
    cos = float((-f[1:3]) @ v_t / (np.linalg.norm(f[1:3]) * np.linalg.norm(v_t)))
    assert cos < -1 + 1e-6  # the friction on the tip opposes its velocity


@pytest.mark.slow
def test_sliding_normal_shift_is_the_soft_cone_bias() -> None:
    """MuJoCo's sliding normal force f_n = (f_KV + mu D_n |jar_t|)/(1 + mu^2/impratio) with
    D_n |jar_t| = b_t |v| while cruising: the force loop keeps f_n = fd, so x1 sits lower by
    (mu b_t v - mu^2 fd / impratio)/ke than at mu = 0. Checked for the calibrated friction rows
    (b_t = 2e-4 N*s/mm, impratio 1e4) and MuJoCo's defaults (b_t = be, impratio 1)."""
    base = load(ROOT / "scenarios" / "arm_slide_v20_mu0p5.toml").with_values(
        task={"length": 60.0}, run={"duration": 6.5})
    twin, _ = run_case(base, Case("slide", 20.0, 0.0), 6.5)
    t0 = twin.summary()["sliding"]["window"][0]
    cruise = (t0 + 1.5, t0 + 0.5 + 60.0 / 20.0 - 0.5)  # 1 s after the ramp's end
    b = samples(twin.solution.data)
    keep = (b[:, 0] > cruise[0]) & (b[:, 0] < cruise[1])
    for kind, bt, ir, band in (("slide", 2e-4, 1e4, 1e-5), ("default_rows", 0.3, 1.0, 2e-2)):
        res, _ = run_case(base, Case(kind, 20.0, 0.5), 6.5)
        a = samples(res.solution.data)
        shift = float(np.mean(b[keep, 2] - a[keep, 2]))
        expect = (0.5 * bt * 20.0 - 0.25 * 5.0 / ir) / 10.0  # mm
        assert shift == pytest.approx(expect, rel=0.02), kind
        assert np.max(np.abs(a[keep, 4] - 5.0)) < band, kind  # f_n still regulated


@pytest.mark.slow
def test_sliding_band_at_mu0_is_the_static_press_up_to_first_order_in_dt() -> None:
    """At mu = 0 sliding leaves the normal force as in the static press but for the Euler
    step's O(dt) term: max |fc_slide - fc_static| over the motion halves with the timestep."""
    diffs = []
    for dt in (2.5e-4, 1.25e-4):
        sc = _sc(arm={"timestep": dt})
        slide, _ = run_case(sc, Case("slide", 50.0, 0.0), 4.25)
        static, _ = run_case(sc, Case("static", 0.0, 0.0), 4.25)
        win = slide.summary()["sliding"]["window"]
        a, b = samples(slide.solution.data), samples(static.solution.data)
        keep = (a[:, 0] >= win[0]) & (a[:, 0] <= win[1])
        diffs.append(float(np.max(np.abs(a[keep, 4] - b[keep, 4]))))
    assert diffs[0] < 5e-4  # N, at the default step
    assert 1.8 < diffs[0] / diffs[1] < 2.2, diffs


@pytest.mark.slow
def test_static_creep_is_below_the_leak_bound(runs: dict) -> None:
    """Static press on the 30-degree plate, mu = 0.5: the shaped loop cancels the friction
    rows, so what friction can add to the frictionless drift is the prediction error's:
    a critically damped PD (L1 norm of its impulse response 1/kh) under
    |J M^-1 J_c^T (f_applied - f_predicted)| gives |e| <= sigma_max * df / kh."""
    res0, _ = runs["static_mu0"]
    res, _ = runs["static_mu0.5"]
    s, s0 = res.summary(), res0.summary()
    assert s["sliding"]["creep_max_mm"] is not None and s["sliding"]["window"][1] > 4.0
    df = max(s["max_force_prediction_error_n"], s["max_friction_prediction_error_n"]) * math.sqrt(3)
    sc = res.scenario
    from hyforce_mj.arm.plant import ArmPlant

    o = ArmPlant(sc.arm, ke=10.0, be=0.3, mu=0.5, x1=0.5).osc  # pressed: the rows exist
    assert o.contact
    jc = np.vstack([o.jc, o.jt])
    sigma = float(np.linalg.norm(o.jac[:3] @ o.minv @ jc.T, 2))
    bound_mm = 1e3 * sigma * df / sc.arm.hold_stiffness
    assert s["sliding"]["creep_max_mm"] <= s0["sliding"]["creep_max_mm"] + bound_mm
    assert s["sliding"]["creep_max_mm"] < 1e-9  # mm
    assert s["max_tangential_drift_mm"] < 1e-3


@pytest.mark.slow
def test_prediction_errors_and_no_false_release(runs: dict) -> None:
    for label in ("v50_mu0.5", "static_mu0.5"):
        s = runs[label][0].summary()
        assert s["max_force_prediction_error_n"] < 1e-9
        assert s["max_friction_prediction_error_n"] < 1e-6
        assert s["sliding"]["false_releases"] == 0 and s["switches"] == 1
        assert s["saturated_steps"] == 0 and max(s["peak_torque_ratio"]) < 0.6
    sl = runs["v50_mu0.5"][0].summary()["sliding"]
    assert sl["friction_ratio"]["min"] > 1 - 1e-12 and sl["friction_ratio"]["max"] < 1 + 1e-12
    assert sl["moving_complete"] and sl["force_band_max_n"] < 1e-3


@pytest.mark.slow
def test_frictionless_slide_matches_the_reduced_model() -> None:
    """compare's bounds on the mu = 0 slide: dx1 <= 1 % of fd/ke, force <= 2 % of fd."""
    r = compare(_sc(environment={"mu": 0.0}))
    assert r["switches"]["arm"] == r["switches"]["reduced"] == 1
    assert r["bounces"]["arm"] == r["bounces"]["reduced"] == 0
    assert r["max_dx_rel"] <= 0.01 and r["force_err_rel"] <= 0.02
    assert r["switch_time_diff_max"] <= 1e-3 + 1e-12
    assert r["arm"]["sliding"]["moving_complete"]


def test_false_release_definition() -> None:
    """A switch q 1 -> 0 counts as a false release only while the true x1 >= 0."""
    from hyforce_mj.arm.sliding import false_releases
    from hyforce_mj.sim.trajectory import Jump, Solution, Trace

    tr = Trace()
    for t, x1 in ((0.0, -0.1), (1.0, 0.2), (2.0, -0.05)):
        tr.add(t, 0, x1, 0.0, 0.0, 0.0, 1, 0.0)
    jumps = [Jump(1.0, 0, 1, 0, "fc", 0.1), Jump(2.0, 1, 1, 0, "fc", 0.0),
             Jump(0.0, 2, 0, 1, "fc", 2.0)]
    assert false_releases(Solution(tr, jumps, [], "time")) == [1.0]


# ----------------------------------------------------------------------------- the outputs
@pytest.mark.slow
def test_run_folder_summary_has_the_sliding_block(tmp_path: Path) -> None:
    import json

    from hyforce_mj.viz.runfolder import write_run

    res = run(_sc(run={"duration": 3.0}, task={"length": 30.0}))
    write_run(res, tmp_path / "r")
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    sl = s["sliding"]
    for key in ("path", "speed", "mu", "window", "force_band_max_n", "force_band_rms_n",
                "tracking_error_max_mm", "tracking_error_rms_mm", "false_releases",
                "creep_max_mm", "friction_ratio", "definitions"):
        assert key in sl, key
    assert "compare_with" in sl["definitions"] and sl["mu"] == 0.5
    assert s["scenario_resolved"]["task"]["path"] == "line"
    assert s["max_friction_prediction_error_n"] < 1e-6


@pytest.mark.slow
def test_study_writes_tables_and_figures(tmp_path: Path) -> None:
    from PIL import Image

    from hyforce_mj.studies.slide import ROW_KEYS, study
    from hyforce_mj.studies.slide_report import write

    st = study(_sc(task={"length": 15.0, "settle": 0.5, "speed": 30.0}), speeds=(30.0,),
               mus=(0.5,))
    labels = [r["case"] for r in st.rows]
    assert labels == ["v30_mu0", "v30_mu0.5", "static_mu0", "static_mu0.5"]
    assert st.duration >= 0.731 + 0.5 + 0.5 + 0.5 + 15.0 / 30.0
    by = {r["case"]: r for r in st.rows}
    assert by["v30_mu0.5"]["mu0_max_dfc_n"] is not None
    assert by["v30_mu0.5"]["static_band_max_n"] is not None
    assert by["static_mu0.5"]["creep_max_mm"] < 1e-6  # settle 0.5 s: the impact's tail
    assert by["v30_mu0"]["reduced_window_dx_rel"] < 0.01
    files = write(st, tmp_path / "slide")
    assert {f.name for f in files} == {"slide.json", "slide.csv", "slide.md", "force.png",
                                       "path.png", "tracking.png"}
    assert (tmp_path / "slide" / "slide.csv").read_text().splitlines()[0] == ",".join(ROW_KEYS)
    # what the measurement was: noise-free, sampled at the arm's control period (issue 25.2)
    sensor = json.loads((tmp_path / "slide" / "slide.json").read_text())["sensor"]
    assert sensor["text"] == "sensor: noise-free, every 1 ms" and sensor["ideal"]
    assert sensor["text"] in (tmp_path / "slide" / "slide.md").read_text()
    for png in ("force.png", "path.png", "tracking.png"):
        with Image.open(tmp_path / "slide" / png) as im:
            assert im.format == "PNG" and len(np.unique(np.asarray(im.convert("L")))) > 20
    # a user's folder (issue 25): refused without force, kept byte for byte with it
    mine = tmp_path / "paper"
    (mine / "figs").mkdir(parents=True)
    (mine / "paper.tex").write_text("draft\n")
    (mine / "figs" / "a.pdf").write_bytes(b"pdf")
    with pytest.raises(InputError, match="paper.tex"):
        write(st, mine)
    assert sorted(p.name for p in mine.iterdir()) == ["figs", "paper.tex"]
    write(st, mine, force=True)
    assert (mine / "paper.tex").read_text() == "draft\n"
    assert (mine / "figs" / "a.pdf").read_bytes() == b"pdf"
    assert {p.name for p in mine.iterdir() if not p.name.startswith(".")} == \
        {"figs", "paper.tex", *(f.name for f in files)}
    with pytest.raises(InputError, match="task.path"):
        study(load(ROOT / "scenarios" / "arm_slide_static.toml"))


def test_natural_inertia_with_friction_is_refused() -> None:
    from hyforce_mj.arm.plant import ArmPlant
    from hyforce_mj.scenario.arm import ArmConfig

    with pytest.raises(ScenarioError, match="environment.mu.*shaped"):
        ArmPlant(ArmConfig(inertia="natural"), ke=10.0, be=0.3, mu=0.3)
    assert TaskConfig().moving is False
