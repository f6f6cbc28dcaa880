"""The [sensor] pipeline (issue 14 item 4), against hand-checkable references.

* a pure delay of k samples: the measured trace is the true trace shifted by exactly k samples;
* a bias b: the force law u = fm + kf (fd - fm), fm = fc + b, with u = fc at rest, settles at
  fc = fd - b (1 - 1/kf) exactly (and x1 = fc/ke);
* quantisation: step * round(f/step); first-order low-pass: the step response
  1 - exp(-2 pi fc t_k) at the samples; moving average: the window mean of a ramp; hold: the
  value at the last multiple of H; drift: increments of std drift*sqrt(dt);
* noise-free, the first false detection of the hybrid law is at bias = gamma2 (its
  free-flight reading is the bias itself): the bisection finds it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hyforce_mj.errors import ScenarioError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import from_dict, load
from hyforce_mj.sim.sensing import ForcePipeline, SensorConfig
from hyforce_mj.studies.sensor_limits import bias_threshold

NOMINAL = Path(__file__).resolve().parents[1] / "scenarios" / "paper_nominal.toml"
DT = 1e-3


def sampled(**sensor: Any):
    return load(NOMINAL).with_values(noise={"sample_time": DT}, sensor=sensor)


def per_sample(res) -> tuple[np.ndarray, np.ndarray]:
    """(fc, fm) once per sample: the last row of each time (a jump's post row)."""
    t = res.t
    last = np.r_[t[1:] != t[:-1], True]
    return res.fc[last], res.fm[last]


@pytest.mark.parametrize("k", [1, 7])
def test_pure_delay_shifts_the_measured_trace_by_k_samples(k: int) -> None:
    fc, fm = per_sample(run(sampled(delay=k)))
    assert len(fc) == 10_001
    assert np.array_equal(fm[k:], fc[:-k])
    assert np.all(fm[:k] == fc[0])


@pytest.mark.parametrize("b", [0.5, -0.8, 1.9])
def test_bias_moves_the_force_equilibrium_to_fd_minus_b_1_minus_1_over_kf(b: float) -> None:
    sc = sampled(bias=b)
    res = run(sc)
    kf, fd, ke = sc.controller.kf, sc.fd, sc.environment.ke
    expect = fd - b * (1.0 - 1.0 / kf)
    assert res.metrics.switches == 1 and res.metrics.bounces == 0
    assert res.fc[-1] == pytest.approx(expect, rel=1e-10)
    assert res.x1[-1] == pytest.approx(expect / ke, rel=1e-10)
    assert res.fm[-1] == pytest.approx(fd + b / kf, rel=1e-10)  # what the law sees


def test_quantisation_rounds_to_the_step() -> None:
    step = 0.25
    p = ForcePipeline(SensorConfig(quantization=step), DT)
    x = np.linspace(-3.0, 7.0, 1001)
    out = np.array([p(float(v)) for v in x])
    assert np.array_equal(out, step * np.round(x / step))
    _, fm = per_sample(run(sampled(quantization=step)))
    assert np.array_equal(fm, step * np.round(fm / step))


def test_lowpass_step_response_is_the_first_order_closed_form() -> None:
    fc_hz = 15.0
    p = ForcePipeline(SensorConfig(lowpass_hz=fc_hz), DT)
    p(0.0)  # z_0 = 0, then a unit step
    out = np.array([p(1.0) for _ in range(200)])
    tk = DT * np.arange(1, 201)
    assert np.max(np.abs(out - (1.0 - np.exp(-2.0 * math.pi * fc_hz * tk)))) < 1e-14


def test_moving_average_and_hold_and_drift() -> None:
    n = 5
    p = ForcePipeline(SensorConfig(moving_average=n), DT)
    out = np.array([p(float(k)) for k in range(50)])
    assert np.allclose(out[n - 1:], np.arange(n - 1, 50) - (n - 1) / 2, rtol=0, atol=1e-12)
    assert np.allclose(out[:n - 1], np.arange(n - 1) / 2)  # fewer samples at the start
    h = 4
    p = ForcePipeline(SensorConfig(hold=h), DT)
    out = np.array([p(float(k) ** 2) for k in range(40)])
    assert np.array_equal(out, (h * (np.arange(40) // h)).astype(float) ** 2)
    drift = 0.2
    p = ForcePipeline(SensorConfig(drift=drift), DT, seed=3)
    d = np.array([p(0.0) for _ in range(20_001)])
    assert d[0] == 0.0
    inc = np.diff(d)
    assert np.std(inc) == pytest.approx(drift * math.sqrt(DT), rel=0.02)
    assert abs(np.mean(inc)) < 4 * drift * math.sqrt(DT) / math.sqrt(len(inc))


def test_stages_compose_in_the_documented_order() -> None:
    """bias, then the hold, then the quantisation, then the delay (hand-checked values)."""
    p = ForcePipeline(SensorConfig(bias=0.3, hold=2, quantization=1.0, delay=1), DT)
    out = [p(v) for v in (0.0, 1.0, 2.0, 3.0, 4.0)]
    # +0.3: 0.3 1.3 2.3 3.3 4.3; hold 2: 0.3 0.3 2.3 2.3 4.3; round: 0 0 2 2 4; delay 1
    assert out == [0.0, 0.0, 0.0, 2.0, 2.0]


@pytest.mark.slow
def test_no_sensor_table_is_bit_identical_and_noise_still_works() -> None:
    sc = load(NOMINAL).with_values(noise={"sample_time": DT, "force_std": 0.5, "seed": 4})
    a = run(sc)
    b = run(sc.with_values(sensor={"source": "contact"}))
    assert np.array_equal(a.data, b.data)
    c = run(sc.with_values(sensor={"bias": 0.25}))  # same noise stream, shifted by the bias
    assert c.fm[0] - a.fm[0] == pytest.approx(0.25, abs=1e-15)


@pytest.mark.slow
def test_first_false_detection_is_at_bias_gamma2() -> None:
    sc = load(NOMINAL)
    bt = bias_threshold(sc, lo=1.5, hi=2.5, tol=1e-5)
    assert bt.lo < sc.controller.gamma2 <= bt.hi


@pytest.mark.parametrize("sensor, field", [
    ({"delay": -1}, "sensor.delay"), ({"delay": 1.5}, "sensor.delay"),
    ({"hold": 0}, "sensor.hold"), ({"lowpass_hz": -1.0}, "sensor.lowpass_hz"),
    ({"lowpass_hz": 10.0, "moving_average": 3}, "sensor.moving_average"),
    ({"source": "foot"}, "sensor.source"), ({"source": "wrist"}, "sensor.source"),
    ({"tare": True}, "sensor.tare"), ({"tare": 1}, "sensor.tare"),
    ({"quantisation": 0.1}, "sensor.quantisation"), ({"bias": float("nan")}, "sensor.bias"),
    ({"drift": -0.1}, "sensor.drift"),
])
def test_bad_sensor_keys_are_refused_naming_the_field(sensor: dict[str, Any], field: str) -> None:
    raw = {"environment": {"ke": 10.0, "be": 0.3},
           "controller": {"design": "auto", "fd": 5.0}, "noise": {"sample_time": DT},
           "sensor": sensor}
    with pytest.raises(ScenarioError) as e:
        from_dict(raw)
    assert e.value.field == field


def test_a_stage_needs_a_sample_time_on_the_reduced_model() -> None:
    raw = {"controller": {"design": "auto", "fd": 5.0}, "sensor": {"bias": 0.1}}
    with pytest.raises(ScenarioError) as e:
        from_dict(raw)
    assert e.value.field == "noise.sample_time"


# ----------------------------------------------------------------------------- the arm
ARM = NOMINAL.parent / "arm_nominal.toml"


def test_arm_bias_equilibrium_and_delay_shift() -> None:
    """The same pipeline on the arm: the bias equilibrium and the k-sample shift."""
    sc = load(ARM).with_values(run={"duration": 5.0}, sensor={"bias": 0.5, "delay": 3})
    res = run(sc)
    kf, fd = sc.controller.kf, sc.fd
    assert res.metrics.bounces == 0
    assert res.fc[-1] == pytest.approx(fd - 0.5 * (1.0 - 1.0 / kf), rel=1e-9)
    fc, fm = per_sample(res)
    assert np.array_equal(fm[3:], fc[:-3] + 0.5)


@pytest.mark.slow
@pytest.mark.parametrize("tare", [False, True])
def test_wrist_sensor_reads_the_contact_force_at_rest_and_the_tool_inertia_in_flight(
        tare: bool) -> None:
    """source = "wrist": -n . F_sensor minus the tool's weight (model or tare) is
    fc - m_tool n . a_tool; in free flight that is m_tool * u/m (x1'' = u/m, SI), at rest in
    contact fc (measured: within 1e-9 N after 4 s); the run switches at the same sample."""
    sc = load(ARM).with_values(run={"duration": 5.0})
    box: dict[str, float] = {}
    res = run(sc.with_values(sensor={"source": "wrist", "tare": tare}),
              observer=lambda pl, t, q, y, u: box.setdefault("m", pl.tool_mass_kg))
    assert box["m"] == pytest.approx(0.76)  # panda_hand 0.73 + two fingers 0.015 (URDF)
    t = res.t
    last = np.r_[t[1:] != t[:-1], True]
    fm, u, x1, fc, ts = res.fm[last], res.u[last], res.x1[last], res.fc[last], t[last]
    free = x1[1:] < -0.01
    pred = box["m"] * 1e-3 * u[:-1] / sc.plant.mass
    assert np.max(np.abs(fm[1:][free] - pred[free])) < 1e-9
    rest = ts >= 4.0
    assert np.max(np.abs(fm[rest] - fc[rest])) < 1e-8
    ideal = run(sc)
    assert [j.t for j in res.jumps] == [j.t for j in ideal.jumps]


def test_wrist_scenario_on_the_reduced_model_reads_the_contact_force() -> None:
    """hyforce compare runs an arm scenario on the reduced model too: its tool is massless,
    so its wrist reads fc (the other stages still apply)."""
    sc = load(ARM).with_values(run={"duration": 2.0},
                               sensor={"source": "wrist", "tare": True, "delay": 2})
    fc, fm = per_sample(run(sc, plant="reduced", period=sc.arm.control_period))
    assert np.array_equal(fm[2:], fc[:-2])


def test_describe_pipeline_records_the_scenarios_stages_and_says_them_in_one_line() -> None:
    """describe_pipeline: every [sensor] key and the noise as the scenario has them, the
    active stages in the pipeline's order, and the line the studies print (delays and windows
    in samples and in ms at the sampling period)."""
    from hyforce_mj.sim.sensing import describe_pipeline

    sc = load(NOMINAL).with_values(
        noise={"force_std": 0.5, "position_std": 0.01, "sample_time": 2e-3},
        sensor={"bias": 0.2, "lowpass_hz": 50.0, "hold": 2, "quantization": 0.01, "delay": 3})
    d = describe_pipeline(sc.noise, sc.sensor)
    assert {k: d[k] for k in sc.sensor.to_dict()} == sc.sensor.to_dict()
    assert (d["force_std"], d["position_std"], d["velocity_std"], d["sample_time"]) == \
        (0.5, 0.01, 0.0, 2e-3)
    assert d["stages"] == ["bias", "noise", "lowpass", "hold", "quantization", "delay"]
    assert d["text"] == ("sensor: bias 0.2 N, sigma 0.5 N, x1 noise 0.01 mm, low-pass 50 Hz, "
                         "hold 2 samples (4 ms), quantisation 0.01 N, delay 3 samples (6 ms), "
                         "every 2 ms")
    # a study's own sigma (one per row) replaces the scenario's; noise-free stages still act
    rows = describe_pipeline(sc.noise, sc.sensor, 1e-3, force_std=(0.0, 1.0))
    assert rows["force_std"] == [0.0, 1.0] and rows["sample_time"] == 1e-3
    assert rows["text"].startswith("sensor: bias 0.2 N, sigma 0, 1 N (per row), x1 noise")
    assert "delay 3 samples (3 ms), every 1 ms" in rows["text"]
    quiet = describe_pipeline(sc.noise, SensorConfig(delay=1), force_std=0.0)
    assert quiet["stages"] == ["delay"]
    # position noise is noise: not "noise-free"
    assert quiet["text"] == "sensor: x1 noise 0.01 mm, delay 1 sample (2 ms), every 2 ms"
    exact = load(NOMINAL)
    assert describe_pipeline(exact.noise, exact.sensor)["text"] == \
        "sensor: exact (continuous, noise-free)"
    assert describe_pipeline(exact.noise, exact.sensor, 1e-3)["text"] == \
        "sensor: noise-free, every 1 ms"
