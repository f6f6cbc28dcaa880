"""Reliability: every bad input is the project's own error, divergence is caught and
reported, outputs are whole or absent, memory stays flat, runs reproduce bit for bit."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hyforce_mj.cli import main
from hyforce_mj.core.contact import KelvinVoigt
from hyforce_mj.core.control import (
    Discontinuous,
    ForceLaw,
    HybridHysteresis,
    Measurement,
    PositionPD,
    Threshold,
)
from hyforce_mj.errors import InputError
from hyforce_mj.loop.run import run_sampled
from hyforce_mj.reduced.plant import ReducedPlant
from hyforce_mj.scenario import from_dict, load
from hyforce_mj.sim.sensing import NoiseConfig, Sensor
from hyforce_mj.sim.trajectory import Trace

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = tomllib.loads((ROOT / "scenarios/paper_nominal.toml").read_text())

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.integers(), max_size=3),
)
keys = st.sampled_from(["ke", "be", "kee", "fd", "kf", "x1d", "gamma1", "gamma2", "law",
                        "design", "kind", "mass", "contact", "x1", "x2", "q", "seed",
                        "sample_time", "force_std", "duration", "output_dt", "robot", "p1"])
sections = st.sampled_from(["plant", "environment", "controller", "initial", "noise", "run",
                            "arm", "plnt"])


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(sections, st.one_of(scalars, st.dictionaries(keys, scalars, max_size=4)),
                       max_size=4))
def test_arbitrary_documents_load_or_raise_input_error(doc: dict) -> None:
    try:
        from_dict(doc)
    except InputError as e:
        assert "\n" not in str(e) and e.field is not None


@settings(max_examples=300, deadline=None)
@given(sec=st.sampled_from(["environment", "controller", "initial", "noise", "run", "plant"]),
       key=keys, value=scalars)
def test_one_perturbed_value_of_nominal_loads_or_raises_input_error(sec: str, key: str,
                                                                    value: object) -> None:
    doc = json.loads(json.dumps(NOMINAL))
    doc.setdefault(sec, {})[key] = value
    try:
        sc = from_dict(doc)
    except InputError as e:
        assert str(e).startswith(e.field) or e.field == ""
        return
    assert sc.environment.ke > 0 and sc.environment.be > 0 and sc.plant.mass > 0
    assert sc.controller.gamma1 < sc.controller.gamma2


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_arbitrary_bytes_as_a_file(tmp_path_factory, data: bytes) -> None:
    p = tmp_path_factory.mktemp("h") / "s.toml"
    p.write_bytes(data)
    try:
        load(p)
    except InputError:
        pass


finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(finite, finite, finite, st.sampled_from([0, 1]))
def test_controllers_are_total_and_pure(x1: float, x2: float, fc: float, q: int) -> None:
    pos, force = PositionPD(2.0, 0.5, 1.58), ForceLaw(40.0, 5.0)
    y = Measurement(x1, x2, fc)
    for c in (HybridHysteresis(pos, force, gamma1=0.61, gamma2=1.98), Discontinuous(pos, force),
              Threshold(pos, force, gamma=1.98)):
        nq = c.jump(q, y)
        assert nq in (0, 1)
        assert c.jump(q, y) == nq  # pure
        assert math.isfinite(c.output(nq, y))
        s = c.settle(q, y)
        assert c.jump(s, y) == s  # settled: in the flow set of its mode
    h = HybridHysteresis(pos, force, gamma1=0.61, gamma2=1.98)
    assert h.jump(0, y) == (1 if fc >= 1.98 else 0)
    assert h.jump(1, y) == (0 if fc <= 0.61 else 1)


def test_trace_spills_to_disk_and_streams_back() -> None:
    tr = Trace(keep=5000)
    ref = np.random.default_rng(0).standard_normal((23_456, 8))
    for r in ref[:12_000]:
        tr.add(*r)
    tr.extend(ref[12_000:])
    assert tr._in_memory <= 5000 + Trace.BLOCK + 11_456
    assert tr._spilled > 0
    assert np.array_equal(tr.array(), ref)
    assert tr.max_x1 == ref[:, 2].max() and tr.last == tuple(ref[-1])


class _Blowup(ReducedPlant):
    """A reduced plant that turns non-finite after t = 0.05 s."""

    def step(self, u: float, dt: float) -> None:
        super().step(u, dt)
        if self.t > 0.05:
            self.x1 = math.nan


def test_non_finite_state_stops_with_time_and_step() -> None:
    pl = _Blowup(KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0)
    c = HybridHysteresis(PositionPD(2.0, 0.5, 1.58), ForceLaw(40.0, 5.0), gamma1=0.6, gamma2=2)
    sol = run_sampled(pl, c, Sensor(NoiseConfig()), 0, 1.0, 1e-3)
    assert sol.termination == "diverged" and sol.failed
    assert "t = 0.05 s (step 50)" in sol.message
    assert np.all(np.isfinite(sol.data))


def test_penetration_limit_and_chatter_dwell() -> None:
    pl = ReducedPlant(KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0)
    c = HybridHysteresis(PositionPD(2.0, 0.5, 1.58), ForceLaw(40.0, 5.0), gamma1=0.6, gamma2=2)
    sol = run_sampled(pl, c, Sensor(NoiseConfig()), 0, 5.0, 1e-3, penetration_limit=0.3)
    assert sol.termination == "diverged" and "passed the limit 0.3 mm" in sol.message
    pl = ReducedPlant(KelvinVoigt(10.0, 0.3), 1.0, -1.0, 0.0)
    noisy = Sensor(NoiseConfig(force_std=2.0, seed=1, sample_time=1e-3))
    th = Threshold(PositionPD(2.0, 0.5, 1.58), ForceLaw(40.0, 5.0), gamma=1.0)
    sol = run_sampled(pl, th, noisy, 0, 5.0, 1e-3, chatter_dwell=5e-3)
    assert sol.termination == "zeno" and "chatter_dwell" in sol.message


@pytest.mark.slow
def test_cli_failed_run_exit_3_marked_failed(tmp_path: Path, capsys) -> None:
    doc = json.loads(json.dumps(NOMINAL))
    doc["controller"]["law"] = "threshold"
    doc["noise"] = {"force_std": 2.0, "sample_time": 1e-3, "seed": 1}
    doc["run"] = {"duration": 5.0, "chatter_dwell": 5e-3}
    import tomli_w

    p = tmp_path / "chatter.toml"
    p.write_text(tomli_w.dumps(doc))
    rc = main(["run", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 3 and err.count("\n") == 1 and "zeno" in err
    s = json.loads((tmp_path / "o/summary.json").read_text())
    assert s["status"] == "failed" and s["termination"] == "zeno"


def test_coarse_sample_time_is_refused_with_a_working_value() -> None:
    doc = json.loads(json.dumps(NOMINAL))
    doc["noise"] = {"sample_time": 0.05}
    with pytest.raises(InputError) as e:
        from_dict(doc)
    assert e.value.field == "noise.sample_time" and "use <=" in str(e.value)
    ok = float(str(e.value).rsplit("use <= ", 1)[1].split(" s")[0])
    doc["noise"] = {"sample_time": ok * 0.99}
    from_dict(doc)


def test_coarse_period_message_never_reads_bound_greater_than_bound() -> None:
    """rate*dt just above the bound is printed with the digits that show it (was '0.3 > 0.3')."""
    import re

    from hyforce_mj.scenario import SAMPLING_BOUND, loop_rate

    base = from_dict(json.loads(json.dumps(NOMINAL)))
    rate = loop_rate(base.controller, base.environment, base.plant.mass)
    doc = json.loads(json.dumps(NOMINAL))
    doc["noise"] = {"sample_time": SAMPLING_BOUND / rate * (1 + 1e-6)}
    with pytest.raises(InputError) as e:
        from_dict(doc)
    shown = re.search(r"rate\*dt = ([\d.e+-]+) > ", str(e.value))
    assert shown and float(shown.group(1)) > SAMPLING_BOUND, str(e.value)


def test_result_files_follow_the_umask(tmp_path: Path) -> None:
    import os
    import stat

    from hyforce_mj.io.outfolder import writing
    from hyforce_mj.io.results import atomic_write_text

    old = os.umask(0o022)
    try:
        with writing(tmp_path / "run", "run.out", "test") as d:
            (d / "x.txt").write_text("x")
        atomic_write_text(tmp_path / "run" / "y.txt", "y")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "run" / "y.txt").stat().st_mode) == 0o644


@pytest.mark.slow
def test_killed_run_leaves_whole_folder_or_none(tmp_path: Path) -> None:
    """SIGKILL at several moments of `hyforce run`: the folder is complete or absent."""
    doc = json.loads(json.dumps(NOMINAL))
    doc["run"] = {"duration": 150.0, "output_dt": 1e-3}
    import tomli_w

    sc = tmp_path / "long.toml"
    sc.write_text(tomli_w.dumps(doc))
    outcomes = set()
    for i, delay in enumerate((0.5, 1.5, 2.5, 3.5, 5.0, 8.0)):
        out = tmp_path / f"o{i}"
        pr = subprocess.Popen([sys.executable, "-m", "hyforce_mj.cli", "run", str(sc), "--out",
                               str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        if pr.poll() is None:
            os.kill(pr.pid, signal.SIGKILL)
        pr.wait()
        # the results whole, or none (a kill while staging leaves the hidden stage, removed
        # by the next write: tests/test_data_safety.py)
        names = sorted(p.name for p in out.iterdir() if not p.name.startswith(".hyforce-")) \
            if out.exists() else []
        if names:
            assert names == ["jumps.csv", "phase.png", "summary.json", "timeseries.png",
                             "trajectory.csv"]
            json.loads((out / "summary.json").read_text())
            lines = (out / "trajectory.csv").read_text().splitlines()
            assert len(lines) > 150_000 and lines[-1].startswith("150.0,")
            outcomes.add("whole")
        else:
            outcomes.add("none")
    assert "none" in outcomes  # some kills landed mid-run


EXTREMES = [1e-300, 1e-200, 1e-100, 1e-30, 1e30, 1e100, 1e155, 1e200, 1e300, -1e300, 5e-324]


def test_extreme_magnitudes_load_or_raise_one_line_input_error() -> None:
    """Every numeric key of the nominal scenario at extreme magnitudes (where the design's
    algebra overflows or underflows): a scenario, or an InputError naming its field."""
    keys = {sec: list(t) + (["p1", "p2", "kf", "x1d", "gamma1", "gamma2"] if sec == "controller"
                            else [])
            for sec, t in NOMINAL.items() if isinstance(t, dict)}
    for sec, names in keys.items():
        for key in names:
            for v in EXTREMES:
                doc = json.loads(json.dumps(NOMINAL))
                doc[sec][key] = v
                try:
                    sc = from_dict(doc)
                except InputError as e:
                    assert str(e).startswith(e.field) and "\n" not in str(e)
                    continue
                assert sc.controller.gamma1 < sc.controller.gamma2
