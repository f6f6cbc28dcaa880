"""URDF -> Pinocchio model + MuJoCo scene (tool-tip sphere, rigid plate), from one URDF text.

Both engines load the *same* processed URDF string (:func:`processed_urdf`):

* the example-robot-data URDF, with the Panda finger joints turned ``fixed`` (7 actuated DoF),
  every ``<dynamics>`` (damping, friction) and ``<visual>`` (.dae) element removed, mesh paths
  made absolute (MuJoCo reads the .stl collision meshes, used as visual geoms only);
* one extra massless link ``hyforce_tip`` fixed to the tool frame (``panda_hand_tcp``; UR5:
  ``tool0`` + 30 mm along its z): the centre of the tip sphere, z axis = approach direction;
* a ``<mujoco><compiler fusestatic="false" inertiafromgeom="false" .../>`` block so MuJoCo keeps
  every URDF link as a body (the tip frame survives) and takes masses from the URDF inertials.

MuJoCo then adds one sphere geom (radius ``tip_radius``, no mass: ``inertiafromgeom=false``) on
body ``hyforce_tip`` and a box ``plate`` fixed to the world whose top face contains the plate
point with outward normal n. Arm geoms have ``contype = conaffinity = 0``; the tip
(contype 1) and the plate (conaffinity 1) form the only contact pair: one contact, condim 1.
With friction (``mu > 0``) the tip's contype is 0 and an explicit ``<pair>`` tip/plate makes
the one contact instead: condim 3 (normal + 2 tangential rows, elliptic cone), friction ``mu``
and its own friction-row reference (``solreffriction``, see :mod:`hyforce_mj.arm.contact`).
Joint armature/damping/frictionloss are 0, so M(q), C(q,v)v + g(q) and the tip Jacobian agree
with Pinocchio to ~1e-15 (``tests/test_arm_parity.py``).
``arm.tool = "flat"`` makes the tip geom a cylinder (the flat tool), ``arm.surface = "sphere" |
"cylinder"`` the plate geom a sphere or cylinder (still named ``plate``); then
``World.shape`` holds the geometry (:mod:`hyforce_mj.arm.surfaces`) and ``World.tip_radius``
is the tool's face offset.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm import surfaces
from hyforce_mj.arm.source import TIP, Refused, RobotModel, check_mass_parity, erd_model, user_model
from hyforce_mj.scenario.arm import DEFAULT_PLATE_POSITION, ArmConfig
from hyforce_mj.units import mm_to_m

__all__ = ["PLATE_HALF_SIZE", "ROBOTS", "TIP", "Refused", "RobotSpec", "World", "build_world",
           "mj_spec", "plate_rotation", "processed_urdf", "resolved_config", "robot_model",
           "write_mjcf"]
PLATE_HALF_SIZE = (0.25, 0.25, 0.01)  #: plate box half extents [m] (tangential, thickness)


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """Where the tip goes and the home posture of one example-robot-data arm."""

    loader: str
    tip_parent: str
    tip_offset: tuple[float, float, float]  #: tip centre in the parent link frame [m]
    home: tuple[float, ...]  #: home joint angles [rad] (tool pointing down)
    fixed_joints: tuple[str, ...] = ()
    wrist: str = ""  #: the body under the wrist force sensor (the tool = its subtree)


ROBOTS: dict[str, RobotSpec] = {
    "panda": RobotSpec("panda", "panda_hand_tcp", (0.0, 0.0, 0.0),
                       (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
                       ("panda_finger_joint1", "panda_finger_joint2"), wrist="panda_hand"),
    "ur5": RobotSpec("ur5", "tool0", (0.0, 0.0, 0.03),
                     (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0), wrist="wrist_3_link"),
}


@dataclass(frozen=True)
class World:
    """Both engines' models of one scene; SI units (m, rad, N, N*m).

    ``plate_rotation`` has columns (t1, t2, n): two surface tangents and the outward normal.
    """

    robot: str
    urdf: str
    mj_model: mujoco.MjModel
    mj_data: mujoco.MjData
    pin_model: pin.Model
    pin_data: pin.Data
    tip_frame: int  #: Pinocchio frame id of the tip-sphere centre
    tip_body: int  #: MuJoCo body id carrying the tip sphere
    tip_geom: int
    plate_geom: int
    q_lower: np.ndarray
    q_upper: np.ndarray
    tau_limit: np.ndarray  #: URDF effort limits [N*m]
    q_home: np.ndarray
    plate_point: np.ndarray  #: [m]
    plate_rotation: np.ndarray
    tip_radius: float  #: [m]
    mu: float = 0.0  #: Coulomb friction of the tip/plate contact (0: frictionless, condim 1)
    wrist_site: int = -1  #: MuJoCo site of the wrist force sensor (-1: none)
    wrist_body: int = -1  #: the body under it (the tool is its subtree)
    #: the tool/surface geometry when it is not today's sphere on a plane (arm.surfaces);
    #: then ``tip_radius`` is the tool's face offset (the flat tool: half its thickness)
    shape: surfaces.Surface | None = None

    @property
    def plate_normal(self) -> np.ndarray:
        return self.plate_rotation[:, 2]

    @property
    def nv(self) -> int:
        return self.pin_model.nv


def plate_rotation(normal: np.ndarray) -> np.ndarray:
    """Deterministic frame (t1, t2, n) for a unit normal n (t1 = x for n = z)."""
    return surfaces.frame(normal)


def _loader(robot: str):
    from example_robot_data import robots_loader

    return robots_loader.ROBOTS[ROBOTS[robot].loader]


@lru_cache(maxsize=8)
def processed_urdf(robot: str) -> str:
    """The URDF text both engines load (see the module docstring)."""
    spec = ROBOTS[robot]
    loader = _loader(robot)(verbose=False)  # resolves the installed URDF and package dirs
    root = ET.parse(os.path.normpath(loader.df_path)).getroot()
    pkg = os.path.normpath(loader.model_path)
    for joint in root.findall("joint"):
        for dyn in joint.findall("dynamics"):
            joint.remove(dyn)
        if joint.get("name") in spec.fixed_joints:
            joint.set("type", "fixed")
            for child in list(joint):
                if child.tag in ("limit", "mimic", "safety_controller", "axis"):
                    joint.remove(child)
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            link.remove(vis)
        for mesh in link.iter("mesh"):
            fn = mesh.get("filename", "")
            mesh.set("filename", fn.replace("package://example-robot-data/robots", pkg))
    ET.SubElement(root, "link", name=TIP)
    tj = ET.SubElement(root, "joint", name=f"{TIP}_joint", type="fixed")
    ET.SubElement(tj, "origin", xyz=" ".join(repr(v) for v in spec.tip_offset), rpy="0 0 0")
    ET.SubElement(tj, "parent", link=spec.tip_parent)
    ET.SubElement(tj, "child", link=TIP)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="false",
                  inertiafromgeom="false", balanceinertia="false", strippath="false")
    return ET.tostring(root, encoding="unicode")


def robot_model(config: ArmConfig) -> RobotModel:
    """The robot both engines load: Panda and UR5 from :data:`ROBOTS` (hand-set), every other
    example-robot-data arm and the user's URDF/MJCF derived (:mod:`hyforce_mj.arm.source`)."""
    if config.user:
        path = config.urdf or config.mjcf or ""
        stamp = os.stat(path).st_mtime_ns if os.path.isfile(path) else 0
        return user_model(config.urdf, config.mjcf, config.package_dirs, config.tool_frame,
                          config.joints, config.home, stamp)
    if config.robot not in ROBOTS:
        return erd_model(config.robot)
    return _hand_set_model(config.robot)


@lru_cache(maxsize=8)
def _hand_set_model(robot: str) -> RobotModel:
    """The Panda's or the UR5's model (ROBOTS), parsed once per process (RobotModel is frozen)."""
    spec = ROBOTS[robot]
    names = tuple(n for n in _movable(processed_urdf(robot)))
    return RobotModel(robot, "urdf", processed_urdf(robot), "", names, spec.tip_parent,
                      spec.home, DEFAULT_PLATE_POSITION[robot], spec.wrist)


def _movable(urdf: str) -> list[str]:
    return [j.get("name", "") for j in ET.fromstring(urdf).findall("joint")
            if j.get("type") != "fixed"]


def resolved_config(config: ArmConfig) -> ArmConfig:
    """``config`` with ``plate_position`` filled by the robot's default (derived or hand-set);
    a user robot without a reachable default must give it (ScenarioError)."""
    if config.plate_position is not None:
        return config
    from dataclasses import replace

    rm = robot_model(config)
    point = rm.plate_point_mm
    if not all(np.isfinite(point)):
        why = rm.notes[-1] if rm.notes else "no plate point in front of the robot"
        raise Refused("arm.plate_position", f"the {config.robot}: {why}; give one")
    return replace(config, plate_position=point)


def mj_spec(config: ArmConfig, mu: float = 0.0, wrist: bool = False) -> mujoco.MjSpec:
    """MuJoCo spec of the scene: arm (no collisions), tip sphere, plate; physics options.
    ``mu > 0``: the tip/plate contact is an explicit pair with condim 3 and friction mu.
    ``wrist``: a site ``wrist`` at the origin of the robot's wrist body (RobotSpec.wrist) and
    a MuJoCo force sensor ``wrist_force`` there (the force between that body and its parent,
    in the site frame; only then, since force sensors cost a post-constraint RNE per step)."""
    rm = robot_model(config)
    config = resolved_config(config)
    spec = rm.mj_spec()
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
        g.rgba = [0.75, 0.75, 0.78, 1.0]
    surfaces.add_tool(spec.body(TIP), config, 1 if mu == 0 else 0)
    surfaces.add_surface(spec.worldbody, config, PLATE_HALF_SIZE)
    if mu > 0:
        # solref/solimp/solreffriction are set with the calibration (arm.contact)
        spec.add_pair(name="tip_plate", geomname1="tip", geomname2="plate", condim=3,
                      friction=[mu, mu, mujoco.mjMINMU, mujoco.mjMINMU, mujoco.mjMINMU],
                      margin=0.0, gap=0.0)
        spec.option.impratio = config.impratio
    if wrist:
        spec.body(rm.wrist).add_site(name="wrist", pos=[0.0, 0.0, 0.0])
        spec.add_sensor(name="wrist_force", type=mujoco.mjtSensor.mjSENS_FORCE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname="wrist")
    spec.worldbody.add_light(pos=[0.0, 0.0, 2.5], dir=[0.0, 0.0, -1.0])
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # the OSC reads efc_J rows
    spec.option.tolerance = 1e-12
    spec.option.iterations = 50
    return spec


def build_world(config: ArmConfig, mu: float = 0.0, wrist: bool = False) -> World:
    """Compile both engines' models for ``config`` and plate friction ``mu`` (contact
    parameters: see arm.contact); ``wrist``: with the wrist force sensor (see mj_spec)."""
    rm = robot_model(config)
    config = resolved_config(config)
    m = mj_spec(config, mu, wrist).compile()
    d = mujoco.MjData(m)
    pm = rm.pin_model()
    if pm.nv != m.nv:
        raise RuntimeError(f"dof mismatch: pinocchio {pm.nv}, mujoco {m.nv}")
    for j in range(1, pm.njoints):  # same joint order in both engines
        if pm.names[j] != m.joint(j - 1).name:
            raise RuntimeError(f"joint order differs: {pm.names[j]} vs {m.joint(j - 1).name}")
    if rm.kind == "mjcf":
        check_mass_parity(m, pm, np.array(rm.home) if rm.home else np.zeros(pm.nq), "arm.mjcf")
    rot = plate_rotation(np.asarray(config.plate_normal))
    tau_limit = pm.effortLimit.copy()
    tau_limit[~(tau_limit > 0.0)] = np.inf  # effort 0 or none: no torque limit (source notes)
    home = np.array(rm.home) if rm.home else np.zeros(pm.nq)
    return World(
        robot=config.robot, urdf=rm.text or rm.path, mj_model=m, mj_data=d, pin_model=pm,
        pin_data=pm.createData(), tip_frame=pm.getFrameId(TIP), tip_body=m.body(TIP).id,
        tip_geom=m.geom("tip").id, plate_geom=m.geom("plate").id,
        q_lower=pm.lowerPositionLimit.copy(), q_upper=pm.upperPositionLimit.copy(),
        tau_limit=tau_limit, q_home=home,
        plate_point=np.array([mm_to_m(v) for v in config.plate_point]), plate_rotation=rot,
        tip_radius=mm_to_m(config.tool_offset), mu=float(mu),
        wrist_site=m.site("wrist").id if wrist else -1,
        wrist_body=m.body(rm.wrist).id if wrist else -1,
        shape=surfaces.make_surface(config, PLATE_HALF_SIZE) if config.shaped_contact else None)


def write_mjcf(config: ArmConfig, path: str) -> None:
    """Save the compiled scene as MJCF (mesh paths are absolute: machine-specific)."""
    spec = mj_spec(config)
    spec.compile()
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(spec.to_xml())


if __name__ == "__main__":  # python -m hyforce_mj.arm.model panda models/panda_scene.xml
    import sys

    write_mjcf(ArmConfig(robot=sys.argv[1]), sys.argv[2])
