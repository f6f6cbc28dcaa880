"""``hyforce robots``: the example-robot-data arms that run (joints, tool frame, derived plate
point) and those refused (why); ``--table``: one row of measurements per robot."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Any

from .args import json_options, verb
from .output import check_out, emit

NAME = "robots"
SUMMARY = "the arms that run (joints, tool frame, plate point) and those refused, with why"
EXAMPLE = "hyforce robots   (hyforce robots --table ur10 kinova: measure them)"
FLAGS: dict[str, str] = {}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("names", nargs="*", metavar="NAME",
                   help="with --table: the robots to measure (default: every one that runs)")
    p.add_argument("--table", action="store_true",
                   help="measure each robot (natural mass, calibration at ke 10 and 500 N/mm, "
                        "compare on arm_nominal, peak torque ratio, real-time factor; minutes)")
    json_options(p, "list")
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..scenario.arm import REFUSED_ROBOTS, ROBOT_NAMES
    from ..studies.robots import robot_row, robots, table

    check_out(a.out, force=a.force)
    if a.names and not a.table:
        raise InputError("NAME", "robot names are measured with --table")
    if a.table:
        for n in a.names:
            if n in REFUSED_ROBOTS:
                raise InputError("NAME", f"{n}: {REFUSED_ROBOTS[n]}")
            if n not in ROBOT_NAMES:
                raise InputError("NAME", f"unknown robot {n!r}; valid: {', '.join(ROBOT_NAMES)}")
        rows = [robot_row(n) for n in (a.names or ROBOT_NAMES)]
        if not emit({"rows": [r.to_dict() for r in rows]}, a.out, a.json, NAME, a.force):
            print(table(rows))
        return 0
    infos = robots()
    obj = {"runs": [asdict(i) for i in infos if i.runs],
           "refused": [{"name": i.name, "reason": i.reason} for i in infos if not i.runs]}
    if not emit(obj, a.out, a.json, NAME, a.force):
        print("runs:")
        for i in infos:
            if i.runs:
                p = ", ".join(f"{v:g}" for v in i.plate_point_mm or ())
                print(f"  {i.name:<20} {i.joints} joints, tool {i.tool_frame}, plate point "
                      f"[{p}] mm" + (f"; {'; '.join(i.notes)}" if i.notes else ""))
        print("refused:")
        for i in infos:
            if not i.runs:
                print(f"  {i.name:<20} {i.reason}")
    return 0
