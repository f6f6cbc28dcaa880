"""``hyforce laws``: every law on the same environment and start; a table and a figure."""

from __future__ import annotations

import argparse
from typing import Any

from .args import force_option, integer, number, scenario_arg, verb
from .output import check_out

NAME = "laws"
SUMMARY = ("compare control laws on one scenario: impact, peak force, overshoot, bounces, "
           "switches, false detections, time into the 5 % band, rms after")
EXAMPLE = ("hyforce laws scenarios/paper_nominal.toml --laws "
           "hybrid,discontinuous,threshold,impedance,guarded,spott --out results/laws")
FLAGS = {"laws.out": "--out", "laws.laws": "--laws", "laws.plant": "--plant", "laws.sigma": "--noise",
         "laws.runs": "--runs", "laws.seed": "--seed"}


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def add_parser(sub: Any) -> argparse.ArgumentParser:
    from ..studies.laws import LAW_NAMES

    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    scenario_arg(p)
    p.add_argument("--laws", type=_names, default=LAW_NAMES,
                   help="comma list of laws: hybrid, discontinuous, threshold (built-in), "
                        "impedance, guarded, spott (shipped affine laws) or .toml files; "
                        "default all six")
    p.add_argument("--plant", choices=["reduced", "arm"], default=None,
                   help="override plant.kind (default: the scenario's)")
    p.add_argument("--noise", type=number("noise", minimum=0.0), default=0.0,
                   help="force noise std [N]; > 0 needs --runs")
    p.add_argument("--runs", type=integer("runs", minimum=1), default=None,
                   help="seeded runs per law with --noise")
    p.add_argument("--seed", type=integer("seed", minimum=0), default=None,
                   help="base seed (default: the scenario's noise.seed)")
    p.add_argument("--out", required=True, help="output folder (laws.csv, .md, .json, .png)")
    force_option(p)
    p.add_argument("--json", action="store_true", help="print laws.json")
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..io.results import dumps
    from ..scenario import load
    from ..studies.laws import FILES, LawsParams, study, write

    if a.noise > 0 and a.runs is None:
        raise InputError("--runs", "required with --noise")
    check_out(a.out, folder=True, force=a.force, names=FILES)  # before any work
    sc = load(a.scenario)
    params = LawsParams(laws=a.laws, plant=a.plant, sigma=a.noise,
                        runs=a.runs if a.runs is not None else 1,
                        seed=sc.noise.seed if a.seed is None else a.seed)
    res = study(sc, params)
    files = write(res, a.out, force=a.force)
    if a.json:
        print(dumps(res.to_dict()))
    else:
        print(res.markdown, end="")
    print("laws: wrote " + ", ".join(str(f) for f in files), file=__import__("sys").stderr)
    return 0
