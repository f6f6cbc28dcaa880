"""A run resolved before it starts (issue 21): the scenario and the plant's facts (on the arm
without inertia shaping, its natural mass along the normal, computed from the built model)
into the design, then the controller and the sensor, once; nothing downstream re-parses the
scenario. The exact simulation builds no plant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..core.contact import HuntCrossley, KelvinVoigt
from ..errors import InputError
from ..reduced.hunt_crossley import HuntCrossleyPlant
from ..reduced.plant import ReducedPlant
from ..scenario import Scenario
from ..scenario.contact_model import refuse_unsupported
from ..sim.plant import StepPlant
from ..sim.sensing import Sensor

PLANTS = ("reduced", "arm")


def exact_capable(controller: Any) -> bool:
    """Whether the exact simulator can run ``controller``: it describes its flow laws and
    jump sets (``law`` and ``guards``, the ``Controller`` protocol)."""
    return hasattr(controller, "law") and hasattr(controller, "guards")


def for_plant(sc: Scenario, plant: str | None) -> tuple[Scenario, str]:
    """``(scenario, kind)`` for the plant ``plant`` (default the scenario's): a reduced
    scenario on the arm gets the default ``[arm]`` section and unilateral contact."""
    if plant is not None and plant not in PLANTS:
        raise InputError("plant", f"must be one of {', '.join(PLANTS)}, got {plant!r}")
    kind = plant or sc.plant.kind
    if kind == "arm" and sc.plant.kind != "arm":
        sc = sc.replace(plant={"kind": "arm"})  # default [arm] section, re-validated
    return sc, kind


@dataclass(frozen=True)
class Resolved:
    """Everything a run needs, settled: the scenario as the run sees it (its plant's facts in
    it, designed for them), the controller, and for the sampled loop the built plant, its
    period [s] and the sensor (``plant`` None: the exact simulation)."""

    scenario: Scenario
    kind: str  #: "reduced" | "arm"
    controller: Any
    plant: StepPlant | None = None
    period: float = 0.0
    sensor: Sensor | None = None


def resolve(sc: Scenario, kind: str, controller: Any = None, period: float | None = None,
            observed: bool = False) -> Resolved:
    """Resolve a run of ``sc`` on ``kind`` (after :func:`for_plant`). ``controller``: used
    as given (default: the scenario's law); ``period`` [s] forces the sampled loop;
    ``observed``: an observer watches every sample (the sampled loop too)."""
    if kind == "reduced":
        refuse_unsupported(sc.environment, "reduced")
    if sc.sensor.active and kind == "reduced" and not (period or sc.noise.sample_time > 0):
        raise InputError("noise.sample_time", "must be > 0 when a [sensor] stage is on")
    exact = controller is None or exact_capable(controller)
    if kind == "reduced" and not observed and exact and not (period or sc.noise.sample_time > 0):
        return Resolved(sc, kind, controller if controller is not None else sc.build_controller())
    plant, p = make_plant(sc, kind)
    p = period or p
    if abs(plant.mass - sc.plant.mass) > 1e-12 * sc.plant.mass:
        # the arm without inertia shaping: its own apparent mass along the normal (from the
        # built model) is the plant mass; a design (auto) is made for it, gains scale with it
        sc = sc.replace(plant={"mass": plant.mass})
    ctrl = controller if controller is not None else sc.build_controller()
    if not p > 0:
        p = sc.run.output_dt  # an observed reduced run without a sensor period
    # the wrist sensor's reading on the arm; the reduced model (e.g. run(plant="reduced") of an
    # arm scenario, as hyforce compare does) has a massless tool: its wrist reads fc
    source = plant.capabilities.wrist_force if sc.sensor.source == "wrist" else None
    return Resolved(sc, kind, ctrl, plant, p, Sensor(sc.noise, sc.sensor, p, source))


def make_plant(sc: Scenario, kind: str | None = None) -> tuple[StepPlant, float]:
    """The scenario's plant (or ``kind``) and its control period [s]."""
    kind = kind or sc.plant.kind
    if kind == "arm":
        if sc.arm.engine == "mujoco":
            refuse_unsupported(sc.environment, "mujoco")  # MuJoCo's contact is Kelvin-Voigt
        from ..arm.plant import ArmPlant
        from ..drake.contact import surface_law

        # the plate's law (environment.model where the scenario has it: MuJoCo runs
        # Kelvin-Voigt only, refused otherwise in one line)
        law = surface_law(sc.environment, sc.arm.engine, sc.arm.tip_radius)
        cls: Any = ArmPlant
        extra: dict[str, Any] = {}
        if sc.arm.engine == "drake":  # the same plant protocol in Drake (optional extra)
            from ..drake import require

            require()
            from ..drake.plant import DrakeArmPlant

            cls, extra = DrakeArmPlant, {"law": law}
        arm = cls(sc.arm, ke=sc.environment.ke, be=sc.environment.be, mass=sc.plant.mass,
                  x1=sc.initial.x1, x2=sc.initial.x2, mu=sc.environment.mu, task=sc.task,
                  wrist=sc.sensor.source == "wrist", tare=sc.sensor.tare,
                  surface_step=sc.environment.step, **extra)
        period = sc.noise.sample_time if sc.noise.sample_time > 0 else sc.arm.control_period
        return arm, period
    refuse_unsupported(sc.environment, "reduced")
    surface = sc.surface
    if isinstance(surface, HuntCrossley):
        hc = HuntCrossleyPlant(surface, sc.plant.mass, sc.initial.x1, sc.initial.x2,
                               penetration_scale(sc))
        return hc, sc.noise.sample_time
    plant = ReducedPlant(sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2, surface_step(sc))
    return plant, sc.noise.sample_time


def penetration_scale(sc: Scenario) -> float:
    """Scale of the largest penetration a sound run reaches [mm]: the larger of the
    force-loop and set-point equilibria, fd/ke and x1d, and the start's magnitude."""
    return max(sc.fd / sc.environment.ke, sc.x1d, abs(sc.initial.x1), 1e-6)


def surface_step(sc: Scenario) -> tuple[float, KelvinVoigt] | None:
    """``(t_s, surface after)`` of ``[environment] step`` (None without one)."""
    st = sc.environment.step
    if st is None:
        return None
    return st.t, KelvinVoigt(st.ke, st.be, sc.plant.contact)  # type: ignore[arg-type]
