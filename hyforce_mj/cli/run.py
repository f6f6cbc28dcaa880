"""``hyforce run``: one scenario; the run folder (summary.json, trajectory.csv, jumps.csv, PNGs)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import RunError
from ..io.output import prepare_run
from ..loop.run import PLANTS, LoopOptions, run
from ..scenario import load
from ..viz.runfolder import write_run
from .args import (
    announce,
    engine_option,
    force_option,
    limit_flags,
    limit_options,
    limits_of,
    scenario_arg,
    verb,
    with_engine,
)
from .output import print_json
from .progress import add_options, enabled, fraction_bar

NAME = "run"
SUMMARY = "run a scenario; write summary.json, trajectory.csv, jumps.csv, PNGs"
EXAMPLE = "hyforce run scenarios/paper_nominal.toml --out results/paper_nominal"
LIMITS = ("--max-rows", "--max-steps")
FLAGS = {"plant": "--plant", "run.out": "--out"} | limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    scenario_arg(p)
    p.add_argument("--out", default=None, help="output folder (default: results/<scenario name>)")
    force_option(p)
    p.add_argument("--plant", choices=PLANTS, default=None,
                   help="override plant.kind (default: the scenario's)")
    engine_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    limit_options(p, *LIMITS)
    add_options(p)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    sc = with_engine(load(a.scenario), a.engine, a.plant)
    out = Path(a.out) if a.out else Path("results") / sc.name
    lim = limits_of(a)
    est = prepare_run(sc, out, a.plant, lim, force=a.force)  # refused here (exit 2) before anything runs
    if est.notable:
        announce(est)
    with fraction_bar(enabled(a), f"run {sc.name}") as progress:
        res = run(sc, plant=a.plant, loop=LoopOptions(limits=lim, progress=progress))
    for note in res.summary.notes:  # the scenario's and the run's (summary.run_notes)
        print(f"hyforce: note: {note}", file=sys.stderr)
    summary = write_run(res, out, force=a.force)
    if a.json:
        print_json(summary)
    else:
        print_summary(summary, out)
    if res.failed:
        raise RunError(res.solution.message, res.solution.termination)
    return 0


def print_summary(s: dict[str, Any], out: Path) -> None:
    iv = s.get("impact_velocity")
    print(f"{s['scenario']}: {s['plant']} plant, law {s['law']}, termination {s['termination']}")
    print(f"  switches {s['switches']}, contacts {s['contacts']}, bounces {s['bounces']}, "
          f"impact velocity {'-' if iv is None else f'{iv:.6g} mm/s'}")
    print(f"  final x1 = {s['final_position']:.6g} mm, x2 = {s['final_velocity']:.3g} mm/s, "
          f"fc = {s['final_force']:.6g} N")
    if s.get("impact_exceeds_v_max"):
        print(f"  impact {iv:.4g} mm/s exceeds the design's v* = {s['design']['v_max']:.4g} mm/s: "
              "outside the no-bounce guarantee (Sec. V)")
    st = s.get("surface_step")
    if st is not None:
        head = (f"  surface step at t = {st['t']:g} s: ke {st['ke_before']:g} -> {st['ke']:g} N/mm, "
                f"be {st['be_before']:g} -> {st['be']:g} N*s/mm; ")
        print(head + (f"recovered ({st['releases_after']} losses of contact, "
                      f"{st['switches_after']} switches after it)" if st["recovered"]
                      else f"not recovered: {st['reason']}"))
    print(f"  results in {out}/")
