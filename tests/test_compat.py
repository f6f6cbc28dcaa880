"""Upstream compatibility (marker ``compat``): the arm's claims on whatever MuJoCo, Pinocchio
and NumPy are installed.

``.ci/run`` runs the whole suite on the locked set (``hyforce_mj/lock.txt``), then only these
tests in a second, fresh venv holding the newest releases that ``pyproject.toml``'s ranges allow
(a non-editable install), so an upstream release that breaks the arm fails CI with its versions
named, not a user's first run. Each assertion is a README claim: calibration within 1e-4,
``compare`` on the nominal case within its acceptance bounds, a decodable 1 s film, the compiled
inner loop equal to the Python reference.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj
from hyforce_mj.versions import untested, versions

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "scenarios" / "arm_nominal.toml"
pytestmark = pytest.mark.compat


def test_versions_are_recorded_and_in_range() -> None:
    v = versions()
    print("compat versions:", {k: v[k] for k in ("mujoco", "pin", "numpy", "matplotlib")},
          "from", Path(hyforce_mj.__file__).parent)
    assert v["mujoco"] != "absent" and v["pin"] != "absent"
    assert len(str(v["lock_sha256"])) == 64
    assert untested() == ()  # pip resolved inside the declared ranges


@pytest.mark.parametrize("ke", [10.0, 200.0])
def test_calibration_holds(ke: float) -> None:
    from hyforce_mj.arm.calibration import calibrate

    c = calibrate("panda", ke, 0.3)
    assert abs(c.ke_error) < 1e-4 and abs(c.be_error) < 1e-4, (c.ke_error, c.be_error)


def test_compare_nominal_within_bounds() -> None:
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.compare import compare

    r = compare(load(ARM).with_values(run={"duration": 3.0}))
    assert r["switches"]["arm"] == r["switches"]["reduced"] == 1
    assert r["bounces"]["arm"] == r["bounces"]["reduced"] == 0
    assert r["max_dx_rel"] <= 0.01 and r["force_err_rel"] <= 0.02, r
    assert r["switch_time_diff_max"] <= 1e-3 + 1e-12


@pytest.mark.slow
def test_one_second_video(tmp_path: Path) -> None:
    import imageio.v2 as iio

    import hyforce_mj as hy

    out = tmp_path / "arm.mp4"
    res = hy.video(ARM, out, hy.VideoOptions("fast", 320, 240, 20.0, 1.0))
    frames = [np.asarray(f) for f in iio.get_reader(out)]
    assert res.frames == len(frames) == 20 and res.plant == "arm"
    assert frames[0].shape == (240, 320, 3)
    assert float(np.std(frames[-1])) > 5.0  # a rendered scene, not a blank frame


@pytest.mark.slow
def test_native_matches_python_reference() -> None:
    from hyforce_mj.arm import native
    from hyforce_mj.loop.run import run
    from hyforce_mj.scenario import load

    if native.mode() == "0" or native.compiler() is None:
        pytest.skip("no native build expected (HYFORCE_NATIVE=0 or no C++ compiler)")
    sc = load(ARM).with_values(run={"duration": 1.5})
    old = os.environ.get("HYFORCE_NATIVE")
    res = {}
    try:
        for mode in ("0", "1"):
            os.environ["HYFORCE_NATIVE"] = mode
            res[mode] = run(sc)
    finally:
        os.environ.pop("HYFORCE_NATIVE", None) if old is None else os.environ.update(
            HYFORCE_NATIVE=old)
    a, b = res["0"].solution.data, res["1"].solution.data
    assert res["1"].summary.to_dict()["inner_loop"] == "native"
    assert a.shape == b.shape and len(res["0"].solution.jumps) == 1
    assert [j.t for j in res["0"].solution.jumps] == [j.t for j in res["1"].solution.jumps]
    assert np.abs(a[:, 2] - b[:, 2]).max() < 1e-9 * np.abs(a[:, 2]).max()
    assert np.abs(a[:, 4] - b[:, 4]).max() < 1e-8 * max(np.abs(a[:, 4]).max(), 1.0)
