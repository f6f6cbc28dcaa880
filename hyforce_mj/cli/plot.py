"""``hyforce plot``: redraw a saved run folder's figures."""

from __future__ import annotations

import argparse
from typing import Any

from .args import verb

NAME = "plot"
SUMMARY = "redraw the figures of a saved result folder"
EXAMPLE = "hyforce plot results/paper_nominal"
FLAGS: dict[str, str] = {}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("result_dir", help="a folder written by hyforce run")
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..viz.runfolder import plot_run

    for p in plot_run(a.result_dir):
        print(p)
    return 0
