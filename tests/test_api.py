"""The public API (``import hyforce_mj as hy``): what a notebook does, held to independent
values (closed forms, the data's own columns, main's summary.json)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
ARM = ROOT / "scenarios" / "arm_nominal.toml"
REFERENCE = json.loads((ROOT / "tests" / "data" / "summary_reference.json").read_text())


@pytest.fixture(scope="module")
def nominal() -> hy.Scenario:
    return hy.load(NOMINAL)


def test_named_arrays_are_the_trajectory(nominal: hy.Scenario) -> None:
    res = hy.run(nominal)
    d = res.data
    assert d.shape[1] == len(hy.COLUMNS) == 8
    for k, name in enumerate(hy.COLUMNS):
        col = getattr(res, name)
        assert len(col) == len(d)
        np.testing.assert_array_equal(col, d[:, k])
    assert res.j.dtype == np.int64 and res.q.dtype == np.int64
    # the hybrid time domain: each jump is two rows at the same t, j counting up
    i = int(np.flatnonzero(np.diff(res.j))[0])
    assert res.t[i] == res.t[i + 1] and res.q[i] == 0 and res.q[i + 1] == 1
    assert res.t[i] == res.summary.switch_times[0]
    # closed form of the force loop's equilibrium: x1 = fd/ke, fc = fd
    assert res.x1[-1] == pytest.approx(5.0 / 10.0, abs=1e-9)
    assert res.fc[-1] == pytest.approx(5.0, abs=1e-8)
    inside = res.x1 > 0  # (at x1 = 0 the contact change has a row on either side)
    np.testing.assert_allclose(res.fc[inside], 10.0 * res.x1[inside] + 0.3 * res.x2[inside],
                               rtol=0, atol=1e-12)
    assert np.all(res.fc[res.x1 < 0] == 0.0)


def test_modify_and_run_a_path(nominal: hy.Scenario) -> None:
    res = hy.run(NOMINAL)  # a path is loaded
    assert res.scenario.name == "paper_nominal"
    sc8 = nominal.with_values(controller={"fd": 8.0})  # re-designed for the new force
    assert sc8.controller.x1d != nominal.controller.x1d
    r8 = hy.run(sc8)
    assert r8.summary.final_position == pytest.approx(8.0 / 10.0, abs=1e-9)
    assert r8.summary.bounces == 0


def _json(obj: dict) -> dict:
    """As written to and read from a JSON file (tuples become lists)."""
    from hyforce_mj.io.results import dumps

    return json.loads(dumps(obj))


#: keys added after the reference was recorded (issue 25: they follow "notes"), with their
#: values: Hc on the nominal case switches once (position -> force), so its way back never
#: fires; with sigma = 0.5 N it switches 3 times and the discontinuous law bounces (5
#: switches): both guards fire
COVERAGE = {"paper_nominal": ([], ["force -> position"]),
            "fig9_sigma0p5": ([], []), "discontinuous_bounce": ([], [])}
COVERAGE_KEYS = ("modes_never_entered", "guards_never_fired")


def _without_coverage(d: dict) -> tuple[dict, tuple]:
    """``d`` without the keys of COVERAGE_KEYS (checked to follow "notes"), and their values."""
    keys = list(d)
    i = keys.index("notes")
    assert tuple(keys[i + 1:i + 3]) == COVERAGE_KEYS
    return {k: v for k, v in d.items() if k not in COVERAGE_KEYS}, tuple(d[k] for k in COVERAGE_KEYS)


@pytest.mark.slow
def test_summary_serialises_to_main_summary_json(nominal: hy.Scenario, tmp_path: Path) -> None:
    """The typed summary's dict is summary.json: the same keys, in the same order, and for
    the reduced runs the same values as main (62061f8) wrote (the keys added since: COVERAGE)."""
    for name in ("paper_nominal", "fig9_sigma0p5", "discontinuous_bounce"):
        res = hy.run(ROOT / "scenarios" / f"{name}.toml")
        d = res.summary.to_dict()
        assert set(d.pop("versions")) >= {"hyforce_mj", "numpy", "mujoco"}
        d, cov = _without_coverage(d)
        assert cov == COVERAGE[name], name
        assert list(d) == list(REFERENCE[name])
        assert json.loads(json.dumps(d)) == REFERENCE[name], name
        written = hy.write_run(res, tmp_path / name)
        assert written == res.summary.to_dict()
        on_disk = json.loads((tmp_path / name / "summary.json").read_text())
        assert _json(hy.Summary.from_dict(on_disk).to_dict()) == on_disk == _json(written)


@pytest.mark.slow
def test_arm_summary_keys_and_metrics(nominal: hy.Scenario) -> None:
    res = hy.run(ARM)
    assert res.plant == "arm" and res.arm is not None
    d = res.summary.to_dict()
    d.pop("versions")
    d, cov = _without_coverage(d)
    assert cov == ([], ["force -> position"])  # the nominal single switch, on the arm too
    assert list(d) == list(REFERENCE["arm_nominal"])
    assert res.arm.inner_loop in ("native", "python")
    assert len(res.arm.peak_torque_ratio) == 7  # Panda joints
    d = _json(res.summary.to_dict())
    assert _json(hy.Summary.from_dict(d).to_dict()) == d
    assert hy.Summary.from_dict(d).arm == res.arm


def test_reduced_scenario_on_the_arm_and_bad_plant(nominal: hy.Scenario) -> None:
    res = hy.run(nominal.with_values(run={"duration": 1.5}), plant="arm")
    assert res.plant == "arm" and res.scenario.plant.contact == "unilateral"
    assert res.sample_time == pytest.approx(1e-3)
    assert res.summary.switches == 1  # the nominal switch at 0.731 s
    assert res.summary.switch_times[0] == pytest.approx(0.731, abs=1.5e-3)
    with pytest.raises(hy.InputError) as e:
        hy.run(nominal, plant="robot")
    assert e.value.field == "plant"


class Delegate:
    """Not a built-in controller: any object with law, guards, output, settle."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.calls = 0

    def law(self, q: int) -> hy.Controller:  # type: ignore[override]
        self.calls += 1
        return self.inner.law(q)  # type: ignore[attr-defined, no-any-return]

    def guards(self, q: int):  # noqa: ANN201
        return self.inner.guards(q)  # type: ignore[attr-defined]

    def output(self, q: int, y: hy.Measurement) -> float:
        self.calls += 1
        return float(self.inner.output(q, y))  # type: ignore[attr-defined]

    def settle(self, q: int, y: hy.Measurement) -> int:
        return int(self.inner.settle(q, y))  # type: ignore[attr-defined]


@pytest.mark.slow
@pytest.mark.parametrize("sampled", [False, True])
def test_controller_parameter_takes_any_object(nominal: hy.Scenario, sampled: bool) -> None:
    """run(controller=...) drives the loop with the given object (exact and sampled loops):
    the scenario's own controller wrapped gives the same trajectory bit for bit; another
    scenario's controller (fd = 8 N) regulates to its force."""
    sc = nominal.with_values(noise={"sample_time": 1e-3}) if sampled else nominal
    base = hy.run(sc)
    wrapped = Delegate(sc.build_controller())
    res = hy.run(sc, controller=wrapped)
    assert wrapped.calls > 0
    np.testing.assert_array_equal(res.data, base.data)
    other = nominal.with_values(controller={"fd": 8.0}).build_controller()
    r8 = hy.run(sc, controller=other)
    assert r8.summary.final_force == pytest.approx(8.0, abs=0.05)
    assert r8.summary.law == "hybrid"


def test_design_by_keywords() -> None:
    d = hy.design(ke=10.0, be=0.3, fd=5.0)
    assert d == hy.design(hy.DesignRequest(ke=10.0, be=0.3, fd=5.0))
    assert d.v_max == pytest.approx(4.4007, abs=5e-5)  # the paper's Table I
    with pytest.raises(hy.DesignError) as e:
        hy.design(ke=10.0, be=0.3, fd=5.0, kf=100.0)
    assert e.value.field == "kf"


def test_in_memory_tables() -> None:
    sc = hy.load(NOMINAL).with_values(run={"duration": 2.0})
    from hyforce_mj.studies.montecarlo import MCTask, task_scenario

    params = hy.MCParams(sigma=(0.5,), runs=2, laws=("hybrid",))
    mc = hy.montecarlo(sc, params, workers=1)
    assert len(mc.table) == 1 and mc.table["runs"][0] == 2.0
    assert mc.table["law"][0] == "hybrid" and mc.table.to_dict()["sigma"] == [0.5]
    runs = [hy.run(task_scenario(MCTask(sc, "hybrid", 0, i, params))) for i in range(2)]
    assert mc.table["switches_mean"][0] == np.mean([r.summary.switches for r in runs])
    sw = hy.sweep(sc, hy.SweepParams(ke=(50.0,), laws=("hybrid",)), workers=1)
    assert sw.table["x0_hybrid"][0] == pytest.approx(-1.837, abs=1e-3)  # README's Table I
    assert sw.table["x0_hybrid_status"][0] == "ok"
    assert np.isnan(sw.table["x0_threshold"][0])  # not swept: empty


def test_version_matches_the_package_metadata() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert hy.__version__ == cfg["project"]["version"]


def test_table_columns() -> None:
    t = hy.Table(("a", "b"), ((1.0, "ok"), (None, "zeno")))
    assert np.isnan(t["a"][1]) and t["a"][0] == 1.0 and list(t["b"]) == ["ok", "zeno"]
    assert t.to_csv() == "a,b\n1.0,ok\n,zeno\n"
    assert list(t) == [{"a": 1.0, "b": "ok"}, {"a": None, "b": "zeno"}]
    with pytest.raises(KeyError, match="columns: a, b"):
        t["c"]
    with pytest.raises(ValueError):
        hy.Table(("a",), ((1.0, 2.0),))


def test_arm_metrics_must_mirror_the_plant() -> None:
    """A key ArmPlant.metrics() adds (or drops) is an error, not a silent gap in summary.json."""
    from dataclasses import fields

    d = {f.name: 0 for f in fields(hy.ArmMetrics) if f.name != "sliding"}
    d |= {"peak_torque_ratio": [0.25, 0.5]}
    m = hy.ArmMetrics.from_plant(d)
    assert m.peak_torque_ratio == (0.25, 0.5) and m.to_dict() == d
    with pytest.raises(TypeError, match="extra \\['new_key'\\]"):
        hy.ArmMetrics.from_plant(d | {"new_key": 1})
    with pytest.raises(TypeError, match="missing \\['physics_steps'\\]"):
        hy.ArmMetrics.from_plant({k: v for k, v in d.items() if k != "physics_steps"})
    with pytest.raises(TypeError, match="extra \\['sliding'\\]"):  # run() adds it, never the plant
        hy.ArmMetrics.from_plant(d | {"sliding": {}})
    optional = {"mu", "max_friction_prediction_error_n"}
    assert hy.ArmMetrics.from_plant({k: v for k, v in d.items() if k not in optional}).mu is None


@pytest.mark.slow
def test_mu_on_the_reduced_model_is_noted(nominal: hy.Scenario, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """environment.mu acts on the arm only: a reduced run says it ignored it (summary notes,
    and hyforce run's stderr as for the arm's bilateral note), a run without friction has no
    note."""
    res = hy.run(nominal.with_values(environment={"mu": 0.5}, run={"duration": 1.0}))
    assert res.summary.notes == ("environment.mu: 0.5 is ignored on the reduced model (it "
                                 "has no tangential motion; plate friction acts on the arm "
                                 "only)",)
    assert hy.run(nominal.with_values(run={"duration": 1.0})).summary.notes == ()
    from hyforce_mj.cli import main

    sc = tmp_path / "mu.toml"
    sc.write_text(NOMINAL.read_text().replace("duration = 10.0", "duration = 1.0")
                  .replace("be = 0.3", "be = 0.3\nmu = 0.5"))
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "note:" in ln]
    assert err == ["hyforce: note: " + res.summary.notes[0]]
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["notes"] == list(
        res.summary.notes)
