"""``hyforce solref``: solref/solimp for a Kelvin-Voigt contact in any MuJoCo model."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Any

from .args import json_options, number, verb
from .output import check_out, emit

NAME = "solref"
SUMMARY = "solref/solimp making a MuJoCo contact f = ke*x + be*xdot, press-tested"
EXAMPLE = "hyforce solref model.xml --geom1 ball --geom2 floor --ke 10 --be 0.3"
FLAGS = {"solref.geom1": "--geom1", "solref.geom2": "--geom2",
         "solref.ke": "--ke", "solref.be": "--be", "solref.timestep": "--timestep"}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("model", help="MJCF (or URDF) file MuJoCo loads")
    p.add_argument("--geom1", required=True, help="the geom that presses (by name)")
    p.add_argument("--geom2", required=True, help="the geom it presses into (by name)")
    p.add_argument("--ke", type=number("ke", positive=True), required=True,
                   help="target stiffness of the whole contact [N/mm]")
    p.add_argument("--be", type=number("be", minimum=0.0), required=True,
                   help="target damping [N*s/mm]")
    p.add_argument("--timestep", type=number("timestep", positive=True), default=None,
                   help="MuJoCo timestep [s] (default: the model's)")
    json_options(p, "result")
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..arm.solref import solref_for

    check_out(a.out, force=a.force)
    r = solref_for(a.model, a.geom1, a.geom2, a.ke, a.be, timestep=a.timestep)
    if not emit(asdict(r), a.out, a.json, NAME, a.force):
        print(f"paste into {a.model} (f = {r.ke:g} N/mm * x + {r.be:g} N*s/mm * xdot):")
        print(r.snippet())
        for line in r.explanation():
            print(f"  {line}")
        print(f"press test on the model, timestep {r.timestep:g} s, {r.samples} samples, "
              f"{r.contact_points} contact point(s):")
        print(f"  ke: identified {r.ke_identified:.6g} N/mm ({100 * r.ke_error:+.4f} %)")
        print(f"  be: identified {r.be_identified:.6g} N*s/mm ({100 * r.be_error:+.4f} %)")
    return 0
