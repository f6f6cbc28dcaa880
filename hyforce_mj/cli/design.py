"""``hyforce design``: Lemma 5.1 + Sec. V from ke, be, fd (text or ``--json``).

``--ke LO:HI`` and/or ``--be LO:HI`` ask for the robust design over that box
(``robust.robust_design``: one choice of kf, x1d, gamma1, gamma2 for every plant of it)."""

from __future__ import annotations

import argparse
from dataclasses import fields
from typing import Any

from ..core.design import DesignRequest, design
from ..core.robust import CERTIFICATES, describe, robust_design
from .args import number, value_or_range, verb
from .output import print_json

NAME = "design"
SUMMARY = "Lemma 5.1 + Sec. V design from ke, be, fd (or robust over a ke:be box)"
EXAMPLE = "hyforce design --ke 10 --be 0.3 --fd 5 --json   (robust: --ke 5:20 --be 0.2:0.4)"
FLAGS: dict[str, str] = {}  # the design's fields are the flags' names already
_DEFAULT = {f.name: f.default for f in fields(DesignRequest)}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    d = _DEFAULT
    p.add_argument("--ke", type=value_or_range("ke"), required=True,
                   help="stiffness [N/mm], or a range LO:HI for the robust design")
    p.add_argument("--be", type=value_or_range("be"), required=True,
                   help="damping [N*s/mm], or a range LO:HI for the robust design")
    p.add_argument("--fd", type=number("fd"), required=True, help="desired force [N]")
    p.add_argument("--kp", type=number("kp"), default=d["kp"], help="position gain [1/s^2]")
    p.add_argument("--kd", type=number("kd"), default=d["kd"], help="position damping [1/s]")
    p.add_argument("--p1", type=number("p1"), default=d["p1"], help="P_f eigenvalue p1 (> p2)")
    p.add_argument("--p2", type=number("p2"), default=d["p2"], help="P_f eigenvalue p2")
    p.add_argument("--mass", type=number("mass"), default=d["mass"], help="mass [N*s^2/mm]")
    p.add_argument("--kf", type=number("kf"), default=None,
                   help="force gain (default: the middle B/A of its admissible interval, "
                        "where V_F decreases)")
    p.add_argument("--x1d", type=number("x1d"), default=None,
                   help="position set-point [mm] (default: twice the smallest admissible, "
                        "2 x1d_min)")
    p.add_argument("--gamma1", type=number("gamma1"), default=None,
                   help="lower threshold [N] (default: the middle of its admissible range)")
    p.add_argument("--gamma2", type=number("gamma2"), default=None,
                   help="upper threshold [N] (default: the middle of its admissible range)")
    p.add_argument("--certificate", choices=CERTIFICATES, default="per-plant",
                   help="robust design only: each plant's P_f eigenvalue ratio")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd)
    return p


def _box(v: float | tuple[float, float]) -> tuple[float, float]:
    return v if isinstance(v, tuple) else (v, v)


def cmd(a: argparse.Namespace) -> int:
    if isinstance(a.ke, tuple) or isinstance(a.be, tuple):
        rd = robust_design(_box(a.ke), _box(a.be), a.fd, a.kp, a.kd, a.p1, a.p2, a.mass,
                           a.kf, a.x1d, a.gamma1, a.gamma2, a.certificate)
        if a.json:
            print_json(rd.to_dict())
        else:
            print("\n".join(describe(rd)))
        return 0
    d = design(DesignRequest(ke=a.ke, be=a.be, fd=a.fd, kp=a.kp, kd=a.kd, p1=a.p1, p2=a.p2,
                             mass=a.mass, kf=a.kf, x1d=a.x1d, gamma1=a.gamma1,
                             gamma2=a.gamma2))
    if a.json:
        print_json(d.to_dict())
        return 0
    print(f"design for ke = {d.ke:g} N/mm, be = {d.be:g} N*s/mm, fd = {d.fd:g} N, "
          f"kp = {d.kp:g}, kd = {d.kd:g}, mass = {d.mass:g} N*s^2/mm")
    print(f"  P_f           [[{d.P[0][0]:.6g}, {d.P[0][1]:.6g}], [{d.P[1][0]:.6g}, {d.P[1][1]:.6g}]]")
    print(f"  kf            {d.kf:.6g}   admissible ({d.kf_range[0]:.6g}, {d.kf_range[1]:.6g})")
    print(f"  r_max         {d.r_max:.6g}   (V_F = z^T P_f z)")
    print(f"  v* (max impact velocity)  {d.v_max:.6g} mm/s")
    print(f"  gamma1        {d.gamma1:.6g} N   range [{d.gamma1_range[0]:.6g}, {d.gamma1_range[1]:.6g}]")
    print(f"  gamma2        {d.gamma2:.6g} N   range [{d.gamma2_range[0]:.6g}, {d.gamma2_range[1]:.6g}]")
    print(f"  x1d           {d.x1d:.6g} mm   (x1d_min = {d.x1d_min:.6g} mm)")
    print(f"  equilibria    force x1F = {d.x1F:.6g} mm; position-in-contact xP = {d.xP:.6g} mm "
          f"(fP = {d.fP:.6g} N)")
    return 0
