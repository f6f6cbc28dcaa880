"""Scenario files (TOML), validated once, in one place. Units: N, mm, s (see units.py).

::

    [plant]        kind = "reduced" | "arm";  mass [N*s^2/mm] = 1;
                   contact = "bilateral" | "unilateral" (default bilateral; always unilateral
                   on the arm, whose MuJoCo contact cannot pull)
    [environment]  ke [N/mm] (> 0);  be [N*s/mm] (> 0);  mu [-] = 0 (plate friction, arm only:
                   0 frictionless, > 0 Coulomb with MuJoCo's elliptic cone, condim 3);
                   step = { t [s], ke [N/mm], be [N*s/mm] }: the surface changes at t
                   (contact.SurfaceStep; ke, be default to the values before); a ke above
                   1e3 N/mm or be above 1e2 N*s/mm is noted as N/m typed as N/mm (unit_slips)
    [controller]   law = "hybrid" | "discontinuous" | "threshold" | "affine";
                   design = "auto" | "manual" | "robust"
                   kp [1/s^2] = 2;  kd [1/s] = 0.5 (per unit mass);  kf [-];  fd [N];  x1d [mm]
                   gamma1, gamma2 [N] (hysteresis);  gamma [N] (threshold law; default gamma2)
                   p1 = 2, p2 = 0.005 (Lemma 5.1's P_f eigenvalues, used by auto and robust)
                   design_ke [N/mm], design_be [N*s/mm]: the surface the controller is designed
                   for (design = "auto"; default: [environment]'s, i.e. no model mismatch)
                   ke_range [N/mm], be_range [N*s/mm] = [lo, hi]; certificate = "per-plant" |
                   "fixed" (design = "robust", see hyforce_mj.robust)
                   law = "affine": [[controller.mode]] (name, u) and [[controller.guard]]
                   (from, to, when, strict) tables, fd [N] (what the metrics judge), x1d
                   [mm] optional; design = "manual" (see hyforce_mj.affine)
    [initial]      x1 [mm] = -1;  x2 [mm/s] = 0;  q = 0 | 1 (law = "affine": a mode's
                   0-based index or its name)
    [noise]        force_std [N], position_std [mm], velocity_std [mm/s], seed, sample_time [s]
    [sensor]       the force sensor pipeline (hyforce_mj.sensing): source = "contact" | "wrist",
                   bias [N], drift [N/sqrt(s)], lowpass_hz [Hz] | moving_average [samples],
                   hold [samples], quantization [N], delay [samples], tare (wrist)
    [run]          duration [s] = 10;  output_dt [s] = 1e-3;  max_jumps = 10000;
                   chatter_dwell [s] = 0 (> 0: jumps closer than this stop the run as "zeno")
    [arm]          see hyforce_mj.arm.config (only with plant.kind = "arm")
    [task]         a tangential path while the force is regulated: see hyforce_mj.arm.task
                   (the arm only; the reduced model ignores it and mu)

With ``design = "auto"`` the missing kf, x1d, gamma1, gamma2 come from the design
procedure (Lemma 5.1, Sec. V) for the controller's belief ``design_ke, design_be``; given ones
are checked against their admissible ranges. With ``design = "robust"`` they come from
``robust.robust_design`` over ``ke_range x be_range`` (one design for every surface of the
box). With ``design = "manual"`` every gain the law uses must be given. The plant (reduced
model or arm) always presses on ``[environment]``, the truth; so does the sampling check.
"""

from __future__ import annotations

import copy
import hashlib
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from .affine import AffineController, parse
from .contact import CONTACT_KINDS, KelvinVoigt, SurfaceStep, surface_step_from_dict
from .control import (
    LAWS,
    Discontinuous,
    ForceLaw,
    HybridHysteresis,
    PositionPD,
    SwitchedController,
    Threshold,
)
from .design import Design, DesignRequest, design
from .errors import DesignError, ScenarioError
from .errors import suggest as _suggest
from .robust import CERTIFICATES, RobustDesign, check_range, robust_design
from .sensing import NoiseConfig, SensorConfig, sensor_config_from_dict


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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, one frozen config per section. ``controller`` holds the resolved
    gains (designed ones filled in when ``design = "auto"``), ``design`` the design procedure's
    result (None for ``design = "manual"``); ``build_controller()`` makes the controller
    object. Change values with ``with_values`` (re-validated, re-designed)."""

    plant: PlantConfig
    environment: EnvironmentConfig
    controller: ControllerConfig
    initial: InitialConfig
    noise: NoiseConfig
    run: RunConfig
    arm: Any = None  #: hyforce_mj.arm.config.ArmConfig when plant.kind == "arm"
    design: Design | None = None  #: design = "auto": the design for design_ke, design_be
    name: str = "scenario"
    source_hash: str = ""  #: sha256 of the file's bytes
    raw: dict[str, Any] = field(default_factory=dict, repr=False)  #: the parsed document
    #: one line per value the validation changed on its own (e.g. bilateral -> unilateral on
    #: the arm); the CLI prints them, summaries record them
    notes: tuple[str, ...] = ()
    robust: RobustDesign | None = None  #: design = "robust": the design over the box
    task: Any = None  #: hyforce_mj.arm.task.TaskConfig when a [task] section is given
    sensor: SensorConfig = field(default_factory=SensorConfig)  #: the [sensor] pipeline
    #: law = "affine": the controller of the [[controller.mode]] and [[controller.guard]] tables
    affine: AffineController | None = None

    @property
    def fd(self) -> float:
        """The desired contact force [N] (always resolved: required by every law)."""
        assert self.controller.fd is not None
        return self.controller.fd

    @property
    def x1d(self) -> float:
        """The position set-point [mm] (resolved for every built-in law; law = "affine":
        the given one, else 0)."""
        x1d = self.controller.x1d
        return 0.0 if x1d is None else x1d

    @property
    def env(self) -> KelvinVoigt:
        return KelvinVoigt(self.environment.ke, self.environment.be, self.plant.contact)  # type: ignore[arg-type]

    def build_controller(self) -> SwitchedController | AffineController:
        """The controller object of the resolved gains (PD scaled by plant.mass); law =
        "affine": the ``AffineController`` of the scenario's tables."""
        c = self.controller
        if self.affine is not None:
            return self.affine
        pos = PositionPD(c.kp, c.kd, float(c.x1d), self.plant.mass)  # type: ignore[arg-type]
        force = ForceLaw(float(c.kf), float(c.fd))  # type: ignore[arg-type]
        if c.law == "hybrid":
            return HybridHysteresis(pos, force, gamma1=float(c.gamma1), gamma2=float(c.gamma2))  # type: ignore[arg-type]
        if c.law == "threshold":
            return Threshold(pos, force, gamma=float(c.gamma))  # type: ignore[arg-type]
        return Discontinuous(pos, force)

    def with_values(self, **sections: dict[str, Any]) -> Scenario:
        """A re-validated copy with some keys replaced, e.g. ``with_values(initial={"x1": -2})``.

        Works on the original document, so design = "auto" re-designs what was not given;
        a value of None removes the key (back to its default or to the design's choice)."""
        raw = copy.deepcopy(self.raw)
        for sec, vals in sections.items():
            table = raw.setdefault(sec, {})
            for k, v in vals.items():
                if v is None:
                    table.pop(k, None)
                else:
                    table[k] = v
        return from_dict(raw, name=self.name, source_hash=self.source_hash)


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
    ("controller", "law"): (*LAWS, "affine"),
    ("controller", "design"): ("auto", "manual", "robust"),
    ("controller", "certificate"): CERTIFICATES,
}
_RANGES = {("controller", "ke_range"), ("controller", "be_range")}
_POSITIVE = {("plant", "mass"), ("environment", "ke"), ("environment", "be"),
             ("controller", "kp"), ("controller", "kd"), ("controller", "kf"),
             ("controller", "fd"), ("controller", "x1d"), ("controller", "p1"),
             ("controller", "p2"), ("controller", "design_ke"), ("controller", "design_be"),
             ("run", "duration"), ("run", "output_dt"),
             ("run", "max_jumps")}
_NONNEG = {("noise", "force_std"), ("noise", "position_std"), ("noise", "velocity_std"),
           ("noise", "sample_time"), ("noise", "seed"), ("run", "chatter_dwell"), ("controller", "gamma1"),
           ("controller", "gamma2"), ("controller", "gamma"), ("environment", "mu")}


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


def from_dict(raw: dict[str, Any], name: str = "scenario", source_hash: str = "") -> Scenario:
    """Validate a parsed scenario document; raise ``ScenarioError`` naming the field."""
    if not isinstance(raw, dict):
        raise ScenarioError("", "a scenario must be a TOML table")
    valid = [*SECTIONS, "arm", "task", "sensor"]
    for key in raw:
        if key not in valid:
            raise ScenarioError(key, "unknown section" + _suggest(key, valid))
    raw_in = raw
    raw, tables, q_given = _split_affine(raw)
    parts: dict[str, Any] = {}
    keys: dict[str, set[str]] = {}
    for sec, cls in SECTIONS.items():
        parts[sec], keys[sec] = _section(raw, sec, cls)
    affine = _affine(parts["controller"], keys["controller"], tables, q_given)
    if affine is not None:
        parts["initial"] = replace(parts["initial"], q=_initial_mode(affine, q_given))
    plant, ctrl, noise = parts["plant"], parts["controller"], parts["noise"]
    env = parts["environment"]
    if env.step is not None:
        parts["environment"] = env = replace(env, step=surface_step_from_dict(
            env.step, env.ke, env.be, parts["run"].duration, ScenarioError))
    notes: list[str] = []
    if plant.kind == "arm":
        # MuJoCo's contact cannot pull: on the arm the law is unilateral whatever the file
        # says, so that a reduced scenario runs unchanged by switching plant.kind
        if plant.contact != "unilateral":
            notes.append(f"plant.contact: {plant.contact!r} runs as 'unilateral' on the arm "
                         "(MuJoCo's contact cannot pull)")
        plant = replace(plant, contact="unilateral")
    if noise.noisy and noise.sample_time <= 0 and plant.kind == "reduced":
        raise ScenarioError("noise.sample_time",
                            "must be > 0 when a noise standard deviation is > 0")
    sensor = sensor_config_from_dict(raw.get("sensor", {}))
    if sensor.active and noise.sample_time <= 0 and plant.kind == "reduced":
        raise ScenarioError("noise.sample_time", "must be > 0 when a [sensor] stage is on "
                                                 "(the pipeline works on samples)")
    if sensor.source == "wrist" and plant.kind != "arm":
        raise ScenarioError("sensor.source", "'wrist' needs plant.kind = 'arm' (the reduced "
                                             "model has no wrist)")
    arm = None
    if plant.kind == "arm" or "arm" in raw:
        if not isinstance(raw.get("arm", {}), dict):
            raise ScenarioError("arm", "must be a table ([arm])")
        from .arm.config import arm_config_from_dict

        arm = arm_config_from_dict(raw.get("arm", {}), prefix="arm")
    task = None
    if "task" in raw:
        from .arm.task import task_config_from_dict

        task = task_config_from_dict(raw["task"], prefix="task")
    if arm is not None:
        from .arm.contact import check_friction

        check_friction(parts["environment"].mu, arm)
    _check_design_keys(ctrl, keys["controller"])
    notes += unit_slips(parts["environment"], ctrl)
    if affine is None:
        ctrl, des, rob = _resolve_controller(ctrl, parts["environment"], plant)
    else:
        des, rob = None, None
    period, where = noise.sample_time, "noise.sample_time"
    if period <= 0 and arm is not None:
        period, where = arm.control_period, "arm.control_period"
    if period > 0:
        # the TRUE surface: sampling stability is a property of the real closed loop
        env = parts["environment"]
        def rate(e: EnvironmentConfig) -> float | None:
            return None if affine is None else affine.loop_rate(e.ke, e.be, plant.mass)

        check_period(where, period, ctrl, env, plant.mass, rate(env))
        if env.step is not None:  # and on the surface after the step
            after = env.after()
            check_period(where, period, ctrl, after, plant.mass, rate(after))
    return Scenario(plant, parts["environment"], ctrl, parts["initial"], noise, parts["run"],
                    arm, des, name, source_hash, copy.deepcopy(raw_in), tuple(notes), rob, task,
                    sensor, affine)


_AFFINE_TABLES = ("mode", "guard")
#: [controller] keys an affine law takes (its modes' coefficients are the law)
_AFFINE_KEYS = {"law", "design", "fd", "x1d"}


def _split_affine(raw: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """``raw`` without the affine law's tables (and, with law = "affine", without
    initial.q, which may name a mode): (the rest, the tables, the given initial.q or None)."""
    ctrl = raw.get("controller")
    if not isinstance(ctrl, dict):
        return raw, {}, None
    tables = {k: ctrl[k] for k in _AFFINE_TABLES if k in ctrl}
    affine = ctrl.get("law") == "affine"
    init = raw.get("initial")
    q_given = init.get("q") if affine and isinstance(init, dict) else None
    if not tables and q_given is None:
        return raw, tables, None
    out = dict(raw)
    out["controller"] = {k: v for k, v in ctrl.items() if k not in _AFFINE_TABLES}
    if q_given is not None:
        out["initial"] = {k: v for k, v in init.items() if k != "q"}  # type: ignore[union-attr]
    return out, tables, q_given


def _affine(c: ControllerConfig, given: set[str], tables: dict[str, Any],
            q_given: Any) -> AffineController | None:
    """The affine controller (law = "affine"), after checking the keys that go with it."""
    if c.law != "affine":
        for k in _AFFINE_TABLES:
            if k in tables:
                raise ScenarioError(f"controller.{k}", f"used only with law = 'affine' "
                                                       f"(law = '{c.law}')")
        return None
    for k in sorted(given - _AFFINE_KEYS):
        raise ScenarioError(f"controller.{k}", "not used with law = 'affine' (the modes' "
                                               "coefficients are the law)")
    if c.design != "manual":
        raise ScenarioError("controller.design", "must be 'manual' with law = 'affine' (the "
                                                 f"coefficients are given), got '{c.design}'")
    if c.fd is None:
        raise ScenarioError("controller.fd", "required (desired contact force, N: what the "
                                             "metrics judge the law against)")
    return parse(tables.get("mode"), tables.get("guard"))


def _initial_mode(ctrl: AffineController, q: Any) -> int:
    """initial.q of an affine law: a mode's 0-based index or its name (default 0)."""
    if q is None:
        return 0
    if isinstance(q, str):
        if q not in ctrl.modes:
            raise ScenarioError("initial.q", f"unknown mode {q!r}; modes: {', '.join(ctrl.modes)}")
        return ctrl.modes.index(q)
    if isinstance(q, float) and q.is_integer():
        q = int(q)
    if isinstance(q, bool) or not isinstance(q, int) or not 0 <= q < len(ctrl.modes):
        raise ScenarioError("initial.q", f"must be a mode name or an index 0..{len(ctrl.modes) - 1}"
                                         f", got {q!r}")
    return q


_DESIGN_KEYS = {"design_ke": "auto", "design_be": "auto", "ke_range": "robust",
                "be_range": "robust", "certificate": "robust"}


def _check_design_keys(c: ControllerConfig, given: set[str]) -> None:
    """design_ke/design_be only with design = "auto"; the box only with "robust"."""
    for key, mode in _DESIGN_KEYS.items():
        if key in given and c.design != mode:
            raise ScenarioError(f"controller.{key}", f"used only with design = '{mode}' "
                                                     f"(design = '{c.design}')")
    if c.design == "robust":
        for key, unit in (("ke_range", "N/mm"), ("be_range", "N*s/mm")):
            if key not in given:
                raise ScenarioError(f"controller.{key}", f"required with design = 'robust' "
                                                         f"([lo, hi], {unit})")


def _designed(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig
              ) -> tuple[ControllerConfig, Design | None, RobustDesign | None]:
    """``c`` with the gains design = "auto" or "robust" chooses (unchanged for "manual")."""
    fd = float(c.fd or 0.0)
    if c.design == "auto":
        # the controller's belief (default: the truth); the plant keeps [environment]
        ke = env.ke if c.design_ke is None else c.design_ke
        be = env.be if c.design_be is None else c.design_be
        des = design(DesignRequest(
            ke=ke, be=be, fd=fd, kp=c.kp, kd=c.kd, p1=c.p1, p2=c.p2,
            mass=plant.mass, kf=c.kf, x1d=c.x1d, gamma1=c.gamma1, gamma2=c.gamma2))
        return (replace(c, kf=des.kf, x1d=des.x1d, gamma1=des.gamma1, gamma2=des.gamma2,
                        design_ke=ke, design_be=be), des, None)
    if c.design == "robust":
        rob = robust_design(c.ke_range, c.be_range, fd, c.kp, c.kd, c.p1, c.p2,
                            plant.mass, c.kf, c.x1d, c.gamma1, c.gamma2, c.certificate)
        return replace(c, kf=rob.kf, x1d=rob.x1d, gamma1=rob.gamma1, gamma2=rob.gamma2), None, rob
    return c, None, None


#: the gains the design chooses when they are not given, and their units
_DESIGNED = {"kf": "", "x1d": " mm", "gamma1": " N", "gamma2": " N"}


def _let_design_choose(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig,
                       field: str) -> str:
    """How to get out of a design refusal of a given gain: "; to let the design choose it:
    ..." when removing that gain (and then any other given gain the design refuses next)
    makes the design succeed, naming what it would choose; "" otherwise."""
    freed: list[str] = []
    while field in _DESIGNED and getattr(c, field) is not None and field not in freed:
        freed.append(field)
        free: dict[str, Any] = {field: None}
        c = replace(c, **free)
        try:
            chosen = _designed(c, env, plant)[0]
        except DesignError as e:
            field = e.field
            continue
        values = ", ".join(f"{k} = {getattr(chosen, k):.4g}{_DESIGNED[k]}" for k in freed)
        none = ", ".join(f"'{k}': None" for k in freed)
        keys = " and ".join(freed)
        return (f"; to let the design choose {'it' if len(freed) == 1 else 'them'} ({values}): "
                f"with_values(controller={{{none}}}) or remove {keys} from the file's "
                "[controller]")
    return ""


def _resolve_controller(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig
                        ) -> tuple[ControllerConfig, Design | None, RobustDesign | None]:
    """Fill or check gains; every failure names the field."""
    need = ["fd", "kf", "x1d"] + (["gamma1", "gamma2"] if c.law == "hybrid" else [])
    if c.law == "threshold":
        need += ["gamma"] if c.gamma is not None else ["gamma2"]
    if c.design in ("auto", "robust") and c.fd is None:
        raise ScenarioError("controller.fd", "required (desired contact force, N)")
    try:
        c, des, rob = _designed(c, env, plant)
    except DesignError as e:
        raise DesignError(f"controller.{e.field}",
                          e.message + _let_design_choose(c, env, plant, e.field)) from None
    for k in need:
        if getattr(c, k) is None:
            raise ScenarioError(f"controller.{k}", f"required for law = '{c.law}' unless "
                                                   "design = 'auto' or 'robust'")
    if c.law == "hybrid" and not c.gamma1 < c.gamma2:  # type: ignore[operator]
        raise ScenarioError("controller.gamma1",
                            f"must be < controller.gamma2 (got {c.gamma1:g} >= {c.gamma2:g})")
    if c.law == "threshold" and c.gamma is None:
        c = replace(c, gamma=c.gamma2)
    return c, des, rob


SAMPLING_BOUND = 0.3  #: largest rate*dt accepted for a sampled (zero-order-hold) loop


def loop_rate(c: ControllerConfig, env: EnvironmentConfig, mass: float) -> float:
    """Fastest rate of the closed loop [1/s]: max of kf*be/m, sqrt(kf*ke/m) (force loop),
    sqrt(kp + ke/m), kd + be/m (position loop in contact). ``env`` is the true surface (not
    the controller's belief design_ke, design_be): the sampled loop is stable or not on the
    plant it runs on."""
    ke, be = env.ke / mass, env.be / mass
    kf = float(c.kf)  # type: ignore[arg-type]
    return max(kf * be, math.sqrt(kf * ke), math.sqrt(c.kp + ke), c.kd + be)


def _above(x: float, bound: float) -> str:
    """``x`` (> bound) with the fewest significant digits (>= 3) that print it above bound."""
    for digits in range(3, 18):
        text = f"{x:.{digits}g}"
        if float(text) > bound:
            return text
    return repr(x)


# Above these a surface is most likely given in SI, 1000x too large (N/m typed as N/mm, N*s/m
# as N*s/mm): a note (Scenario.notes), and the sampling refusal names the slip.
#: N/mm (1e6 N/m): the paper's surfaces are 5-50 N/mm; only metal on metal is stiffer (Hertz, a
#: 20 mm steel tip at 5 N: ~2e4 N/mm), while 1e3-1e6 is the usual range of stiffnesses in N/m
KE_PLAUSIBLE = 1e3
#: N*s/mm (1e5 N*s/m): over 100x the damping of real contacts (~0.01-1 N*s/mm; the paper's 0.3)
BE_PLAUSIBLE = 1e2


def _slip(field: str, value: float, what: str, short: bool) -> str | None:
    """The note for a stiffness (``what = "ke"``) or damping (``"be"``) above its plausible
    bound (``short``: the clause a refusal appends), else None."""
    unit, si, bound, kind = (("N/mm", "N/m", KE_PLAUSIBLE, "as stiff as metal on metal") if
                             what == "ke" else
                             ("N*s/mm", "N*s/m", BE_PLAUSIBLE, "over 100x any real contact's "
                                                               "damping"))
    if not value > bound:
        return None
    if short:
        return f"{field} = {value:g} {unit} ({si} typed as {unit}? {value / 1000:g} {unit})"
    return (f"{field}: {value:g} {unit} is above {bound:g} {unit} ({kind}); {si} typed as "
            f"{unit}? {value:g} {si} = {value / 1000:g} {unit}")


def unit_slips(env: EnvironmentConfig, c: ControllerConfig | None = None,
               short: bool = False) -> list[str]:
    """One note per stiffness or damping (the surface, its step, the controller's belief and
    box) above ``KE_PLAUSIBLE`` / ``BE_PLAUSIBLE``, naming the likely unit slip."""
    vals: list[tuple[str, float | None, str]] = [
        ("environment.ke", env.ke, "ke"), ("environment.be", env.be, "be")]
    if env.step is not None:
        vals += [("environment.step.ke", env.step.ke, "ke"),
                 ("environment.step.be", env.step.be, "be")]
    if c is not None:
        vals += [("controller.design_ke", c.design_ke, "ke"),
                 ("controller.design_be", c.design_be, "be"),
                 ("controller.ke_range", c.ke_range[1] if c.ke_range else None, "ke"),
                 ("controller.be_range", c.be_range[1] if c.be_range else None, "be")]
    out = [_slip(f, v, w, short) for f, v, w in vals if v is not None]
    return [n for n in out if n is not None]


def check_period(where: str, dt: float, c: ControllerConfig, env: EnvironmentConfig,
                 mass: float, rate: float | None = None) -> None:
    """Refuse a control/sensor period too coarse for the loop (rate*dt > SAMPLING_BOUND);
    ``rate`` [1/s] if given (an affine law's ``loop_rate``), else ``loop_rate``'s."""
    rate = loop_rate(c, env, mass) if rate is None else rate
    if rate * dt > SAMPLING_BOUND:
        slip = ", ".join(unit_slips(env, short=True))
        slip = f"; is the surface in SI units? {slip}" if slip else ""
        raise ScenarioError(where, f"{dt:g} s is too coarse for this loop: rate*dt = "
                                   f"{_above(rate * dt, SAMPLING_BOUND)} > {SAMPLING_BOUND} "
                                   f"(rate {rate:.4g} 1/s from "
                                   f"kf, ke, be, kp, kd, mass); use <= {SAMPLING_BOUND / rate:.3g} s"
                                   + slip)


SHIPPED = Path(__file__).with_name("scenarios")  #: the scenarios shipped with the package


def shipped() -> list[str]:
    """Names of the shipped scenarios (``load(name)`` finds them from any directory)."""
    return sorted(p.stem for p in SHIPPED.glob("*.toml"))


def resolve(path: str | Path) -> Path:
    """``path`` itself if it exists; else a shipped scenario named by it (``paper_nominal``,
    ``paper_nominal.toml`` or ``scenarios/paper_nominal.toml``); else ``path`` unchanged."""
    p = Path(path)
    if p.exists():
        return p
    cand = SHIPPED / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if cand.is_file() and p.parent in (Path("."), Path("scenarios")):
        return cand
    return p


def load(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file (or a shipped scenario by name, see
    :func:`resolve`)."""
    p = resolve(path)
    try:
        text = p.read_bytes()
    except FileNotFoundError:
        if p.parent in (Path("."), Path("scenarios")):  # a shipped name, mistyped?
            raise ScenarioError(str(path), "no such file" + _suggest(
                p.stem if p.suffix == ".toml" else p.name, shipped(), "shipped scenarios")
                ) from None
        raise ScenarioError(str(path), "no such file (shipped scenarios: "
                            f"{', '.join(shipped())})") from None
    except OSError as e:
        raise ScenarioError(str(path), f"cannot read: {e.strerror}") from None
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(str(path), "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(path), f"malformed TOML: {e}") from None
    return from_dict(raw, name=p.stem, source_hash=hashlib.sha256(text).hexdigest())


def as_scenario(scenario: Scenario | str | Path) -> Scenario:
    """``scenario`` itself, or the scenario file at that path (:func:`load`)."""
    return scenario if isinstance(scenario, Scenario) else load(scenario)


def to_dict(sc: Scenario) -> dict[str, Any]:
    """The scenario with resolved values (designed gains filled in; None dropped)."""
    out: dict[str, Any] = {}
    for sec in SECTIONS:
        obj = getattr(sc, sec)
        out[sec] = {f.name: list(v) if isinstance(v, tuple) else v.to_dict()
                    if isinstance(v, SurfaceStep) else v
                    for f in fields(obj) if (v := getattr(obj, f.name)) is not None}
    if sc.controller.design != "robust":
        out["controller"].pop("certificate", None)
    if sc.affine is not None:  # only its own keys: the document reloads (from_dict) as it is
        out["controller"] = {k: v for k, v in out["controller"].items() if k in _AFFINE_KEYS}
        out["controller"].update(sc.affine.to_tables())
    if "arm" in sc.raw:
        out["arm"] = copy.deepcopy(sc.raw["arm"])
    if sc.task is not None:
        out["task"] = sc.task.to_dict()
    if "sensor" in sc.raw:
        out["sensor"] = sc.sensor.to_dict()
    return out
