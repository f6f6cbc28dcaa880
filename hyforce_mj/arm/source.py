"""Robot sources: every fixed-base arm of example-robot-data and the user's URDF or MJCF.

One file builds both engines' models (:class:`RobotModel`): a processed URDF text that MuJoCo
and Pinocchio both parse, or an MJCF file MuJoCo compiles (``MjSpec.from_file``) and
Pinocchio parses (``buildModelFromMJCF``). Panda and UR5 keep their hand-set table
(``hyforce_mj.arm.model.ROBOTS``); every other arm is *derived* here:

* **controlled joints**: the joints on the chain from the root to the tool frame, except
  gripper/finger joints (a name containing ``finger``, ``gripper``, ``hand`` or ``thumb``)
  and prismatic ones (torso lifts); every other joint is held at 0 (turned ``fixed``).
  Continuous joints become revolute joints limited to +-2 pi (both engines then see one
  angle per joint). The user's ``arm.joints`` replaces this choice.
* **tool frame**: Panda ``panda_hand_tcp``, UR ``tool0`` + 30 mm; else the SRDF
  ``end_effector`` parent link; else the leaf with the most controlled joints above it; a
  named choice for the robots with several arms or no end effector (:data:`TOOL_CHOICE`).
  The tip-sphere centre is 30 mm beyond the tool frame along the *approach axis*: from the
  last controlled joint's origin to the tool frame's (or, when they coincide, that joint's
  axis, pointing away from the joint before). A user's ``arm.tool_frame``: its origin is the
  tip-sphere centre and its z axis the approach axis (the ``tool0``/TCP convention).
* **home**: the IK posture at the plate point with the tool along -z (normal to the
  default plate), seeded by the SRDF reference posture (UR: the UR5 home; else 0).
* **plate point**: searched in front of the first controlled joint (+x, at least 100 mm
  above the base if any such point is reachable, heights near the shoulder first): the reachable
  point (IK error <= 1e-8 at 0, +-20 mm along the normal and +-30 mm along x and y; the
  posture not singular, smallest singular value of the tip Jacobian >= 0.02, and gravity
  needing at most half of each effort limit) with the largest (distance to the joint limits,
  as a fraction of their range) x (that smallest singular value).
* **limits**: the URDF's position and effort limits; an effort of 0 or none means no torque
  limit (inf, said in the notes).
* **meshes**: visual elements are dropped (collisions are off: meshes are drawn only);
  collision meshes MuJoCo cannot read (.dae) are replaced by the link's equivalent-inertia
  box (said in the notes); a mesh file that does not exist is refused (the path).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.arm.search import search_plate, solve_ik
from hyforce_mj.arm.urdf_tools import MIN_JOINTS, TIP, Refused, _default_controlled, _is_gripper, process_urdf

__all__ = ["TIP", "Refused", "RobotModel", "check_mass_parity", "erd_model", "erd_names",
           "mjcf_model", "process_urdf", "search_plate", "solve_ik", "user_model"]

#: the tool frame of robots with several arms or no SRDF end effector (a choice, not a number)
TOOL_CHOICE: dict[str, str] = {
    "baxter": "right_gripper",  # two arms: the right one (the left arm and the head held at 0)
    "talos_arm": "wrist_left_ft_tool_link",
    "tiago": "arm_tool_link", "tiago_no_hand": "arm_tool_link",
    "tiago_dual": "arm_right_tool_link", "tiago_pro": "arm_right_tool_link",
    "bravo7_gripper": "link7",
}
#: example-robot-data 5.0.0's "ur3" loader is its UR5 loader (ur5_robot.urdf): the UR3 file
URDF_OVERRIDE = {"ur3": "ur3_robot.urdf"}
UR_HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)  #: the UR5 home, the UR family's seed


@dataclass(frozen=True)
class RobotModel:
    """One robot as both engines load it (SI: m, rad)."""

    name: str
    kind: str  #: "urdf" (``text`` is the processed URDF) or "mjcf" (``path`` the file)
    text: str
    path: str
    joints: tuple[str, ...]  #: the controlled joints, in the models' order
    tool_frame: str
    home: tuple[float, ...]  #: start posture / IK seed [rad]
    plate_point_mm: tuple[float, float, float]  #: default plate point [mm]
    wrist: str  #: the body under the wrist force sensor (the tool is its subtree)
    notes: tuple[str, ...] = field(default=())
    tip_placement: tuple[float, ...] = field(default=())  #: mjcf: tip in tool body (7: pos, quat)

    def mj_spec(self) -> mujoco.MjSpec:
        """MuJoCo's spec of the arm with the tip body."""
        if self.kind == "urdf":
            spec = mujoco.MjSpec.from_string(self.text)
            if self.path:  # derived or the user's: thin meshes compile as shells (drawn only)
                for mesh in spec.meshes:
                    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            return spec
        return _mjcf_spec(self.path, self.joints, self.tool_frame, self.tip_placement)

    def pin_model(self) -> pin.Model:
        """Pinocchio's model of the same file, with the tip frame ``TIP``."""
        if self.kind == "urdf":
            return _pin_from_urdf(self.text).copy()  # a copy: callers may change limits
        return _mjcf_pin(self.path, self.joints, self.tool_frame, self.tip_placement)


@lru_cache(maxsize=16)
def _pin_from_urdf(text: str) -> pin.Model:
    """Pinocchio's model of a URDF text, parsed once per process (copied out by pin_model)."""
    return pin.buildModelFromXML(text)


# -- MJCF ---------------------------------------------------------------------------------------
def _mjcf_tool(spec: mujoco.MjSpec, tool: str, key: str) -> tuple[str, np.ndarray, np.ndarray]:
    """(body name, position, quaternion) of the tool frame: a body, or a site on a body."""
    for b in spec.bodies:
        if b.name == tool:
            return tool, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    for s in spec.sites:
        if s.name == tool:
            return s.parent.name, np.array(s.pos), np.array(s.quat) / np.linalg.norm(s.quat)
    names = [b.name for b in spec.bodies if b.name] + [s.name for s in spec.sites if s.name]
    raise Refused(key, f"unknown frame {tool!r} (bodies and sites: {', '.join(names[:12])}"
                       f"{', ...' if len(names) > 12 else ''})")


def _mjcf_spec(path: str, joints: tuple[str, ...], tool: str, tip: tuple[float, ...]
               ) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(path)
    for a in list(spec.actuators):
        spec.delete(a)
    for s in list(spec.sensors):
        spec.delete(s)
    for e in list(spec.equalities):
        spec.delete(e)
    for j in list(spec.joints):
        if j.name not in joints:
            spec.delete(j)
        else:
            for attr in ("damping", "armature", "frictionloss", "stiffness"):
                v = getattr(j, attr)
                setattr(j, attr, np.zeros_like(v) if np.ndim(v) else 0.0)
    for k in list(spec.keys):
        spec.delete(k)
    body, _, _ = _mjcf_tool(spec, tool, "arm.tool_frame")
    tipb = spec.body(body).add_body(name=TIP, pos=list(tip[:3]), quat=list(tip[3:]))
    tipb.explicitinertial = True  # massless: the tip sphere added later weighs nothing
    tipb.mass = 0.0
    tipb.inertia = [0.0, 0.0, 0.0]
    return spec


MASS_PARITY_TOL = 1e-9  #: largest relative difference of M(q) between the engines (MJCF)


def check_mass_parity(m: mujoco.MjModel, pm: pin.Model, q: np.ndarray, key: str) -> None:
    """Refuse (``key``) an MJCF whose two models disagree on M(q) (e.g. a body without an
    ``<inertial>``: MuJoCo takes it from the geoms, Pinocchio does not)."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    mm = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, mm, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, mm)
    mp = pin.crba(pm, pm.createData(), q)
    mp = np.triu(mp) + np.triu(mp, 1).T
    err = float(np.max(np.abs(mm - mp)) / max(float(np.max(np.abs(mp))), 1e-12))
    if not err <= MASS_PARITY_TOL:
        raise Refused(key, f"MuJoCo and Pinocchio disagree on the mass matrix by {err:.1e} "
                           "(relative): give every moving body an explicit <inertial>")


def _mjcf_pin(path: str, joints: tuple[str, ...], tool: str, tip: tuple[float, ...]
              ) -> pin.Model:
    full = pin.buildModelFromMJCF(path)
    lock = [full.getJointId(full.names[i]) for i in range(1, full.njoints)
            if full.names[i] not in joints]
    pm = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    spec = mujoco.MjSpec.from_file(path)
    body, _, _ = _mjcf_tool(spec, tool, "arm.tool_frame")
    fid = pm.getFrameId(body)
    fr = pm.frames[fid]
    place = fr.placement * pin.SE3(pin.Quaternion(*tip[3:]).matrix(), np.array(tip[:3]))
    pm.addFrame(pin.Frame(TIP, fr.parentJoint, fid, place, pin.FrameType.OP_FRAME))
    return pm


def mjcf_model(path: str, tool_frame: str | None, joints: tuple[str, ...] | None,
               home: tuple[float, ...] | None, name: str) -> tuple[RobotModel, Any]:
    """The user's MJCF: checks (floating base, frame, joints), the tip on the tool frame."""
    key = "arm.mjcf"
    spec = mujoco.MjSpec.from_file(path)
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_FREE:
            raise Refused(key, f"floating base: joint {j.name or '(free)'!r} is a free joint "
                               "(a fixed-base arm is needed)")
        if j.type == mujoco.mjtJoint.mjJNT_BALL:
            raise Refused(key, f"joint {j.name!r} is a ball joint (hinge or slide joints only)")
    if tool_frame is None:
        raise Refused("arm.tool_frame", "missing: the frame whose origin is the tool tip")
    body, pos, quat = _mjcf_tool(spec, tool_frame, "arm.tool_frame")
    movable = [j.name for j in spec.joints]
    if joints is None:
        chain: list[str] = []
        b = spec.body(body)
        while b is not None and b.name != "world":
            chain = [j.name for j in b.joints] + chain
            b = b.parent
        controlled = [n for n in movable if n in chain and not _is_gripper(n)]
    else:
        for jn in joints:
            if jn not in movable:
                raise Refused("arm.joints", f"unknown joint {jn!r} (joints: {', '.join(movable)})")
        controlled = [n for n in movable if n in joints]
    if len(controlled) < MIN_JOINTS:
        raise Refused("arm.joints" if joints is not None else key,
                      f"{len(controlled)} controlled joints ({', '.join(controlled)}): the OSC "
                      f"holds 5 directions and drives the normal, it needs >= {MIN_JOINTS}")
    tip = tuple(float(v) for v in pos) + tuple(float(v) for v in quat)
    held = [n for n in movable if n not in controlled]
    notes = [f"held at 0: {', '.join(held)}"] if held else []
    rm = RobotModel(name, "mjcf", "", path, tuple(controlled), tool_frame,
                    tuple(home) if home is not None else (), (0.0, 0.0, 0.0), body,
                    tuple(notes), tip)
    return rm, None


# -- example-robot-data ---------------------------------------------------------------------------
def _loader_class(robot: str) -> Any:
    from example_robot_data import robots_loader

    return robots_loader.ROBOTS[robot]


def erd_names() -> list[str]:
    """Every loader name of the installed example-robot-data."""
    from example_robot_data import robots_loader

    return list(robots_loader.ROBOTS)


def _erd_files(robot: str) -> tuple[Path, Path | None, Path, str | None]:
    """(URDF, SRDF or None, the example-robot-data robots dir, the reference posture name)."""
    from example_robot_data.robots_loader import getModelPath

    cls = _loader_class(robot)
    urdf_rel = os.path.join(cls.path, cls.urdf_subpath, URDF_OVERRIDE.get(robot, cls.urdf_filename))
    model_path = Path(os.path.normpath(getModelPath(urdf_rel)))
    srdf = model_path / cls.path / cls.srdf_subpath / cls.srdf_filename if cls.srdf_filename \
        else None
    if robot in URDF_OVERRIDE:
        srdf = None
    return model_path / urdf_rel, srdf, model_path, cls.ref_posture


def _srdf_tool(srdf: Path | None, links: set[str]) -> str | None:
    if srdf is None or not srdf.is_file():
        return None
    for ee in ET.parse(srdf).getroot().findall("end_effector"):
        if ee.get("parent_link") in links:
            return ee.get("parent_link")
    return None


def _deepest_leaf(root: ET.Element) -> str:
    links = [lk.get("name", "") for lk in root.findall("link")]
    parents = {j.find("parent").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    leaves = [lk for lk in links if lk not in parents]
    return max(leaves, key=lambda lk: len(_default_controlled(root, lk)))


def _reference(urdf_text: str, srdf: Path | None, posture: str | None,
               joints: list[str]) -> np.ndarray | None:
    """The SRDF reference posture of ``joints`` (None without one)."""
    if srdf is None or posture is None or not srdf.is_file():
        return None
    full = pin.buildModelFromXML(urdf_text)
    try:
        pin.loadReferenceConfigurations(full, str(srdf), False)
        q = full.referenceConfigurations[posture]
    except (RuntimeError, KeyError, IndexError):
        return None
    out = []
    for n in joints:
        jid = full.getJointId(n)
        jm = full.joints[jid]
        if jm.nq == 2:
            out.append(math.atan2(q[jm.idx_q + 1], q[jm.idx_q]))
        else:
            out.append(float(q[jm.idx_q]))
    return np.array(out)


@lru_cache(maxsize=64)
def erd_model(robot: str) -> RobotModel:
    """A derived example-robot-data arm (module docstring); :class:`Refused` (key
    ``arm.robot``) for a floating base or fewer than 6 arm joints."""
    key = "arm.robot"
    try:
        cls = _loader_class(robot)
    except KeyError:
        raise Refused(key, f"unknown robot {robot!r}") from None
    if cls.free_flyer:
        raise Refused(key, f"{robot}: floating base (example-robot-data loads it with a "
                           "free-flyer root; a fixed-base arm is needed)")
    urdf, srdf, model_path, posture = _erd_files(robot)
    text = urdf.read_text()
    text = text.replace("package://example-robot-data/robots", str(model_path))
    root = ET.fromstring(text)
    links = {lk.get("name", "") for lk in root.findall("link")}
    ur = robot.startswith("ur")
    tool = "tool0" if ur else TOOL_CHOICE.get(robot) or _srdf_tool(srdf, links) \
        or _deepest_leaf(root)
    controlled = _default_controlled(root, tool)
    if len(controlled) < MIN_JOINTS:
        raise Refused(key, f"{robot}: {len(controlled)} arm joints "
                           f"({', '.join(controlled) or 'none'}); the OSC holds 5 directions and "
                           f"drives the normal, it needs >= {MIN_JOINTS}")
    ptext, controlled, tool, notes, wrist = process_urdf(
        text, key, urdf.parent, (str(model_path.parent), str(model_path)), tool, None, robot,
        tip_on_frame=False)
    if robot in URDF_OVERRIDE:
        notes.insert(0, f"example-robot-data's {robot!r} loader loads the UR5; this is "
                        f"{URDF_OVERRIDE[robot]} of the same package")
    seed = np.array(UR_HOME) if ur else _reference(text, srdf, posture, controlled)
    if seed is None:
        seed = np.zeros(len(controlled))
    pm = pin.buildModelFromXML(ptext)
    seed = np.clip(seed, pm.lowerPositionLimit, pm.upperPositionLimit)
    try:
        point, home = search_plate(pm, seed)
    except ValueError as e:
        raise Refused(key, f"{robot}: {e}") from None
    return RobotModel(robot, "urdf", ptext, str(urdf), tuple(controlled), tool,
                      tuple(float(v) for v in home), point, wrist, tuple(notes))


@lru_cache(maxsize=32)
def user_model(urdf: str | None, mjcf: str | None, package_dirs: tuple[str, ...],
               tool_frame: str | None, joints: tuple[str, ...] | None,
               home: tuple[float, ...] | None, stamp: int = 0) -> RobotModel:
    """The user's robot (``arm.urdf`` or ``arm.mjcf``): checks, the tip on the tool frame's
    origin (z = approach), the default plate point searched from ``home`` (or 0). ``stamp``:
    the file's modification time (a changed file is read again)."""
    key = "arm.urdf" if urdf is not None else "arm.mjcf"
    path = Path(urdf if urdf is not None else mjcf)  # type: ignore[arg-type]
    if not path.is_file():
        raise Refused(key, f"no such file: {path}")
    if urdf is not None:
        ptext, controlled, tool, notes, wrist = process_urdf(
            path.read_text(), key, path.parent, package_dirs, tool_frame, joints, path.stem,
            tip_on_frame=True)
        rm = RobotModel(path.stem, "urdf", ptext, str(path), tuple(controlled), tool, (),
                        (0.0, 0.0, 0.0), wrist, tuple(notes))
    else:
        try:
            rm, _ = mjcf_model(str(path), tool_frame, joints, home, path.stem)
        except ValueError as e:
            raise Refused(key, f"cannot load: {e}") from None
    pm = rm.pin_model()
    if home is not None and len(home) != pm.nq:
        raise Refused("arm.home", f"expected {pm.nq} angles (the controlled joints "
                                  f"{', '.join(rm.joints)}), got {len(home)}")
    seed = np.array(home, dtype=float) if home is not None else np.zeros(pm.nq)
    seed = np.clip(seed, pm.lowerPositionLimit, pm.upperPositionLimit)
    try:
        point, q = search_plate(pm, seed)
    except ValueError as e:
        point, q = (math.nan, math.nan, math.nan), seed
        rm = _replace(rm, notes=rm.notes + (str(e),))
    return _replace(rm, home=tuple(float(v) for v in (seed if home is not None else q)),
                    plate_point_mm=point)


def _replace(rm: RobotModel, **kw: Any) -> RobotModel:
    from dataclasses import replace

    return replace(rm, **kw)
