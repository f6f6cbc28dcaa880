"""``hyforce figures``: the paper's figures (Figs. 7-9, time series, sweep plot) as PNGs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .args import force_option, verb
from .output import check_out
from .progress import add_options, count_bar, enabled

NAME = "figures"
SUMMARY = "regenerate the paper figures (Figs. 7-9) as PNGs"
EXAMPLE = "hyforce figures --out docs/img --sweep results/table1/table.csv"
FLAGS = {"figures.sweep": "--sweep", "figures.runs": "--runs", "figures.scenario": "--scenario"}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("--out", required=True, help="output folder")
    force_option(p)
    p.add_argument("--scenario", default=None,
                   help="scenario TOML (default: scenarios/paper_nominal.toml)")
    p.add_argument("--sweep", default=None, help="a sweep's table.csv: also draw sweep.png")
    p.add_argument("--runs", nargs="+", default=None,
                   help="saved run folders: draw runs.png (one phase portrait) instead")
    add_options(p)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..io.outfolder import writing
    from ..viz import figures

    check_out(a.out, folder=True, force=a.force, names=("runs.png",) if a.runs else ())
    if a.runs:
        with writing(a.out, "--out", NAME, force=a.force) as tmp:
            figures.from_runs(a.runs, tmp / "runs.png")
        paths = [Path(a.out) / "runs.png"]
    else:
        with count_bar(enabled(a), "figures", "figure") as progress:
            paths = figures.gallery(a.out, a.scenario or figures.NOMINAL, a.sweep, progress,
                                    force=a.force)
    for p in paths:
        print(p)
    return 0
