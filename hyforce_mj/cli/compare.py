"""``hyforce compare``: a scenario on the arm and on the reduced model, their agreement."""

from __future__ import annotations

import argparse
from typing import Any

from .args import (
    engine_option,
    json_options,
    limit_flags,
    limit_options,
    limits_of,
    number,
    scenario_arg,
    verb,
    with_engine,
)
from .output import check_out, emit
from .progress import add_options, enabled, fraction_bar

NAME = "compare"
SUMMARY = "run a scenario on the reduced model and the arm; report their agreement along the normal"
EXAMPLE = "hyforce compare scenarios/arm_nominal.toml --duration 3 --json"
LIMITS = ("--max-rows", "--max-steps")
FLAGS = {"run.duration": "--duration"} | limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    scenario_arg(p)
    p.add_argument("--duration", type=number("duration", positive=True), default=None,
                   help="simulated time [s] (default: the scenario's run.duration)")
    engine_option(p)
    json_options(p, "metrics")
    limit_options(p, *LIMITS)
    add_options(p)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..scenario import load
    from ..studies.compare import compare

    check_out(a.out, force=a.force)
    sc = with_engine(load(a.scenario), a.engine, "arm")
    with fraction_bar(enabled(a), f"compare {sc.name}") as progress:
        res = compare(sc, duration=a.duration, progress=progress, limits=limits_of(a))
    if not emit(res.to_dict(), a.out, a.json, NAME, a.force):
        eng = res["arm"].get("engine", "mujoco")
        print(f"{res['scenario']}: reduced vs arm ({eng}) at {res['sample_time']:g} s control "
              "period")
        print(f"  {res['sensor']['text']}")
        print(f"  max |dx1| = {res['max_dx']:.3g} mm = {100 * res['max_dx_rel']:.3g} % of fd/ke")
        print(f"  max |dfc| = {res['force_err']:.3g} N = {100 * res['force_err_rel']:.3g} % of fd "
              f"(outside +-{1e3 * res['event_window']:g} ms of events)")
        for k in ("switches", "bounces", "contacts"):
            print(f"  {k}: reduced {res[k]['reduced']}, arm {res[k]['arm']}")
        d = res["switch_time_diff_max"]
        print(f"  switch time difference max: {'-' if d is None else f'{d * 1e3:.3g} ms'}")
    return 0
