"""URDF processing for :mod:`hyforce_mj.arm.source`: held joints fixed, continuous joints
revolute, visuals dropped, unreadable meshes replaced, impossible inertias fixed, the tip link
added (see that module's docstring for the rules)."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from hyforce_mj.errors import ScenarioError

TIP = "hyforce_tip"
TIP_OFFSET = 0.03  #: tip centre beyond a derived tool frame along the approach axis [m]
MJ_MESH = (".stl", ".obj", ".msh")  #: mesh files MuJoCo reads
GRIPPER_WORDS = ("finger", "gripper", "hand", "thumb")
CONTINUOUS_LIMIT = 2.0 * math.pi  #: a continuous joint becomes revolute in [-2 pi, 2 pi]
MIN_JOINTS = 6  #: the OSC holds 5 directions and drives 1: at least 6 controlled joints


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
