"""The [noise] and [sensor] sections: the measurement's sampling and noise, and the force sensor
pipeline's stages (see :mod:`hyforce_mj.sim.sensing` for what each stage does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from ..errors import ScenarioError


@dataclass(frozen=True, slots=True)
class NoiseConfig:
    """The ``[noise]`` section. Standard deviations in mm, mm/s, N; sample_time in s
    (0 = continuous, noise-free measurement: the exact hybrid simulation)."""

    force_std: float = 0.0
    position_std: float = 0.0
    velocity_std: float = 0.0
    seed: int = 0
    sample_time: float = 0.0

    @property
    def noisy(self) -> bool:
        return self.force_std > 0 or self.position_std > 0 or self.velocity_std > 0


SOURCES: tuple[str, ...] = ("contact", "wrist")


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """The ``[sensor]`` section: the force pipeline's stages (module docstring), all off by
    default. Forces in N, drift in N/sqrt(s), cutoff in Hz, delay/hold/window in samples."""

    source: str = "contact"  #: "contact" (true fc) | "wrist" (arm: MuJoCo F/T at the wrist)
    bias: float = 0.0  #: constant offset [N] (any sign)
    drift: float = 0.0  #: random-walk intensity of the bias [N/sqrt(s)]
    lowpass_hz: float = 0.0  #: first-order low-pass cutoff [Hz] (0: off)
    moving_average: int = 0  #: moving-average window [samples] (0 or 1: off)
    hold: int = 1  #: sample-and-hold: a new reading every ``hold`` samples (1: every sample)
    quantization: float = 0.0  #: quantisation step [N] (0: off)
    delay: int = 0  #: transport delay [whole samples]
    tare: bool = False  #: wrist: subtract the reading at t = 0 instead of the model's weight

    @property
    def active(self) -> bool:
        """Whether any stage changes the reading (the source aside)."""
        return (self.bias != 0 or self.drift > 0 or self.lowpass_hz > 0
                or self.moving_average > 1 or self.hold > 1 or self.quantization > 0
                or self.delay > 0)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


_INTS = {"moving_average", "hold", "delay"}


_NONNEG = {"drift", "lowpass_hz", "quantization", "moving_average", "delay"}


def sensor_config_from_dict(raw: Any, prefix: str = "sensor") -> SensorConfig:
    """Validate a ``[sensor]`` table; a bad key is a ``ScenarioError`` naming it."""
    if not isinstance(raw, dict):
        raise ScenarioError(prefix, f"must be a table ([{prefix}]), got {type(raw).__name__}")
    valid = [f.name for f in fields(SensorConfig)]
    out: dict[str, Any] = {}
    for key, v in raw.items():
        name = f"{prefix}.{key}"
        if key not in valid:
            import difflib

            near = difflib.get_close_matches(key, valid, n=1)
            raise ScenarioError(name, "unknown key" + (f"; did you mean '{near[0]}'?" if near
                                                       else f"; valid keys: {', '.join(valid)}"))
        if key == "source":
            if v not in SOURCES:
                raise ScenarioError(name, f"must be one of {', '.join(map(repr, SOURCES))}, "
                                          f"got {v!r}")
        elif key == "tare":
            if not isinstance(v, bool):
                raise ScenarioError(name, f"must be true or false, got {v!r}")
        elif key in _INTS:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(name, f"must be a whole number of samples, got {v!r}")
            if v < (1 if key == "hold" else 0):
                raise ScenarioError(name, f"must be >= {1 if key == 'hold' else 0}, got {v}")
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(name, f"must be a finite number, got {v!r}")
            v = float(v)
            if key in _NONNEG and v < 0:
                raise ScenarioError(name, f"must be >= 0, got {v!r}")
        out[key] = v
    cfg = SensorConfig(**out)
    if cfg.lowpass_hz > 0 and cfg.moving_average > 1:
        raise ScenarioError(f"{prefix}.moving_average",
                            "one filter at a time: set lowpass_hz = 0 or moving_average <= 1")
    if cfg.tare and cfg.source != "wrist":
        raise ScenarioError(f"{prefix}.tare", "used only with source = 'wrist'")
    return cfg
