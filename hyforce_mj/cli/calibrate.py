"""``hyforce calibrate``: press test on the arm, least-squares ke, be of the plate."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Any

from .args import engine_option, json_options, limit_flags, limit_options, limits_of, number, verb
from .output import check_out, emit

NAME = "calibrate"
SUMMARY = "press test: identify the plate's ke, be on the arm"
EXAMPLE = "hyforce calibrate --ke 10 --be 0.3 --robot ur5"
LIMITS = ("--max-rows", "--max-steps")
FLAGS = {"calibrate.robot": "--robot", "arm.timestep": "--timestep", "arm.tool": "--tool",
         "arm.tool_radius": "--tool-radius"} | limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("--ke", type=number("ke", positive=True), required=True,
                   help="target stiffness [N/mm]")
    p.add_argument("--be", type=number("be", positive=True), required=True,
                   help="target damping [N*s/mm]")
    p.add_argument("--robot", default="panda", help="panda | ur5")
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
    config = None
    if a.tool != "sphere" or a.tool_radius is not None:
        from ..scenario.arm import arm_config_from_dict

        table: dict[str, Any] = {"tool": a.tool}
        if a.tool_radius is not None:
            table["tool_radius"] = a.tool_radius
        config = arm_config_from_dict(table)
    if a.engine == "drake":  # the same press test on the Drake arm (needs the extra)
        from ..drake import require
        from ..drake.calibration import calibrate

        require("--engine")
    else:
        from ..arm.calibration import calibrate
    cal = calibrate(a.robot, a.ke, a.be, timestep=a.timestep, config=config,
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
