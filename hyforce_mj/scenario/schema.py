"""The scenario's sections as frozen dataclasses, their keys, choices and ranges, and the per-key
check (type, range, unknown keys with a suggestion). Units: N, mm, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from ..core.contact import CONTACT_KINDS, CONTACT_MODELS, SurfaceStep
from ..core.control import (
    LAWS,
)
from ..core.robust import CERTIFICATES, check_range
from ..errors import ScenarioError
from ..errors import suggest as _suggest
from .sensor import NoiseConfig


@dataclass(frozen=True, slots=True)
class PlantConfig:
    kind: str = "reduced"
    mass: float = 1.0
    contact: str = "bilateral"


@dataclass(frozen=True, slots=True)
class EnvironmentConfig:
    ke: float = 10.0
    be: float = 0.3
    mu: float = 0.0  #: plate friction (arm only)
    step: SurfaceStep | None = None  #: the surface changes at step.t (contact.SurfaceStep)
    #: the contact law: "kelvin_voigt" (ke, be) | "hunt_crossley" (ke, dissipation) |
    #: "hydroelastic" (the Drake arm only); see scenario.contact_model
    model: str = "kelvin_voigt"
    dissipation: float | None = None  #: s/mm, Hunt-Crossley's (fc = ke*x1*(1 + d*x2))
    #: the hydroelastic plate (Drake arm only): modulus E [N/mm^2] and slab thickness h [mm]
    hydroelastic_modulus: float | None = None
    slab_thickness: float | None = None

    def after(self) -> EnvironmentConfig:
        """The surface after the step (itself without one)."""
        if self.step is None:
            return self
        return replace(self, ke=self.step.ke, be=self.step.be, step=None)


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    law: str = "hybrid"
    design: str = "manual"
    kp: float = 2.0
    kd: float = 0.5
    kf: float | None = None
    fd: float | None = None
    x1d: float | None = None
    gamma1: float | None = None
    gamma2: float | None = None
    gamma: float | None = None
    p1: float = 2.0
    p2: float = 0.005
    design_ke: float | None = None  #: N/mm, the controller's belief (design = "auto")
    design_be: float | None = None  #: N*s/mm
    ke_range: tuple[float, float] | None = None  #: N/mm (design = "robust")
    be_range: tuple[float, float] | None = None  #: N*s/mm (design = "robust")
    certificate: str = "per-plant"  #: each plant's P_f ratio (design = "robust")


@dataclass(frozen=True, slots=True)
class InitialConfig:
    x1: float = -1.0
    x2: float = 0.0
    q: int = 0


@dataclass(frozen=True, slots=True)
class RunConfig:
    duration: float = 10.0
    output_dt: float = 1e-3
    max_jumps: int = 10_000
    chatter_dwell: float = 0.0  #: s; two jumps closer than this stop the run (0 = off)


SECTIONS: dict[str, type] = {
    "plant": PlantConfig,
    "environment": EnvironmentConfig,
    "controller": ControllerConfig,
    "initial": InitialConfig,
    "noise": NoiseConfig,
    "run": RunConfig,
}


_CHOICES = {
    ("plant", "kind"): ("reduced", "arm"),
    ("plant", "contact"): CONTACT_KINDS,
    ("environment", "model"): CONTACT_MODELS,
    ("controller", "law"): (*LAWS, "affine"),
    ("controller", "design"): ("auto", "manual", "robust"),
    ("controller", "certificate"): CERTIFICATES,
}


_RANGES = {("controller", "ke_range"), ("controller", "be_range")}


_POSITIVE = {("plant", "mass"), ("environment", "ke"), ("environment", "be"),
             ("controller", "kp"), ("controller", "kd"), ("controller", "kf"),
             ("controller", "fd"), ("controller", "x1d"), ("controller", "p1"),
             ("controller", "p2"), ("controller", "design_ke"), ("controller", "design_be"),
           ("environment", "hydroelastic_modulus"), ("environment", "slab_thickness"),
             ("run", "duration"), ("run", "output_dt"),
             ("run", "max_jumps")}


_NONNEG = {("noise", "force_std"), ("noise", "position_std"), ("noise", "velocity_std"),
           ("noise", "sample_time"), ("noise", "seed"), ("run", "chatter_dwell"), ("controller", "gamma1"),
           ("controller", "gamma2"), ("controller", "gamma"), ("environment", "mu"),
           ("environment", "dissipation")}


def _check_value(sec: str, key: str, value: Any, default: Any) -> Any:
    name = f"{sec}.{key}"
    if (sec, key) in _CHOICES:
        choices = _CHOICES[(sec, key)]
        if not isinstance(value, str) or value not in choices:
            raise ScenarioError(name, f"must be one of {', '.join(repr(c) for c in choices)}, "
                                      f"got {value!r}")
        return value
    if (sec, key) in _RANGES:
        return check_range(name, value, ScenarioError)
    if (sec, key) == ("environment", "step"):
        return value  # a table: checked against the surface and the duration in from_dict
    integer = isinstance(default, int) and not isinstance(default, bool) and key != "x1"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ScenarioError(name, f"must be {kind}, got {type(value).__name__} {value!r}")
    if integer:
        if isinstance(value, float):
            if not value.is_integer():
                raise ScenarioError(name, f"must be an integer, got {value!r}")
            value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(name, f"must be finite, got {value!r}")
    if (sec, key) in _POSITIVE and not value > 0:
        raise ScenarioError(name, f"must be > 0, got {value!r}")
    if (sec, key) in _NONNEG and not value >= 0:
        raise ScenarioError(name, f"must be >= 0, got {value!r}")
    if (sec, key) == ("initial", "q") and value not in (0, 1):
        raise ScenarioError(name, f"must be 0 (position) or 1 (force), got {value!r}")
    return value


def _section(raw: dict[str, Any], sec: str, cls: type) -> tuple[Any, set[str]]:
    data = raw.get(sec, {})
    if not isinstance(data, dict):
        raise ScenarioError(sec, f"must be a table ([{sec}]), got {type(data).__name__}")
    valid = [f.name for f in fields(cls)]
    defaults = {f.name: f.default for f in fields(cls)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in valid:
            raise ScenarioError(f"{sec}.{key}", "unknown key" + _suggest(key, valid))
        out[key] = _check_value(sec, key, value, defaults[key])
    return cls(**out), set(out)
