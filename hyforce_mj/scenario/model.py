"""The validated ``Scenario``: ``from_dict`` (every section checked, the controller resolved,
once), ``with_values`` (a document variant) and ``replace`` (a typed variant, see
:mod:`hyforce_mj.scenario.variants`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any

from ..core.affine import AffineController
from ..core.contact import HuntCrossley, KelvinVoigt, surface_step_from_dict
from ..core.control import (
    Discontinuous,
    ForceLaw,
    HybridHysteresis,
    PositionPD,
    SwitchedController,
    Threshold,
)
from ..core.design import Design
from ..core.robust import RobustDesign
from ..errors import ScenarioError
from ..errors import suggest as _suggest
from .checks import check_period, unit_slips
from .contact_model import KV, check_contact_model
from .controller import (
    _AFFINE_TABLES,
    _affine,
    _check_design_keys,
    _initial_mode,
    _resolve_controller,
    _split_affine,
)
from .schema import (
    SECTIONS,
    ControllerConfig,
    EnvironmentConfig,
    InitialConfig,
    PlantConfig,
    RunConfig,
    _section,
)
from .sensor import NoiseConfig, SensorConfig, sensor_config_from_dict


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
    arm: Any = None  #: hyforce_mj.scenario.arm.ArmConfig when plant.kind == "arm"
    design: Design | None = None  #: design = "auto": the design for design_ke, design_be
    name: str = "scenario"
    source_hash: str = ""  #: sha256 of the file's bytes
    raw: dict[str, Any] = field(default_factory=dict, repr=False)  #: the parsed document
    #: one line per value the validation changed on its own (e.g. bilateral -> unilateral on
    #: the arm); the CLI prints them, summaries record them
    notes: tuple[str, ...] = ()
    robust: RobustDesign | None = None  #: design = "robust": the design over the box
    task: Any = None  #: hyforce_mj.scenario.task.TaskConfig when a [task] section is given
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

    @property
    def surface(self) -> KelvinVoigt | HuntCrossley:
        """The true surface's contact law: :attr:`env` (Kelvin-Voigt), or ``HuntCrossley``
        when ``environment.model = "hunt_crossley"``."""
        e = self.environment
        if e.model == "hunt_crossley":
            return HuntCrossley(e.ke, float(e.dissipation or 0.0))
        return self.env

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
        """A copy with some keys replaced, e.g. ``with_values(initial={"x1": -2})``: the
        document's semantics (design = "auto" re-designs what was not given; a value of None
        removes the key: back to its default or to the design's choice), checked and designed
        only as far as the change needs (:meth:`replace`)."""
        return _replace(self, sections)

    def replace(self, **sections: dict[str, Any]) -> Scenario:
        """A typed variant, e.g. ``replace(initial={"x1": -2.0}, noise={"seed": 7})``: the
        same document semantics as :meth:`with_values` (a value of None removes the key: back
        to its default or to the design's choice), but only the changed keys are checked and
        the design is reused unless one of its inputs changed (the controller's given gains,
        the belief ``design_ke``/``design_be``, the true surface when the belief follows it,
        the plant mass). Another plant kind, an affine law's tables, ``[arm]``, ``[task]``
        or ``[sensor]`` go through the document (:meth:`with_values`)."""
        return _replace(self, sections)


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
    plant, model_notes = check_contact_model(env, keys["environment"], plant, ctrl,
                                             keys["controller"], "contact" in keys["plant"])
    notes += model_notes
    if plant.kind == "arm":
        # MuJoCo's contact cannot pull: on the arm the law is unilateral whatever the file
        # says, so that a reduced scenario runs unchanged by switching plant.kind
        if plant.contact != "unilateral":
            notes.append(f"plant.contact: {plant.contact!r} runs as 'unilateral' on the arm "
                         "(MuJoCo's contact cannot pull)")
        plant = replace(plant, contact="unilateral")
    sensor = sensor_config_from_dict(raw.get("sensor", {}))
    _check_sampled(noise, sensor, plant)
    if sensor.source == "wrist" and plant.kind != "arm":
        raise ScenarioError("sensor.source", "'wrist' needs plant.kind = 'arm' (the reduced "
                                             "model has no wrist)")
    arm = None
    if plant.kind == "arm" or "arm" in raw:
        if not isinstance(raw.get("arm", {}), dict):
            raise ScenarioError("arm", "must be a table ([arm])")
        from .arm import arm_config_from_dict

        arm = arm_config_from_dict(raw.get("arm", {}), prefix="arm")
    task = None
    if "task" in raw:
        from .task import task_config_from_dict

        task = task_config_from_dict(raw["task"], prefix="task")
    if arm is not None:
        from .arm import check_friction

        check_friction(parts["environment"].mu, arm)
    _check_design_keys(ctrl, keys["controller"])
    notes += unit_slips(parts["environment"], ctrl)
    if affine is None:
        ctrl, des, rob = _resolve_controller(ctrl, parts["environment"], plant)
    else:
        des, rob = None, None
    _check_periods(noise, arm, ctrl, parts["environment"], plant, affine)
    return Scenario(plant, parts["environment"], ctrl, parts["initial"], noise, parts["run"],
                    arm, des, name, source_hash, copy.deepcopy(raw_in), tuple(notes), rob, task,
                    sensor, affine)


def _check_sampled(noise: NoiseConfig, sensor: SensorConfig, plant: PlantConfig) -> None:
    """Noise and [sensor] stages act on samples: the reduced model needs a sample_time."""
    if noise.noisy and noise.sample_time <= 0 and plant.kind == "reduced":
        raise ScenarioError("noise.sample_time",
                            "must be > 0 when a noise standard deviation is > 0")
    if sensor.active and noise.sample_time <= 0 and plant.kind == "reduced":
        raise ScenarioError("noise.sample_time", "must be > 0 when a [sensor] stage is on "
                                                 "(the pipeline works on samples)")


def _check_periods(noise: NoiseConfig, arm: Any, ctrl: ControllerConfig,
                   env: EnvironmentConfig, plant: PlantConfig,
                   affine: AffineController | None) -> None:
    """The sampled loop's period (noise.sample_time, else the arm's control period) against
    the closed loop's fastest rate on the TRUE surface (sampling stability is a property of
    the real closed loop), and on the surface after a step."""
    period, where = noise.sample_time, "noise.sample_time"
    if period <= 0 and arm is not None:
        period, where = arm.control_period, "arm.control_period"
    if period <= 0:
        return

    def rate(e: EnvironmentConfig) -> float | None:
        return None if affine is None else affine.loop_rate(e.ke, e.be, plant.mass)

    check_period(where, period, ctrl, env, plant.mass, rate(env))
    if env.step is not None:
        after = env.after()
        check_period(where, period, ctrl, after, plant.mass, rate(after))


def _raw_with(raw: dict[str, Any], sections: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``raw`` with the keys of ``sections`` set (None: removed); new tables for the changed
    sections only (a Scenario's raw is never changed in place)."""
    out = dict(raw)
    for sec, vals in sections.items():
        table = dict(out.get(sec, {}))
        for k, v in vals.items():
            if v is None:
                table.pop(k, None)
            else:
                table[k] = v
        out[sec] = table
    return out


def _given(raw: dict[str, Any]) -> ControllerConfig:
    """The controller as the document gives it (nothing resolved), checked key by key."""
    ctrl = {k: v for k, v in raw.get("controller", {}).items() if k not in _AFFINE_TABLES}
    return _section({"controller": ctrl}, "controller", ControllerConfig)[0]


def _design_inputs(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig
                   ) -> tuple[ControllerConfig, tuple[float, float] | None, float]:
    """What the resolved controller depends on: the given controller, the belief
    (design = "auto": design_ke/design_be, the true surface where they are not given) and
    the plant mass."""
    belief = None
    if c.design == "auto":
        belief = (env.ke if c.design_ke is None else c.design_ke,
                  env.be if c.design_be is None else c.design_be)
    return c, belief, plant.mass


def _replace(sc: Scenario, sections: dict[str, dict[str, Any]]) -> Scenario:
    typed = set(SECTIONS)
    if (set(sections) - typed or "kind" in sections.get("plant", {})
            or (sc.plant.kind == "arm" and "contact" in sections.get("plant", {}))
            or (sc.affine is not None and "controller" in sections)
            or ((sc.environment.model != KV or {"model", "dissipation"}
                 & set(sections.get("environment", {})))
                and {"environment", "controller", "plant"} & set(sections))
            or any(not isinstance(v, dict) for v in sections.values())):
        return _from_document(sc, sections)
    raw = _raw_with(sc.raw, sections)
    new: dict[str, Any] = {}
    for sec, vals in sections.items():
        if sec == "controller":
            continue  # resolved below from the document's given keys
        mode_q = sec == "initial" and "q" in vals and sc.affine is not None  # a mode's name
        values = {k: v for k, v in vals.items() if v is not None and not (mode_q and k == "q")}
        checked = _section({sec: values}, sec, SECTIONS[sec])[0]  # the per-key checks; None:
        upd = {k: getattr(checked, k) for k in vals}  # back to the default
        if mode_q and sc.affine is not None:
            upd["q"] = _initial_mode(sc.affine, vals["q"])
        new[sec] = replace(getattr(sc, sec), **upd)
    plant = new.get("plant", sc.plant)
    noise = new.get("noise", sc.noise)
    run = new.get("run", sc.run)
    env = new.get("environment", sc.environment)
    raw_env = raw.get("environment", {})
    if "step" in raw_env and ("environment" in sections or "run" in sections):
        env = replace(env, step=surface_step_from_dict(raw_env["step"], env.ke, env.be,
                                                       run.duration, ScenarioError))
    elif "step" not in raw_env and env.step is not None:
        env = replace(env, step=None)
    _check_sampled(noise, sc.sensor, plant)
    if sc.arm is not None and env.mu != sc.environment.mu:
        from .arm import check_friction

        check_friction(env.mu, sc.arm)
    old_given = _given(sc.raw)
    given = _given(raw) if "controller" in sections else old_given
    notes = [n for n in sc.notes if n not in set(unit_slips(sc.environment, old_given))]
    notes += unit_slips(env, given)
    ctrl, des, rob = sc.controller, sc.design, sc.robust
    if sc.affine is None and (_design_inputs(given, env, plant)
                              != _design_inputs(old_given, sc.environment, sc.plant)):
        _check_design_keys(given, set(raw.get("controller", {})))
        ctrl, des, rob = _resolve_controller(given, env, plant)
    if ctrl is not sc.controller or env != sc.environment or noise != sc.noise \
            or plant != sc.plant:
        _check_periods(noise, sc.arm, ctrl, env, plant, sc.affine)
    return replace(sc, plant=plant, environment=env, controller=ctrl,
                   initial=new.get("initial", sc.initial), noise=noise, run=run,
                   design=des, robust=rob, raw=raw, notes=tuple(notes))


def _from_document(sc: Scenario, sections: dict[str, dict[str, Any]]) -> Scenario:
    """The variant through the whole document: every section validated again (another plant
    kind, an affine law's tables, [arm], [task], [sensor])."""
    return from_dict(_raw_with(sc.raw, sections), name=sc.name, source_hash=sc.source_hash)
