"""Measurement model shared by both plants: sampling (zero-order hold), seeded noise and the
force/torque sensor pipeline of ``[sensor]``.

At each sampling instant ``t_k = k*sample_time`` the controller sees::

    x1m = x1 + N(0, position_std^2)     [mm]
    x2m = x2 + N(0, velocity_std^2)     [mm/s]
    fm  = P(f_k)                        [N]

and its output ``u`` is held until ``t_{k+1}``. ``f_k`` is the force source
(``sensor.source``): ``"contact"``, the true normal contact force ``fc`` (default), or
``"wrist"`` (arm only), a MuJoCo force sensor at the wrist projected on the plate normal with
the tool's weight compensated (see :mod:`hyforce_mj.arm.plant`). ``P`` is the pipeline, its
stages applied in this fixed order, each off at its default::

    1. bias + drift   y = f + bias + d_k,  d_k = d_{k-1} + drift*sqrt(dt)*N(0, 1), d_0 = 0
    2. white noise    y = y + N(0, force_std^2)                  ([noise] force_std)
    3. filter         first order: z_k = z_{k-1} + a (y_k - z_{k-1}), a = 1 - exp(-2 pi fc dt),
                      z_0 = y_0 (the exact discretisation of 1/(1 + s/(2 pi fc)) for a held
                      input), or moving average: z_k = mean(y_{k-N+1..k}) (fewer at the start)
    4. sample-hold    a new value every ``hold`` samples: h_k = z_{H floor(k/H)}
    5. quantisation   Q(h) = step * round(h/step)  (round half to even, numpy's)
    6. delay          fm_k = Q_{k - delay}  (Q_0 before the first ``delay`` samples)

``dt`` is the sampling period. Noise (x1, x2, fc) is drawn from one
``numpy.random.Generator(PCG64(seed))`` in the fixed order (x1, x2, fc) per sample (as before
the pipeline existed: a scenario without ``[sensor]`` is bit for bit unchanged); the drift
from its own ``Generator(PCG64(seed).jumped())``, one draw per sample. A seed reproduces a
run bit for bit on either plant."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.control import Measurement
from ..errors import ScenarioError
from ..scenario.sensor import NoiseConfig, SensorConfig
from .plant import PlantState


def describe_pipeline(noise: NoiseConfig, sensor: SensorConfig | None = None,
                      sample_time: float | None = None,
                      force_std: float | Sequence[float] | None = None) -> dict[str, Any]:
    """What shaped the measurement of a study's runs, as one JSON-ready object: the noise
    (``force_std`` [N], ``position_std`` [mm], ``velocity_std`` [mm/s]; the seeds are the
    study's own records), the period
    ``sample_time`` [s] (0: the exact continuous, noise-free simulation), every ``[sensor]``
    key, ``stages`` (the names of the pipeline's active stages, module docstring order,
    "noise" for stage 2), ``ideal`` (the controller sees the true x1, x2, fc: no noise, no
    stage, the contact force; sampled or not) and ``text``, the one line every study prints
    (:func:`sensor_line`).

    ``sample_time``: the period the runs used (default ``noise.sample_time``; the arm's
    control period when that is 0); ``force_std``: the study's force noise std [N] instead of
    ``noise.force_std``, one value or one per row (e.g. the Monte Carlo's sigmas)."""
    s = sensor or SensorConfig()
    dt = float(noise.sample_time if sample_time is None else sample_time)
    sig: float | list[float]
    if force_std is None:
        sig = float(noise.force_std)
    elif isinstance(force_std, int | float):
        sig = float(force_std)
    else:
        sig = [float(v) for v in force_std]
    sigmas = sig if isinstance(sig, list) else [sig]
    stages = [n for n, on in (("bias", s.bias != 0), ("drift", s.drift > 0),
                              ("noise", any(v > 0 for v in sigmas)),
                              ("lowpass", s.lowpass_hz > 0), ("moving_average", s.moving_average > 1),
                              ("hold", s.hold > 1), ("quantization", s.quantization > 0),
                              ("delay", s.delay > 0)) if on]
    d: dict[str, Any] = {"sample_time": dt, "force_std": sig,
                         "position_std": float(noise.position_std),
                         "velocity_std": float(noise.velocity_std),
                         **s.to_dict(), "stages": stages}
    d["ideal"] = not stages and s.source == "contact" and noise.position_std == 0 \
        and noise.velocity_std == 0
    d["text"] = sensor_line(d)
    return d


def describe_runs(noise: NoiseConfig, sensor: SensorConfig, plant: str,
                  control_period: float) -> dict[str, Any]:
    """:func:`describe_pipeline` of a study's runs on ``plant``: sampled at
    ``noise.sample_time``, else (the arm) at its ``control_period`` [s], else (the reduced
    model) the exact simulation (period 0)."""
    dt = noise.sample_time if noise.sample_time > 0 else (control_period if plant == "arm"
                                                          else 0.0)
    return describe_pipeline(noise, sensor, dt)


def sensor_line(d: dict[str, Any]) -> str:
    """The short line of a :func:`describe_pipeline` object, e.g. "sensor: sigma 0.5 N,
    low-pass 50 Hz, delay 2 samples (2 ms), every 1 ms"; "noise-free" when no noise acted,
    "sensor: exact (continuous, noise-free)" for the exact simulation)."""
    dt = d["sample_time"]
    if dt <= 0 and not d["stages"] and d["source"] == "contact":
        return "sensor: exact (continuous, noise-free)"

    def samples(n: int) -> str:
        word = f"{n} sample" + ("s" if n != 1 else "")
        return f"{word} ({n * dt * 1e3:g} ms)" if dt > 0 else word

    sig = d["force_std"]
    parts = []
    if d["source"] != "contact":
        parts.append(f"{d['source']} force" + (" (tared)" if d["tare"] else ""))
    if d["bias"] != 0:
        parts.append(f"bias {d['bias']:g} N")
    if d["drift"] > 0:
        parts.append(f"drift {d['drift']:g} N/sqrt(s)")
    if isinstance(sig, list):
        parts.append(f"sigma {', '.join(f'{v:g}' for v in sig)} N (per row)")
    elif sig > 0:
        parts.append(f"sigma {sig:g} N")
    if d["position_std"] > 0:
        parts.append(f"x1 noise {d['position_std']:g} mm")
    if d["velocity_std"] > 0:
        parts.append(f"x2 noise {d['velocity_std']:g} mm/s")
    if not any(p.startswith(("sigma", "x1 noise", "x2 noise")) for p in parts):
        parts.append("noise-free")
    if d["lowpass_hz"] > 0:
        parts.append(f"low-pass {d['lowpass_hz']:g} Hz")
    if d["moving_average"] > 1:
        parts.append(f"moving average {samples(d['moving_average'])}")
    if d["hold"] > 1:
        parts.append(f"hold {samples(d['hold'])}")
    if d["quantization"] > 0:
        parts.append(f"quantisation {d['quantization']:g} N")
    if d["delay"] > 0:
        parts.append(f"delay {samples(d['delay'])}")
    parts.append(f"every {dt * 1e3:g} ms" if dt > 0 else "exact (continuous)")
    return "sensor: " + ", ".join(parts)


class ForcePipeline:
    """Stages 1 and 3-6 of the module docstring on a force sequence sampled every ``dt`` s
    (white noise, stage 2, is added by :class:`Sensor` between ``bias_drift`` and ``shape``,
    from its own stream). ``__call__`` = all of them without noise."""

    def __init__(self, cfg: SensorConfig, dt: float, seed: int = 0) -> None:
        self.cfg = cfg
        self.dt = float(dt)
        self._rng = np.random.Generator(np.random.PCG64(seed).jumped())
        self._d = 0.0
        self._k = 0
        self._z: float | None = None
        self._a = 1.0 - math.exp(-2.0 * math.pi * cfg.lowpass_hz * dt) if cfg.lowpass_hz > 0 else 1.0
        self._win: deque[float] = deque(maxlen=max(1, cfg.moving_average))
        self._held = 0.0
        self._line: deque[float] = deque(maxlen=cfg.delay + 1)

    def bias_drift(self, f: float) -> float:
        """Stage 1: ``f + bias + d_k`` [N]; advances the random walk once per call after the
        first (d_0 = 0)."""
        c = self.cfg
        if c.drift > 0 and self._k > 0:
            self._d += c.drift * math.sqrt(self.dt) * float(self._rng.standard_normal())
        return f + c.bias + self._d

    def shape(self, y: float) -> float:
        """Stages 3-6 on one sample ``y`` [N]; returns the measured force."""
        c, k = self.cfg, self._k
        self._k += 1
        if c.lowpass_hz > 0:
            z = y if self._z is None else self._z + self._a * (y - self._z)
        elif c.moving_average > 1:
            self._win.append(y)
            z = sum(self._win) / len(self._win)
        else:
            z = y
        self._z = z
        if k % c.hold == 0:
            self._held = z
        h = self._held
        if c.quantization > 0:
            h = c.quantization * float(np.round(h / c.quantization))
        if c.delay == 0:
            return h
        if not self._line:
            self._line.extend([h] * (c.delay + 1))
        else:
            self._line.append(h)
        return self._line[0]

    def __call__(self, f: float) -> float:
        return self.shape(self.bias_drift(f))


class Sensor:
    """Seeded noisy sampler of a ``PlantState`` with the ``[sensor]`` pipeline on the force.

    ``source``: the force reading [N] of the current plant state when ``sensor.source`` is
    not "contact" (the arm's wrist sensor); ``dt``: the sampling period [s] (needed by the
    drift and the low-pass)."""

    def __init__(self, cfg: NoiseConfig, sensor: SensorConfig | None = None, dt: float = 0.0,
                 source: Callable[[], float] | None = None) -> None:
        self.cfg = cfg
        self.rng = np.random.Generator(np.random.PCG64(cfg.seed))
        self._std = np.array([cfg.position_std, cfg.velocity_std, cfg.force_std])
        self._noisy = cfg.noisy
        self.sensor = sensor or SensorConfig()
        self._source = source
        self._pipe = None
        if self.sensor.active:
            if not dt > 0:
                raise ScenarioError("noise.sample_time",
                                    "must be > 0 when a [sensor] stage is on")
            self._pipe = ForcePipeline(self.sensor, dt, cfg.seed)

    @property
    def builtin(self) -> bool:
        """Whether the force source is the contact force (no reading callback): what the
        arm's compiled closed loop can measure itself (:mod:`hyforce_mj.arm.blocks`)."""
        return self._source is None

    def stages(self) -> dict[str, float]:
        """The pipeline's numbers as :meth:`measure` uses them (the compiled closed loop's):
        ``noisy``, ``pipe`` (a stage is on), ``bias`` [N], ``drift`` (on), ``drift_step``
        (drift * sqrt(dt) [N]), ``lowpass`` (on), ``alpha``, ``average``, ``hold``,
        ``quantization`` [N], ``delay`` (samples)."""
        c, p = self.sensor, self._pipe
        return {"noisy": float(self._noisy), "pipe": float(p is not None),
                "bias": c.bias, "drift": float(c.drift > 0),
                "drift_step": c.drift * math.sqrt(p.dt) if p is not None else 0.0,
                "lowpass": float(c.lowpass_hz > 0), "alpha": p._a if p is not None else 1.0,
                "average": float(c.moving_average), "hold": float(c.hold),
                "quantization": c.quantization, "delay": float(c.delay)}

    def draw(self, count: int, first: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The noise of the next ``count`` samples, drawn as ``count`` calls of
        :meth:`measure` draw it (the same numbers, the same generators' order): the
        ``(count, 3)`` x1, x2, fc noise [mm, mm/s, N] (None if not noisy) and the drift's
        standard normals, one per sample after the run's first (``first``: the block starts
        there; None without drift)."""
        noise = self.rng.standard_normal((count, 3)) * self._std if self._noisy else None
        p = self._pipe
        drift = None
        if p is not None and p.cfg.drift > 0:
            drift = p._rng.standard_normal(count - 1 if first else count)
        return noise, drift

    def measure(self, s: PlantState) -> Measurement:
        f = s.fc if self._source is None else self._source()
        pipe = self._pipe
        if pipe is not None:
            f = pipe.bias_drift(f)
        if self._noisy:
            n = self.rng.standard_normal(3) * self._std
            x1, x2, f = s.x1 + float(n[0]), s.x2 + float(n[1]), f + float(n[2])
        else:
            x1, x2 = s.x1, s.x2
        if pipe is not None:
            f = pipe.shape(f)
        return Measurement(x1, x2, f)
