"""The validated ``Scenario``: ``from_dict`` (every section checked, the controller resolved,
once), ``with_values`` (a document variant) and ``replace`` (a typed variant, see
:mod:`hyforce_mj.scenario.variants`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any

from ..core.affine import AffineController
from ..core.contact import KelvinVoigt, surface_step_from_dict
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
from .controller import _affine, _check_design_keys, _initial_mode, _resolve_controller, _split_affine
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
