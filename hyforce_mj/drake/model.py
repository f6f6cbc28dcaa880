"""The scene in Drake: the arm's processed URDF in a discrete ``MultibodyPlant``, the tool-tip
sphere and the plate, Kelvin-Voigt point contact; the Pinocchio model of the same URDF text.

* URDF: :func:`hyforce_mj.arm.model.processed_urdf` (what MuJoCo and Pinocchio load), for
  Drake without its ``<collision>`` meshes (no collisions but tip/plate), the
  ``<safety_controller>`` tags and the ``<mujoco>`` block (Drake warns on both); the root link
  welded to the world. Joint damping and friction are absent (removed by processed_urdf).
* Plant: discrete, ``time_step = arm.timestep``, the SAP solver (``kSap``), point contact,
  no sampled output ports (the contact results are those of the step taken from the current
  state), the near-rigid regime off (``sap_near_rigid_threshold = 0``: the contact law is the
  compliant one at every stiffness), Drake's default gravity (-9.81 m/s^2 along z, MuJoCo's).
* Contact: a sphere (``tip_radius``) on the tip body, a box plate (``PLATE_HALF_SIZE``) on the
  world whose top face holds the plate point with outward normal n (as in MuJoCo), each with
  ``point_contact_stiffness = 2 ke`` and ``("material", "relaxation_time") = be/(2 ke)``,
  frictionless. Drake combines two compliant geometries' stiffnesses in series
  (``k = k1 k2/(k1 + k2) = ke``) and adds their relaxation times (``tau = tau1 + tau2 =
  be/ke``), measured: with ``be/ke`` on both the press test finds b = 2 be (600.0 for
  300 N*s/m), with ``be/(2 ke)`` 300.0000. SAP's force over a step is then implicit:
  ``f = max(0, ke x1' + be x2')`` at the end-of-step penetration ``x1' = x1 + dt x2'`` and rate
  ``x2'`` (:mod:`hyforce_mj.drake.plant`).

pydrake is imported here at module level: import this module only after
:func:`hyforce_mj.drake.require`.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pinocchio as pin
from pydrake.geometry import (
    AddCompliantHydroelasticPropertiesForHalfSpace,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    HalfSpace,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    CoulombFriction,
    DiscreteContactApproximation,
)
from pydrake.systems.framework import DiagramBuilder

from hyforce_mj.arm.model import PLATE_HALF_SIZE, TIP, plate_rotation, resolved_config, robot_model
from hyforce_mj.errors import ScenarioError
from hyforce_mj.scenario.arm import ArmConfig
from hyforce_mj.units import damping_to_si, mm_to_m, stiffness_to_si

from .contact import SurfaceLaw


@dataclass
class JointState:
    """The joint state the shared OSC (:class:`hyforce_mj.arm.osc.OSC`) reads where the MuJoCo
    arm has its ``MjData``: ``qpos`` [rad], ``qvel`` [rad/s] (filled from Drake's state each
    physics step), and no MuJoCo contact rows (``ncon = nefc = 0``: the contact terms are
    Drake's, set by :class:`hyforce_mj.drake.plant.DrakeOSC`)."""

    qpos: np.ndarray
    qvel: np.ndarray
    ncon: int = 0
    nefc: int = 0


@dataclass(frozen=True)
class DrakeWorld:
    """Drake's plant of one scene and the Pinocchio model of the same URDF; SI units. The
    fields the shared IK and OSC read have :class:`hyforce_mj.arm.model.World`'s names."""

    robot: str
    urdf: str  #: the processed URDF text (Pinocchio's; Drake's is it without collisions)
    diagram: Any  #: the Diagram (MultibodyPlant + SceneGraph)
    plant: Any  #: the MultibodyPlant
    context: Any  #: the diagram's root context
    plant_context: Any
    pin_model: pin.Model
    pin_data: pin.Data
    tip_frame: int  #: Pinocchio frame id of the tip-sphere centre
    q_lower: np.ndarray
    q_upper: np.ndarray
    tau_limit: np.ndarray  #: URDF effort limits [N*m]
    q_home: np.ndarray
    plate_point: np.ndarray  #: [m]
    plate_rotation: np.ndarray  #: columns (t1, t2, n)
    tip_radius: float  #: [m]
    timestep: float  #: [s]
    mj_data: JointState  #: the joint state the OSC reads (see JointState)
    mu: float = 0.0  #: frictionless (the only case the Drake arm runs)

    @property
    def plate_normal(self) -> np.ndarray:
        return self.plate_rotation[:, 2]

    @property
    def nv(self) -> int:
        return int(self.pin_model.nv)


def drake_urdf(urdf: str) -> str:
    """The processed URDF as Drake loads it (see the module docstring)."""
    root = ET.fromstring(urdf)
    for link in root.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
    for joint in root.findall("joint"):
        for sc in joint.findall("safety_controller"):
            joint.remove(sc)
    for mj in root.findall("mujoco"):
        root.remove(mj)
    return ET.tostring(root, encoding="unicode")


def _root_link(urdf: str) -> str:
    root = ET.fromstring(urdf)
    children = {c.get("link") for j in root.findall("joint") for c in j.findall("child")}
    roots = [lk.get("name") for lk in root.findall("link") if lk.get("name") not in children]
    if len(roots) != 1:
        raise RuntimeError(f"the URDF has {len(roots)} root links: {roots}")
    return str(roots[0])


def contact_properties(ke: float, be: float) -> ProximityProperties:
    """One geometry's half of the tip/plate Kelvin-Voigt contact: ke [N/mm], be [N*s/mm]
    (stiffness 2 ke, relaxation time be/(2 ke), frictionless; see the module docstring)."""
    k = stiffness_to_si(ke)
    props = ProximityProperties()
    AddContactMaterial(dissipation=None, point_stiffness=2.0 * k,
                       friction=CoulombFriction(0.0, 0.0), properties=props)
    props.AddProperty("material", "relaxation_time", damping_to_si(be) / (2.0 * k))
    return props


def hunt_crossley_properties(ke: float, dissipation: float) -> ProximityProperties:
    """One geometry's half of a Hunt-Crossley contact ``f = ke x1 (1 + d x2)``: ke [N/mm], d
    [s/mm] (stiffness 2 ke, dissipation d: equal stiffnesses average the dissipations)."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=dissipation * 1e3, point_stiffness=2.0 * stiffness_to_si(ke),
                       friction=CoulombFriction(0.0, 0.0), properties=props)
    return props


TIP_MESH_RESOLUTION = 1.0 / 40.0  #: the rigid-hydroelastic tip sphere's mesh size / radius


def hydroelastic_properties(law: SurfaceLaw, radius: float
                            ) -> tuple[ProximityProperties, ProximityProperties]:
    """The tip's rigid-hydroelastic properties (mesh resolution ``radius/40`` [m]) and the
    plate's compliant half-space ones (E [N/mm^2] -> Pa, h [mm] -> m, Hunt-Crossley d [s/mm]
    -> s/m), both frictionless."""
    tip = ProximityProperties()
    AddRigidHydroelasticProperties(radius * TIP_MESH_RESOLUTION, tip)
    AddContactMaterial(dissipation=0.0, friction=CoulombFriction(0.0, 0.0), properties=tip)
    plate = ProximityProperties()
    AddCompliantHydroelasticPropertiesForHalfSpace(mm_to_m(law.slab_thickness),
                                                   law.hydroelastic_modulus * 1e6, plate)
    AddContactMaterial(dissipation=law.dissipation * 1e3, friction=CoulombFriction(0.0, 0.0),
                       properties=plate)
    return tip, plate


def build_drake_world(config: ArmConfig, law: SurfaceLaw) -> DrakeWorld:
    """Drake's plant for ``config`` with the plate's ``law`` (:mod:`hyforce_mj.drake.contact`):
    Kelvin-Voigt ke [N/mm], be [N*s/mm] (SAP, point contact), Hunt-Crossley (``kSimilar``, point
    contact), hydroelastic (``kSimilar``, a compliant half-space plate under a rigid tip
    sphere); and the Pinocchio model; the joint order is checked to be the same in both."""
    rm = robot_model(config)  # every URDF robot of hyforce_mj.arm.source, the same text
    if rm.kind != "urdf":
        raise ScenarioError("arm.engine", "the Drake arm loads URDF robots; an MJCF robot "
                                          "(arm.mjcf) runs on engine = 'mujoco'")
    config = resolved_config(config)
    spec = rm
    urdf = rm.text
    text = drake_urdf(urdf)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, config.timestep)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap
                                             if law.model == "kelvin_voigt" else
                                             DiscreteContactApproximation.kSimilar)
    plant.set_contact_model(ContactModel.kHydroelastic if law.model == "hydroelastic"
                            else ContactModel.kPoint)
    plant.set_sap_near_rigid_threshold(0.0)
    log = logging.getLogger("drake")
    level = log.level
    # Drake's warnings here: the URDF's unsupported tags (transmissions, ...), and that a rigid
    # half space has no deformable contact (the hydroelastic plate is compliant; no
    # deformable body exists)
    log.setLevel(logging.ERROR)
    try:
        return _build(config, law, builder, plant, spec, urdf, text)
    finally:
        log.setLevel(level)


def _build(config: ArmConfig, law: SurfaceLaw, builder: Any, plant: Any, spec: Any, urdf: str,
           text: str) -> DrakeWorld:
    Parser(plant).AddModelsFromString(text, "urdf")
    base = _root_link(text)
    if base != "world":
        plant.WeldFrames(plant.world_frame(), plant.GetBodyByName(base).body_frame())
    r = mm_to_m(config.tip_radius)
    rot = plate_rotation(np.asarray(config.plate_normal))
    p = np.array([mm_to_m(v) for v in config.plate_point])
    tip = plant.GetBodyByName(TIP)
    if law.model == "hydroelastic":
        tip_props, plate_props = hydroelastic_properties(law, r)
        plant.RegisterCollisionGeometry(tip, RigidTransform(), Sphere(r), "tip", tip_props)
        half = HalfSpace.MakePose(cast(Any, rot[:, 2]), cast(Any, p))  # surface through p
        plant.RegisterCollisionGeometry(plant.world_body(), half, HalfSpace(), "plate",
                                        plate_props)
    else:
        props = (contact_properties(law.ke, law.be) if law.model == "kelvin_voigt"
                 else hunt_crossley_properties(law.ke, law.dissipation))
        plant.RegisterCollisionGeometry(tip, RigidTransform(), Sphere(r), "tip", props)
        centre = p - rot[:, 2] * PLATE_HALF_SIZE[2]
        pose = RigidTransform(RotationMatrix(rot), cast(Any, centre))
        plant.RegisterCollisionGeometry(plant.world_body(), pose,
                                        Box(*(2.0 * h for h in PLATE_HALF_SIZE)), "plate", props)
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    pm = pin.buildModelFromXML(urdf)
    if pm.nq != plant.num_positions() or pm.nv != plant.num_velocities():
        raise RuntimeError(f"dof mismatch: pinocchio {pm.nv}, drake {plant.num_velocities()}")
    for j in range(1, pm.njoints):  # same joint order in both
        dj = plant.GetJointByName(pm.names[j])
        if dj.position_start() != pm.joints[j].idx_q or dj.velocity_start() != pm.joints[j].idx_v:
            raise RuntimeError(f"joint order differs at {pm.names[j]}")
    return DrakeWorld(
        robot=config.robot, urdf=urdf, diagram=diagram, plant=plant, context=context,
        plant_context=plant_context, pin_model=pm, pin_data=pm.createData(),
        tip_frame=pm.getFrameId(TIP), q_lower=pm.lowerPositionLimit.copy(),
        q_upper=pm.upperPositionLimit.copy(),
        tau_limit=np.where(pm.effortLimit > 0.0, pm.effortLimit, np.inf),  # 0/none: no limit
        q_home=np.array(spec.home), plate_point=p, plate_rotation=rot, tip_radius=r,
        timestep=config.timestep, mj_data=JointState(np.zeros(pm.nq), np.zeros(pm.nv)))
