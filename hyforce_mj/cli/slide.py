"""``hyforce slide``: force regulation while sliding on the arm (speeds x friction), one folder."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from .args import force_option, limit_flags, limit_options, limits_of, numbers, scenario_arg, verb
from .output import check_out

NAME = "slide"
SUMMARY = ("sliding study on the arm: the normal-force band, tangential tracking, false releases "
           "and creep for each speed and friction (plus mu = 0 and the static press)")
EXAMPLE = "hyforce slide scenarios/arm_slide_v20_mu0p5.toml --speeds 20,50 --mu 0.2,0.5 --out results/slide"
LIMITS = ("--max-rows", "--max-steps", "--max-runs")
FLAGS = {"slide.speeds": "--speeds", "slide.mu": "--mu", "slide.out": "--out"} | \
    limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    scenario_arg(p)
    p.add_argument("--speeds", type=numbers("speeds", positive=True), default=(20.0, 50.0),
                   help="sliding speeds [mm/s]")
    p.add_argument("--mu", type=numbers("mu"), default=(0.2, 0.5),
                   help="plate friction coefficients (mu = 0 and the static press always run)")
    p.add_argument("--default-rows", action="store_true",
                   help="also run MuJoCo's default friction rows (friction damping = be, "
                        "impratio 1): the ablation")
    p.add_argument("--out", required=True, help="output folder (slide.json, .csv, .md, figures)")
    force_option(p)
    p.add_argument("--json", action="store_true", help="print the JSON summary")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..io.results import dumps
    from ..scenario import load
    from ..studies.slide import study
    from ..studies.slide_report import FILES, write

    check_out(a.out, folder=True, force=a.force,
              names=FILES + (("default_rows.png",) if a.default_rows else ()))
    t0 = time.monotonic()

    def progress(case: str) -> None:
        print(f"slide: {case} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)

    st = study(load(a.scenario), a.speeds, a.mu, a.default_rows,
               progress=None if a.no_progress else progress, limits=limits_of(a))
    files = write(st, a.out, force=a.force)
    if a.json:
        print(dumps(st.summary()))
    else:
        print(files[2].read_text(), end="")
        print("slide: wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    return 0
