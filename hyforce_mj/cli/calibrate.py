"""``hyforce calibrate``: press test on the arm, least-squares ke, be of the plate."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Any

from .args import engine_option, json_options, limit_flags, limit_options, limits_of, number, verb
from .output import check_out, emit

NAME = "calibrate"
SUMMARY = "press test: identify the plate's ke, be on the arm"
EXAMPLE = ("hyforce calibrate --ke 10 --be 0.3 --robot ur5   (your arm: --urdf FILE "
           "--tool-frame LINK, or --scenario FILE)")
LIMITS = ("--max-rows", "--max-steps")
FLAGS = {"calibrate.robot": "--robot", "arm.timestep": "--timestep", "arm.tool": "--tool",
         "arm.tool_radius": "--tool-radius", "arm.robot": "--robot", "arm.urdf": "--urdf",
         "arm.mjcf": "--mjcf", "arm.tool_frame": "--tool-frame", "arm.joints": "--joints",
         "arm.package_dirs": "--package-dir"} | limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("--ke", type=number("ke", positive=True), required=True,
                   help="target stiffness [N/mm]")
    p.add_argument("--be", type=number("be", positive=True), required=True,
                   help="target damping [N*s/mm]")
    p.add_argument("--robot", default=None,
                   help="an example-robot-data arm (default panda; the list: hyforce robots)")
    p.add_argument("--urdf", default=None, help="your robot's URDF (with --tool-frame)")
    p.add_argument("--mjcf", default=None, help="your robot's MJCF (with --tool-frame)")
    p.add_argument("--tool-frame", default=None,
                   help="link (URDF) or body/site (MJCF) whose origin is the tip-sphere centre")
    p.add_argument("--package-dir", action="append", default=None,
                   help="a folder for package:// meshes (repeat for more)")
    p.add_argument("--joints", default=None, help="the controlled joints, comma-separated")
    p.add_argument("--scenario", default=None,
                   help="take the robot (and its [arm] table) from this scenario file")
    p.add_argument("--timestep", type=number("timestep", positive=True), default=None,
                   help="physics timestep [s] (default: the [arm] default, 2.5e-4)")
    p.add_argument("--tool", default="sphere",
                   help="sphere | flat: the flat tool (a disc, several contact points) is "
                        "calibrated as a set (each point ke/k, be/k)")
    p.add_argument("--tool-radius", type=number("tool_radius", positive=True), default=None,
                   help="the flat tool's radius [mm] (default 10)")
    engine_option(p)
    json_options(p, "result")
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    check_out(a.out, force=a.force)
    config = arm_of(a)
    robot = config.robot if config is not None else (a.robot or "panda")
    if a.tool != "sphere" or a.tool_radius is not None:
        from dataclasses import replace

        from ..scenario.arm import arm_config_from_dict

        tool: dict[str, Any] = {"tool": a.tool}
        if a.tool_radius is not None:
            tool["tool_radius"] = a.tool_radius
        config = arm_config_from_dict({"robot": robot, **tool}) if config is None \
            else replace(config, **tool)
    if a.engine == "drake":  # the same press test on the Drake arm (needs the extra)
        from ..drake import require
        from ..drake.calibration import calibrate

        require("--engine")
    else:
        from ..arm.calibration import calibrate
    cal = calibrate(robot, a.ke, a.be, timestep=a.timestep, config=config,
                    limits=limits_of(a))
    if not emit(asdict(cal), a.out, a.json, NAME, a.force):
        on = f"{cal.robot} in Drake" if a.engine == "drake" else cal.robot
        print(f"press test on the {on}, timestep {cal.timestep:g} s, {cal.n_samples} samples"
              + (f", {cal.contact_points} contact points" if cal.contact_points > 1 else ""))
        print(f"  ke: target {cal.ke_target:g} N/mm, identified {cal.ke_identified:.6g} "
              f"({100 * cal.ke_error:+.4f} %)")
        print(f"  be: target {cal.be_target:g} N*s/mm, identified {cal.be_identified:.6g} "
              f"({100 * cal.be_error:+.4f} %)")
        print(f"  residual RMS {cal.residual_rms_n:.3g} N; sqrt(ke/m_true)*dt = {cal.omega_dt:.3g}")
    return 0


def arm_of(a: argparse.Namespace) -> Any:
    """The ``[arm]`` the flags name: a scenario's, the user's URDF/MJCF, or None (--robot)."""
    from pathlib import Path

    from ..errors import InputError
    from ..scenario import load
    from ..scenario.arm import arm_config_from_dict

    user = {k: v for k, v in (("urdf", a.urdf), ("mjcf", a.mjcf)) if v is not None}
    if a.scenario is not None:
        if user or a.robot is not None:
            raise InputError("--scenario", "give the robot either by --scenario or by "
                                           "--robot/--urdf/--mjcf, not both")
        sc = load(a.scenario)
        if sc.arm is None:
            raise InputError("--scenario", f"{a.scenario} has no [arm] (plant.kind = 'arm')")
        return sc.arm
    if not user:
        for flag, v in (("--tool-frame", a.tool_frame), ("--joints", a.joints),
                        ("--package-dir", a.package_dir)):
            if v is not None:
                raise InputError(flag, "only with --urdf or --mjcf")
        return None
    if a.robot is not None:
        raise InputError("--robot", f"give either --robot or --{next(iter(user))}, not both")
    table: dict[str, Any] = {k: str(Path(v).resolve()) for k, v in user.items()}
    if a.tool_frame is not None:
        table["tool_frame"] = a.tool_frame
    if a.package_dir:
        table["package_dirs"] = [str(Path(d).resolve()) for d in a.package_dir]
    if a.joints is not None:
        table["joints"] = [j.strip() for j in a.joints.split(",") if j.strip()]
    return arm_config_from_dict(table)
