"""The arm's compiled closed loop (arm/blocks.py, hyloop.cpp) against the Python sampled loop
(loop/sampled.py): the same trajectory rows, jumps, contacts, termination and metrics, bit
for bit, on every shipped arm scenario (shortened) and on the sensor stages and endings the
shipped ones do not reach; the one decision point and its reasons."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from hyforce_mj.arm import blocks  # noqa: E402
from hyforce_mj.arm.native import abi  # noqa: E402
from hyforce_mj.arm.native import block as nblock  # noqa: E402
from hyforce_mj.errors import InputError  # noqa: E402
from hyforce_mj.loop import sampled  # noqa: E402
from hyforce_mj.loop.run import LoopOptions, make_plant, run  # noqa: E402
from hyforce_mj.scenario import as_scenario  # noqa: E402
from hyforce_mj.sim.sensing import Sensor  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "hyforce_mj" / "scenarios"
ARM = sorted(p.name for p in SCENARIOS.glob("*.toml") if as_scenario(p).plant.kind == "arm")
try:
    nblock.library()
    NATIVE = True
except Exception:  # noqa: BLE001 - no compiler: only the Python path exists
    NATIVE = False
needs_native = pytest.mark.skipif(not NATIVE, reason="the compiled step does not build here")


def _both(sc: Any) -> tuple[Any, Any]:
    """The run on the Python loop and on the default (auto) loop."""
    return run(sc, loop=LoopOptions(closed_loop="python")), run(sc)


def _same(a: Any, b: Any) -> None:
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data)  # every row, bit for bit (NaN-free runs)
    assert a.jumps == b.jumps and a.contacts == b.contacts
    assert (a.solution.termination, a.solution.message) == \
        (b.solution.termination, b.solution.message)
    da, db = a.arm.to_dict(), b.arm.to_dict()
    for k in ("closed_loop", "closed_loop_reason"):
        da.pop(k), db.pop(k)
    assert da == db  # the inner loop's counters: the same physics steps


def test_every_shipped_arm_scenario_is_listed() -> None:
    assert "arm_nominal.toml" in ARM and "arm_noisy.toml" in ARM and len(ARM) >= 15


@pytest.mark.slow
@needs_native
@pytest.mark.parametrize("name", ARM)
def test_parity_on_every_shipped_arm_scenario(name: str) -> None:
    """2 s of each (the nominal start touches and switches to force mode within it):
    equal rows and jumps; the compiled loop ran exactly where arm/blocks.refusal allows it
    (the reason otherwise)."""
    sc = as_scenario(SCENARIOS / name)
    sc = sc.replace(run={"duration": 2.0})
    a, b = _both(sc)
    assert a.arm.closed_loop == "python"
    if sc.task is not None:
        assert (b.arm.closed_loop, b.arm.closed_loop_reason) == \
            ("python", "a [task] moves the held reference")
    elif sc.sensor.source == "wrist":
        assert b.arm.closed_loop == "python" and "wrist" in b.arm.closed_loop_reason
    elif sc.arm.shaped_contact:  # a flat tool or a curved surface: the Python inner loop
        assert b.arm.closed_loop == "python"
        assert b.arm.closed_loop_reason.startswith("the inner loop is Python (")
    else:
        assert b.arm.closed_loop == "native", b.arm.closed_loop_reason
    _same(a, b)
    if name == "arm_nominal.toml":
        assert len(b.jumps) >= 1 and len(b.contacts) >= 1  # the switch happened


def _nominal(**sections: Any) -> Any:
    sc = as_scenario(SCENARIOS / "arm_nominal.toml")
    return sc.with_values(**sections) if sections else sc


@needs_native
@pytest.mark.parametrize("sensor", [
    {"bias": 0.3, "drift": 2.0, "lowpass_hz": 40.0, "hold": 3, "quantization": 0.05,
     "delay": 2},
    {"moving_average": 5, "quantization": 0.1, "delay": 1},
])
def test_parity_with_the_sensor_stages(sensor: dict[str, Any]) -> None:
    """Seeded noise on x1, x2, fc and every [sensor] stage: the same measured force (fm) and
    jumps on both loops (the noise drawn a block at a time from the same generators)."""
    sc = _nominal(noise={"force_std": 0.4, "position_std": 0.002, "velocity_std": 0.05,
                         "sample_time": 0.001, "seed": 5}, sensor=sensor,
                  run={"duration": 0.3})
    a, b = _both(sc)
    assert b.arm.closed_loop == "native"
    _same(a, b)
    assert not np.array_equal(b.fm, b.fc)  # the stages acted


AFFINE = """
[controller]
law = "affine"
fd = 5.0
[[controller.mode]]
name = "approach"
u = { x1 = -400.0, x2 = -40.0, const = 400.0 }
[[controller.mode]]
name = "press"
u = { fc = -9.0, const = 50.0 }
[[controller.mode]]
name = "back"
u = { x2 = -20.0, const = -20.0 }
[[controller.guard]]
from = "approach"
to = "press"
when = { fc = 1.0, const = -1.5 }
[[controller.guard]]
from = "press"
to = "back"
when = { fc = 1.0, const = -5.5 }
strict = true
[[controller.guard]]
from = "press"
to = "approach"
when = { fc = -1.0, const = 0.5 }
[[controller.guard]]
from = "back"
to = "approach"
when = { x1 = -1.0, x2 = -0.01, const = -0.05 }
"""


@needs_native
def test_parity_of_an_affine_law_and_the_endings(tmp_path: Path) -> None:
    """A three-mode affine law (a strict guard, two guards on one mode, first in file order
    wins), then the same until max_jumps and with a chatter_dwell ending: equal to the
    Python loop."""
    text = (SCENARIOS / "arm_nominal.toml").read_text()
    head, rest = text.split("\n[controller]\n", 1)
    path = tmp_path / "affine_arm.toml"
    path.write_text(head + AFFINE + "\n[initial]\n" + rest.split("\n[initial]\n", 1)[1])
    sc = as_scenario(path).replace(run={"duration": 0.6})
    a, b = _both(sc)
    assert b.arm.closed_loop == "native"
    _same(a, b)
    assert len(b.jumps) >= 2
    for extra, ending in (({"max_jumps": 1}, "jumps"), ({"chatter_dwell": 0.5}, "zeno")):
        a, b = _both(sc.replace(run=extra))
        _same(a, b)
        assert b.solution.termination == ending


@needs_native
def test_parity_of_the_divergence_checks() -> None:
    """A penetration limit passed mid-run ends both loops at the same sample with the same
    message (run_sampled with a small limit, each loop on its own fresh plant); a chain of
    more than 16 jumps at one instant is "zeno" on both."""
    sc = _nominal(run={"duration": 1.0})
    ctrl = sc.build_controller()
    out = []
    for mode in ("python", "native"):
        plant, period = make_plant(sc, "arm")
        sensor = Sensor(sc.noise, sc.sensor, period)
        out.append(sampled.run_sampled(plant, ctrl, sensor, 0, 1.0, period,
                                       penetration_limit=0.01, closed_loop=mode))
    a, b = out
    assert a.termination == b.termination == "diverged"
    assert a.message == b.message and "passed the limit 0.01 mm" in a.message
    assert np.array_equal(a.trace.array(), b.trace.array()) and a.jumps == b.jumps
    from hyforce_mj.core.affine import parse

    loop = parse([{"name": "a", "u": {}}, {"name": "b", "u": {}}],
                 [{"from": "a", "to": "b", "when": {"const": 1.0}},
                  {"from": "b", "to": "a", "when": {"const": 1.0}}])
    out = []
    for mode in ("python", "native"):
        plant, period = make_plant(sc, "arm")
        out.append(sampled.run_sampled(plant, loop, Sensor(sc.noise, sc.sensor, period), 0,
                                       0.01, period, closed_loop=mode))
    assert out[0].termination == out[1].termination == "zeno"
    assert out[0].message == out[1].message == "more than 16 jumps at t = 0 s (step 0)"
    # the arm's own RunError conditions: a command that is not finite (inf at the first
    # sample: 1e308 * 1 mm + 1e308), the step's divergence (x1 > 0.9 r under 1e6 N)
    for u, start in (({"x1": -1e308, "const": 1e308}, "non-finite command u=inf at t=0.000000"),
                     ({"const": 1e6}, "arm diverged at t=0.130250 s, physics step 521")):
        law = parse([{"name": "push", "u": u}], [])
        out = []
        for mode in ("python", "native"):
            plant, period = make_plant(sc, "arm")
            out.append(sampled.run_sampled(plant, law, Sensor(sc.noise, sc.sensor, period), 0,
                                           0.3, period, closed_loop=mode))
        assert out[0].termination == out[1].termination == "diverged"
        assert out[0].message == out[1].message and out[0].message.startswith(start)
        assert np.array_equal(out[0].trace.array(), out[1].trace.array())


@needs_native
def test_parity_of_the_basin_maps_early_stop() -> None:
    """The basin map's early stop (the certificate's set, studies.lawset.Settling) given as
    data (core.certificate.QuadraticStop) runs compiled and stops at the sample where the
    Python loop stops with the Settling's own method."""
    from hyforce_mj.studies.lawset import settling

    sc = _nominal(run={"duration": 3.0})
    settle = settling(sc)
    stop = settle.stop_condition()
    assert stop is not None
    a = run(sc, loop=LoopOptions(stop=settle.stop))
    b = run(sc, loop=LoopOptions(stop=stop))
    assert (a.arm.closed_loop, b.arm.closed_loop) == ("python", "native")
    _same(a, b)
    assert b.solution.termination == "stopped" and b.t[-1] < 3.0
    assert settle.certified(float(b.x1[-1]), float(b.x2[-1]), int(b.q[-1]))


@needs_native
def test_the_decision_and_its_reasons(monkeypatch: pytest.MonkeyPatch) -> None:
    """One place decides (sampled.closed_loop_runner): an observer, a stop condition,
    HYFORCE_CLOSED_LOOP=python and a Python SampledController keep the Python loop, with the
    reason in the metrics; "native" where it cannot run is an InputError naming closed_loop."""
    sc = _nominal(run={"duration": 0.01})
    seen: list[float] = []
    r = run(sc, loop=LoopOptions(observer=lambda p, t, q, y, u: seen.append(t)))
    assert r.arm.closed_loop == "python" and r.arm.closed_loop_reason.startswith("an observer")
    assert len(seen) == 11
    r = run(sc, loop=LoopOptions(stop=lambda t, q, x1, x2: False))
    assert r.arm.closed_loop_reason.startswith("a stop condition in Python")

    class Hold:
        def update(self, t: float, q: int, y: Any) -> tuple[int, float]:
            return q, 0.0

    r = run(sc, controller=Hold())
    assert r.arm.closed_loop_reason == "the controller is a Python object (Hold)"
    monkeypatch.setenv("HYFORCE_CLOSED_LOOP", "python")
    assert run(sc).arm.closed_loop == "python"
    monkeypatch.setenv("HYFORCE_CLOSED_LOOP", "sometimes")
    with pytest.raises(InputError, match="HYFORCE_CLOSED_LOOP"):
        run(sc)
    monkeypatch.delenv("HYFORCE_CLOSED_LOOP")
    with pytest.raises(InputError, match="closed_loop.*Python object"):
        run(sc, controller=Hold(), loop=LoopOptions(closed_loop="native"))
    r = run(sc)
    assert (r.arm.closed_loop, r.arm.to_dict()["closed_loop"]) == ("native", "native")


def test_the_header_and_the_tables_agree() -> None:
    """hyloop.h's declarations are block.PROTOTYPES; the zeno limit is the Python loop's."""
    assert abi.declarations(nblock.HEADER.read_text()) == {"HY_API": nblock.PROTOTYPES}
    assert blocks.ZENO_JUMPS == sampled._ZENO_JUMPS
    _, config, info, codes = nblock.header()
    assert codes["BLOCK"] == 0 and codes["TIME"] == 1 and len(codes) == 10
    assert "drift_step" in config and "u_held" in info
