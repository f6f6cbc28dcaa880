"""Bring your own robot: write a URDF, point a scenario at it, and compare it with the
reduced model.

The URDF written here is a 6-joint arm of boxes and cylinders (aluminium, 2700 kg/m^3) whose
masses and inertias follow from their dimensions (solid box: ``m (b^2 + c^2)/12``...;
solid cylinder about its axis ``m r^2/2``, across ``m (3 r^2 + h^2)/12``). The scenario is
the shipped ``arm_nominal`` with ``[arm] urdf = "my_arm.urdf"`` (relative to the scenario
file) and ``tool_frame = "tool"`` (the link whose origin is the tip-sphere centre, z the
approach axis); the plate point and the start posture are derived (``hyforce robots``).
Run: ``python examples/your_robot.py [FOLDER]`` (default: a temporary folder); prints
``key = value`` lines.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import tomllib
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (headless arm runs)

import hyforce_mj as hy  # noqa: E402

DENSITY = 2700.0  #: kg/m^3 (aluminium)


def box(a: float, b: float, c: float) -> tuple[float, tuple[float, float, float]]:
    """Mass [kg] and principal inertias [kg m^2] of a solid box a x b x c [m]."""
    m = DENSITY * a * b * c
    return m, (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


def cylinder(r: float, h: float) -> tuple[float, tuple[float, float, float]]:
    """Mass [kg] and principal inertias [kg m^2] of a solid cylinder (axis z)."""
    m = DENSITY * math.pi * r * r * h
    across = m * (3 * r * r + h * h) / 12
    return m, (across, across, m * r * r / 2)


def link(name: str, shape: str, dims: tuple[float, ...], z: float) -> str:
    """A link whose body (box or cylinder, centred at height z [m]) is its inertia."""
    m, (ixx, iyy, izz) = box(*dims) if shape == "box" else cylinder(*dims)
    geo = (f'<box size="{dims[0]} {dims[1]} {dims[2]}"/>' if shape == "box"
           else f'<cylinder radius="{dims[0]}" length="{dims[1]}"/>')
    return (f'  <link name="{name}">\n'
            f'    <inertial><origin xyz="0 0 {z}"/><mass value="{m:.6g}"/>'
            f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'
            f'</inertial>\n'
            f'    <collision><origin xyz="0 0 {z}"/><geometry>{geo}</geometry></collision>\n'
            f'  </link>\n')


def joint(name: str, parent: str, child: str, z: float, axis: str) -> str:
    return (f'  <joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/>'
            f'<limit lower="-6.28" upper="6.28" effort="150" velocity="3"/></joint>\n')


def write_urdf(path: Path) -> None:
    """The 6-joint arm: base, yaw (z), two pitches (y), a spherical wrist (roll z, pitch y,
    roll z); link lengths
    0.1 + 0.35 + 0.3 + 0.08 + 0.08 m, tool 0.05 m beyond the last joint."""
    parts = ['<?xml version="1.0"?>\n<robot name="my_arm">\n',
             link("base", "cylinder", (0.07, 0.1), 0.05),
             link("l1", "cylinder", (0.05, 0.1), 0.05),
             link("l2", "box", (0.06, 0.06, 0.35), 0.175),
             link("l3", "box", (0.05, 0.05, 0.3), 0.15),
             link("l4", "cylinder", (0.035, 0.08), 0.04),
             link("l5", "cylinder", (0.035, 0.08), 0.04),
             link("l6", "cylinder", (0.03, 0.05), 0.025),
             '  <link name="tool"/>\n',
             joint("j1", "base", "l1", 0.1, "0 0 1"),
             joint("j2", "l1", "l2", 0.1, "0 1 0"),
             joint("j3", "l2", "l3", 0.35, "0 1 0"),
             joint("j4", "l3", "l4", 0.3, "0 0 1"),
             joint("j5", "l4", "l5", 0.08, "0 1 0"),
             joint("j6", "l5", "l6", 0.08, "0 0 1"),
             '  <joint name="tool_joint" type="fixed"><parent link="l6"/><child link="tool"/>'
             '<origin xyz="0 0 0.05"/></joint>\n',
             '</robot>\n']
    path.write_text("".join(parts))


def write_scenario(folder: Path) -> Path:
    """arm_nominal with the robot replaced by my_arm.urdf (relative path)."""
    text = (Path(hy.__file__).parent / "scenarios" / "arm_nominal.toml").read_text()
    doc = tomllib.loads(text)
    lines = [ln for ln in text.split("[arm]")[0].splitlines()]
    arm = {k: v for k, v in doc["arm"].items() if k not in ("robot", "plate_position")}
    lines.append("[arm]")
    lines.append('urdf = "my_arm.urdf"')
    lines.append('tool_frame = "tool"')
    lines += [f"{k} = {v!r}" if not isinstance(v, list) else f"{k} = {v}"
              for k, v in arm.items()]
    path = folder / "my_arm.toml"
    path.write_text("\n".join(lines).replace("'", '"') + "\n")
    return path


def main(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_urdf(folder / "my_arm.urdf")
    sc = hy.load(write_scenario(folder))
    res = hy.compare(sc)
    print(f"robot = {sc.arm.robot}")
    print(f"joints = {len(res.arm['peak_torque_ratio'])}")
    print(f"fd_over_ke_mm = {res.fd / res.ke:g}")
    print(f"max_dx_rel = {res.max_dx_rel:.6g}")
    print(f"force_err_rel = {res.force_err_rel:.6g}")
    print(f"switches = {res.switches['arm']} {res.switches['reduced']}")
    print(f"natural_mass_kg = {res.arm['natural_mass_kg']:.6g}")
    print(f"peak_torque_ratio = {max(res.arm['peak_torque_ratio']):.6g}")
    print(f"inner_loop = {res.arm['inner_loop']}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
