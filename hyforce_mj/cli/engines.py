"""``hyforce engines``: one scenario on the reduced model, the MuJoCo arm and the Drake arm."""

from __future__ import annotations

import argparse
from typing import Any

from .args import force_option, limit_flags, limit_options, limits_of, names, number, verb
from .output import check_out, print_json
from .progress import add_options, enabled, fraction_bar

NAME = "engines"
SUMMARY = "run scenarios on every engine (reduced, MuJoCo arm, Drake arm); one agreement table"
EXAMPLE = "hyforce engines scenarios/arm_nominal.toml --duration 2 --out results/engines"
LIMITS = ("--max-rows", "--max-steps")
FLAGS = {"run.duration": "--duration", "engines.out": "--out",
         "engines.engines": "--engines"} | limit_flags(*LIMITS)
ENGINE_NAMES = ("reduced", "mujoco", "drake")


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("scenario", nargs="+", help="scenario TOML file(s)")
    p.add_argument("--engines", type=names("engines", ENGINE_NAMES), default=None,
                   help="comma list out of reduced, mujoco, drake (default: every installed one)")
    p.add_argument("--duration", type=number("duration", positive=True), default=None,
                   help="simulated time [s] (default: the scenario's run.duration)")
    p.add_argument("--out", default=None, help="output folder (engines.json, engines.md)")
    force_option(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON (a list)")
    limit_options(p, *LIMITS)
    add_options(p)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..scenario import load
    from ..studies.engines import FILES, check_engines, engines, markdown, write

    check_out(a.out, folder=True, force=a.force, names=FILES)
    which = check_engines(a.engines) if a.engines is not None else None
    scs = [load(s) for s in a.scenario]
    results = []
    for sc in scs:
        with fraction_bar(enabled(a), f"engines {sc.name}") as progress:
            results.append(engines(sc, which, duration=a.duration, limits=limits_of(a),
                                   progress=progress))
    if a.out:
        write(results, a.out, force=a.force)
    if a.json:
        print_json([r.to_dict() for r in results])
    else:
        print("\n".join(markdown(r) for r in results), end="")
    return 0
