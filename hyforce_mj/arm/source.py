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
from types import SimpleNamespace
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.errors import ScenarioError

TIP = "hyforce_tip"
TIP_OFFSET = 0.03  #: tip centre beyond a derived tool frame along the approach axis [m]
MJ_MESH = (".stl", ".obj", ".msh")  #: mesh files MuJoCo reads
GRIPPER_WORDS = ("finger", "gripper", "hand", "thumb")
CONTINUOUS_LIMIT = 2.0 * math.pi  #: a continuous joint becomes revolute in [-2 pi, 2 pi]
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
MIN_JOINTS = 6  #: the OSC holds 5 directions and drives 1: at least 6 controlled joints
IK_TOL = 1e-8
MIN_SINGULAR = 0.02  #: smallest singular value of the tip Jacobian at a derived home
MAX_GRAVITY_RATIO = 0.5  #: largest |g(q)|/effort limit at a derived home
MIN_PLATE_HEIGHT = 0.1  #: a derived plate point is at least this high above the base [m]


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
            return pin.buildModelFromXML(self.text)
        return _mjcf_pin(self.path, self.joints, self.tool_frame, self.tip_placement)


class Refused(ScenarioError):
    """A robot that cannot run (one line naming the key)."""


# -- URDF processing ----------------------------------------------------------------------------
def _resolve_mesh(fn: str, package_dirs: tuple[str, ...], base: Path, key: str) -> str:
    if fn.startswith("package://"):
        rest = fn[len("package://"):]
        for d in package_dirs:
            cand = Path(d) / rest
            if cand.is_file():
                return str(cand)
        raise Refused(key, f"mesh not found: {fn} (searched arm.package_dirs: "
                           f"{', '.join(package_dirs) or 'none'})")
    path = Path(fn[len("file://"):] if fn.startswith("file://") else fn)
    if not path.is_absolute():
        path = base / path
    if not path.is_file():
        raise Refused(key, f"mesh not found: {path}")
    return str(path)


def _axis(joint: ET.Element) -> np.ndarray:
    ax = joint.find("axis")
    v = np.array([float(s) for s in (ax.get("xyz", "1 0 0") if ax is not None else "1 0 0")
                  .split()])
    return v / np.linalg.norm(v)


def _origin(elem: ET.Element | None) -> pin.SE3:
    o = elem.find("origin") if elem is not None else None
    if o is None:
        return pin.SE3.Identity()
    xyz = np.array([float(s) for s in o.get("xyz", "0 0 0").split()])
    rpy = np.array([float(s) for s in o.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _chain(root: ET.Element, link: str) -> list[ET.Element]:
    """The joints from the root link down to ``link`` (in order)."""
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    out = []
    while link in by_child:
        j = by_child[link]
        out.append(j)
        link = j.find("parent").get("link", "")  # type: ignore[union-attr]
    return out[::-1]


def _is_gripper(name: str) -> bool:
    n = name.lower()
    return any(w in n for w in GRIPPER_WORDS)


def _default_controlled(root: ET.Element, tool: str) -> list[str]:
    """The revolute joints on the chain to ``tool``, without gripper/finger joints (unless
    every one is named so, e.g. a finger robot)."""
    chain = [j.get("name", "") for j in _chain(root, tool)
             if j.get("type") in ("revolute", "continuous")]
    arm = [n for n in chain if not _is_gripper(n)]
    return arm if arm else chain


def _approach(root: ET.Element, tool: str, controlled: list[str]) -> np.ndarray:
    """The approach axis in the tool frame (see the module docstring)."""
    chain = _chain(root, tool)
    pose = pin.SE3.Identity()
    joint_pose: dict[str, pin.SE3] = {}
    for j in chain:
        pose = pose * _origin(j)
        joint_pose[j.get("name", "")] = pose
    last = joint_pose[controlled[-1]]
    rel = last.actInv(pose)  # the tool frame in the last joint's frame
    d = rel.translation
    if np.linalg.norm(d) > 0.01:
        a = d / np.linalg.norm(d)
    else:  # the last joint's axis (in its frame), pointing away from the joint before
        a = _axis(next(j for j in chain if j.get("name") == controlled[-1]))
        if len(controlled) > 1:
            back = last.rotation.T @ (last.translation - joint_pose[controlled[-2]].translation)
            if a @ back < 0:
                a = -a
    return rel.rotation.T @ a  # last-joint axes -> tool axes


def _z_to(a: np.ndarray) -> np.ndarray:
    """A rotation whose z column is the unit vector a (x: the frame's x projected, or y)."""
    z = a / np.linalg.norm(a)
    x = np.array([1.0, 0.0, 0.0]) - z * z[0]
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z * z[1]
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _fix_inertia(link: ET.Element) -> bool:
    """Make a massive link's inertia physical (MuJoCo refuses others): diagonal, each moment
    the largest principal one; True when changed."""
    inert = link.find("inertial")
    if inert is None or inert.find("mass") is None or inert.find("inertia") is None:
        return False
    if float(inert.find("mass").get("value", "0")) <= 0:  # type: ignore[union-attr]
        return False
    i = inert.find("inertia")
    mat = np.array([[float(i.get(a, "0")) for a in row] for row in  # type: ignore[union-attr]
                    (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))])
    ev = np.linalg.eigvalsh(mat)
    if ev[0] > 0 and ev[0] + ev[1] >= ev[2] * (1 + 1e-9):
        return False
    big = max(float(ev[2]), 1e-8)
    for a in ("ixx", "iyy", "izz"):
        i.set(a, repr(big))  # type: ignore[union-attr]
    for a in ("ixy", "ixz", "iyz"):
        i.set(a, "0")  # type: ignore[union-attr]
    return True


def _box_for(link: ET.Element) -> ET.Element | None:
    """A collision box with the link's inertia (equal principal moments), at its centre of
    mass; None without an inertial."""
    inert = link.find("inertial")
    if inert is None or inert.find("mass") is None or inert.find("inertia") is None:
        return None
    m = float(inert.find("mass").get("value", "0"))  # type: ignore[union-attr]
    i = inert.find("inertia")
    mat = np.array([[float(i.get(a, "0")) for a in row] for row in  # type: ignore[union-attr]
                    (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))])
    if m <= 0:
        return None
    ev = np.clip(np.linalg.eigvalsh(mat), 1e-12, None)
    s = 6.0 / m
    sq = [max(s * (ev[1] + ev[2] - ev[0]), 1e-6), max(s * (ev[0] + ev[2] - ev[1]), 1e-6),
          max(s * (ev[0] + ev[1] - ev[2]), 1e-6)]
    half = [0.5 * math.sqrt(v) for v in sq]
    col = ET.Element("collision")
    o = inert.find("origin")
    if o is not None:
        col.append(o)
    geo = ET.SubElement(col, "geometry")
    ET.SubElement(geo, "box", size=" ".join(f"{2 * h:.6g}" for h in half))
    return col


def process_urdf(text: str, key: str, base: Path, package_dirs: tuple[str, ...],
                 tool_frame: str | None, joints: tuple[str, ...] | None, name: str,
                 tip_on_frame: bool) -> tuple[str, list[str], str, list[str], str]:
    """The URDF both engines load: returns (text, controlled joints, tool frame, notes,
    wrist body). ``tip_on_frame``: the tip centre is the tool frame's origin (user), else
    30 mm beyond it along the approach axis (derived)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise Refused(key, f"not a URDF: {e}") from None
    notes: list[str] = []
    links = {lk.get("name", ""): lk for lk in root.findall("link")}
    jnodes = {j.get("name", ""): j for j in root.findall("joint")}
    for j in jnodes.values():
        if j.get("type") in ("floating", "planar"):
            raise Refused(key, f"floating base: joint {j.get('name')!r} is {j.get('type')} "
                               "(a fixed-base arm is needed)")
    if tool_frame is None:
        raise Refused(f"{key.rsplit('.', 1)[0]}.tool_frame", "missing: the frame whose origin "
                      "is the tool tip")
    if tool_frame not in links:
        raise Refused(f"{key.rsplit('.', 1)[0]}.tool_frame",
                      f"unknown frame {tool_frame!r} (links: {', '.join(list(links)[:12])}"
                      f"{', ...' if len(links) > 12 else ''})")
    movable = [n for n, j in jnodes.items() if j.get("type") != "fixed"]
    if joints is None:
        controlled = _default_controlled(root, tool_frame)
    else:
        for jn in joints:
            if jn not in movable:
                raise Refused(f"{key.rsplit('.', 1)[0]}.joints",
                              f"unknown joint {jn!r} (movable joints: {', '.join(movable)})")
        chain = {j.get("name") for j in _chain(root, tool_frame)}
        off = [jn for jn in joints if jn not in chain]
        if off:
            raise Refused(f"{key.rsplit('.', 1)[0]}.joints", f"{', '.join(off)} not on the chain "
                          f"from the root to {tool_frame!r}")
        controlled = [n for n in movable if n in joints]
    if len(controlled) < MIN_JOINTS:
        field_ = f"{key.rsplit('.', 1)[0]}.joints" if joints is not None else key
        raise Refused(field_, f"{len(controlled)} controlled joints ({', '.join(controlled)}): "
                              f"the OSC holds 5 directions and drives the normal, it needs >= "
                              f"{MIN_JOINTS} (fewer than 6: no reduced task is offered)")
    # held joints -> fixed at 0; continuous -> revolute +-2 pi; no dynamics
    held = [n for n in movable if n not in controlled]
    n_cont = 0
    for n, j in jnodes.items():
        for dyn in j.findall("dynamics"):
            j.remove(dyn)
        if n in held:
            j.set("type", "fixed")
            for child in list(j):
                if child.tag in ("limit", "mimic", "safety_controller", "axis"):
                    j.remove(child)
        elif j.get("type") == "continuous":
            n_cont += 1
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = ET.SubElement(j, "limit", effort="0", velocity="0")
            lim.set("lower", repr(-CONTINUOUS_LIMIT))
            lim.set("upper", repr(CONTINUOUS_LIMIT))
        if n in controlled:
            for child in list(j):
                if child.tag == "mimic":
                    j.remove(child)
    if held:
        notes.append(f"held at 0: {', '.join(held)}")
    if n_cont:
        notes.append(f"{n_cont} continuous joint(s) run as revolute in [-2 pi, 2 pi]")
    no_effort = [n for n in controlled if (lim := jnodes[n].find("limit")) is None
                 or float(lim.get("effort", "0")) <= 0.0]
    if no_effort:
        notes.append(f"no effort limit (0 or none) on {', '.join(no_effort)}: no torque limit")
    fixed = [lk.get("name", "") for lk in links.values() if _fix_inertia(lk)]
    if fixed:
        notes.append(f"inertia not physical (a principal moment <= 0 or above the sum of the "
                     f"others) on {', '.join(fixed)}: set to its largest moment about each axis")
    n_box = 0
    for lk in links.values():
        for vis in lk.findall("visual"):
            lk.remove(vis)
        for col in list(lk.findall("collision")):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            fn = mesh.get("filename", "")
            path = _resolve_mesh(fn, package_dirs, base, key)
            if os.path.splitext(path)[1].lower() not in MJ_MESH:
                lk.remove(col)
                box = _box_for(lk)
                if box is not None:
                    lk.append(box)
                n_box += 1
            else:
                mesh.set("filename", path)
    if n_box:
        notes.append(f"{n_box} collision mesh(es) MuJoCo cannot read (.dae) replaced by the "
                     "link's equivalent-inertia box")
    # the tip
    if tip_on_frame:
        xyz, rpy = np.zeros(3), np.zeros(3)
    else:
        a = _approach(root, tool_frame, controlled)
        xyz = TIP_OFFSET * a
        rpy = pin.rpy.matrixToRpy(_z_to(a))
    ET.SubElement(root, "link", name=TIP)
    tj = ET.SubElement(root, "joint", name=f"{TIP}_joint", type="fixed")
    ET.SubElement(tj, "origin", xyz=" ".join(repr(float(v)) for v in xyz),
                  rpy=" ".join(repr(float(v)) for v in rpy))
    ET.SubElement(tj, "parent", link=tool_frame)
    ET.SubElement(tj, "child", link=TIP)
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="false",
                  inertiafromgeom="false", balanceinertia="false", strippath="false")
    wrist = jnodes[controlled[-1]].find("child").get("link", "")  # type: ignore[union-attr]
    return ET.tostring(root, encoding="unicode"), controlled, tool_frame, notes, wrist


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


# -- the default posture and plate point ---------------------------------------------------------
def solve_ik(world: Any, target: pin.SE3, q0: np.ndarray, iters: int = 300,
             tol: float = 1e-11) -> tuple[np.ndarray, float]:
    """Damped least squares on log6(oMtip^-1 target) (local frame), within joint limits.

    Deterministic (start q0, fixed damping 1e-6, posture pull to q0 in the null space).
    Returns q and the final error norm.
    """
    pm, pd, fid = world.pin_model, world.pin_data, world.tip_frame
    q = q0.copy()
    err = np.inf
    for _ in range(iters):
        pin.framesForwardKinematics(pm, pd, q)
        e = pin.log6(pd.oMf[fid].actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
        jjt = jac @ jac.T + 1e-6 * np.eye(6)
        dq = jac.T @ np.linalg.solve(jjt, e)
        if pm.nv > 6 and err > 1e-4:  # posture pull only far from the solution
            null = np.eye(pm.nv) - jac.T @ np.linalg.solve(jjt, jac)
            dq += null @ (0.1 * (q0 - q))
        q = np.clip(q + dq, world.q_lower, world.q_upper)
    return q, err


def _ik(pm: pin.Model, pd: pin.Data, fid: int, target: pin.SE3, q0: np.ndarray,
        iters: int = 400) -> tuple[np.ndarray, float]:
    """Damped least squares to ``target`` (as arm.plant.solve_ik), within the limits; steps
    capped at 0.3 rad."""
    q = q0.copy()
    err = math.inf
    lo, hi = pm.lowerPositionLimit, pm.upperPositionLimit
    for _ in range(iters):
        pin.framesForwardKinematics(pm, pd, q)
        e = pin.log6(pd.oMf[fid].actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < 1e-11:
            break
        jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), e)
        s = float(np.max(np.abs(dq)))
        if s > 0.3:
            dq *= 0.3 / s
        q = np.clip(q + dq, lo, hi)
    return q, err


def _down(pm: pin.Model, pd: pin.Data, fid: int, q: np.ndarray) -> np.ndarray:
    """Tool rotation with z = -world z and x the seed's x projected (as arm.plant.tool_rotation)."""
    pin.framesForwardKinematics(pm, pd, q)
    z = np.array([0.0, 0.0, -1.0])
    x = pd.oMf[fid].rotation[:, 0]
    x = x - z * (x @ z)
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def search_plate(pm: pin.Model, seed: np.ndarray, tip_radius: float = 0.02
                 ) -> tuple[tuple[float, float, float], np.ndarray]:
    """The default plate point [mm] (normal +z) and the home posture there (module docstring).
    Raises ValueError when no candidate is reachable."""
    pd = pm.createData()
    fid = pm.getFrameId(TIP)
    pin.framesForwardKinematics(pm, pd, np.zeros(pm.nq))
    first = pm.joints[1].id
    shoulder = pd.oMi[first].translation.copy()
    reach = sum(float(np.linalg.norm(pd.oMi[i].translation - pd.oMi[pm.parents[i]].translation))
                for i in range(2, pm.njoints)) + float(np.linalg.norm(
                    pd.oMf[fid].translation - pd.oMi[pm.njoints - 1].translation))
    lo, hi = pm.lowerPositionLimit, pm.upperPositionLimit
    span = np.where(np.isfinite(hi - lo), hi - lo, 4 * math.pi)
    effort = np.where(pm.effortLimit > 0, pm.effortLimit, np.inf)
    rot = _down(pm, pd, fid, seed)
    # the plant's IK (arm.plant) from the candidate home must reach the nearby starts
    arm = SimpleNamespace(pin_model=pm, pin_data=pd, tip_frame=fid, q_lower=lo, q_upper=hi)
    rng = np.random.default_rng(0)  # deterministic extra seeds while nothing is reachable
    lo_f, hi_f = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    seeds = [np.clip(seed + rng.uniform(-1.0, 1.0, pm.nq), lo, hi) for _ in range(3)] \
        + [rng.uniform(lo_f, hi_f) for _ in range(3)]
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    heavy = f"holding its weight takes > {MAX_GRAVITY_RATIO:.0%} of an effort limit"
    why: dict[str, int] = {"unreachable": 0, "singular": 0, heavy: 0,
                           "unreachable 20-30 mm around it": 0}
    groups = [[np.round([shoulder[0] + f * reach, y, max(shoulder[2] + g * reach, zmin)], 4)
               for f in (0.45, 0.55, 0.35, 0.65) for g in (-0.1, -0.25, 0.05, 0.15)]
              for zmin in (MIN_PLATE_HEIGHT, -math.inf) for y in (shoulder[1], 0.0)]
    for grp in groups:
        if best is not None:
            break
        for c in grp:
            target = pin.SE3(rot, c + np.array([0, 0, tip_radius]))
            q, err = _ik(pm, pd, fid, target, seed if best is None else best[2])
            tries = seeds if best is None else ()
            for s0 in tries:
                if err <= IK_TOL:
                    break
                q, err = _ik(pm, pd, fid, target, s0)
            if err > IK_TOL:
                why["unreachable"] += 1
                continue
            jac = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
            grav = np.abs(pin.computeGeneralizedGravity(pm, pd, q)) / effort
            sv = float(np.linalg.svd(jac, compute_uv=False)[-1])
            if sv < MIN_SINGULAR:
                why["singular"] += 1
                continue
            # score: distance to the joint limits times distance to a singularity
            margin = float(np.min(np.minimum(q - lo, hi - q) / span)) * sv
            if best is not None and margin <= best[0]:
                continue
            if float(np.max(grav)) > MAX_GRAVITY_RATIO:
                why[heavy] += 1
                continue
            ok = all(solve_ik(arm, pin.SE3(rot, c + np.array(d)), q)[1] <= IK_TOL
                     for d in ((0, 0, tip_radius + 0.02), (0, 0, tip_radius - 0.005),
                               (0.03, 0, tip_radius), (-0.03, 0, tip_radius),
                               (0, 0.03, tip_radius), (0, -0.03, tip_radius)))
            if ok:
                best = (margin, c, q)
            else:
                why["unreachable 20-30 mm around it"] += 1
    if best is None:
        detail = ", ".join(f"{n} {k}" for k, n in why.items() if n)
        raise ValueError(f"no plate point in front of the robot with the tool down "
                         f"({sum(why.values())} candidates: {detail})")
    _, c, q = best
    return (round(1000 * float(c[0]), 1), round(1000 * float(c[1]), 1),
            round(1000 * float(c[2]), 1)), q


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
