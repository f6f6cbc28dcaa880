"""``hyforce basin``: no-bounce maps over a grid of approach states, journaled and resumable."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..core.control import LAWS
from ..errors import InputError
from .args import (
    announce,
    integer,
    laws_list,
    limit_flags,
    limit_options,
    limits_of,
    number,
    study_options,
    verb,
)
from .progress import enabled

NAME = "basin"
SUMMARY = "no-bounce map: a grid of starts (x1_0, x2_0) classified per law"
EXAMPLE = ("hyforce basin scenarios/paper_nominal.toml --x1 -40:0:100 --x2 0:100:100 "
           "--out results/basin")
LIMITS = ("--max-rows", "--max-steps", "--max-runs")
FLAGS = {"basin.x1": "--x1", "basin.x2": "--x2", "basin.laws": "--laws", "basin.out": "--out",
         "basin.workers": "--workers", "basin.scheduler": "--dask", "basin.plant": "--plant",
         "basin.duration": "--duration", "basin.block": "--block"} | limit_flags(*LIMITS)


def axis(name: str) -> Any:
    """``--name LO:HI:N``: N cells of equal width over [LO, HI] (starts at their centres)."""

    def conv(text: str) -> tuple[float, float, int]:
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(f"--{name}", f"must be LO:HI:N, got {text!r}")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise InputError(f"--{name}", f"must be LO:HI:N (numbers, N whole), got {text!r}"
                             ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and n >= 1):
            raise InputError(f"--{name}", f"needs finite LO < HI and N >= 1, got {text!r}")
        return (lo, hi, n)

    return conv


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    study_options(p)
    p.add_argument("--dask", dest="scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (same as --scheduler)")
    p.add_argument("--x1", type=axis("x1"), default=(-5.0, 0.0, 200),
                   help="start positions LO:HI:N [mm] (N cells; HI <= 0), e.g. -5:0:200 "
                        "(default: -5:0:200)")
    p.add_argument("--x2", type=axis("x2"), default=(0.0, 20.0, 200),
                   help="start velocities LO:HI:N [mm/s] (> 0: towards the surface), e.g. "
                        "0:20:200 (default: 0:20:200)")
    p.add_argument("--laws", type=laws_list, default=LAWS,
                   help="comma list of laws: hybrid, discontinuous, threshold, impedance, "
                        "guarded, spott, affine (the scenario's own affine law) or .toml law "
                        "files; an affine scenario runs affine unless other laws are given")
    p.add_argument("--duration", type=number("duration", positive=True), default=None,
                   help="run length [s] (default: the scenario's run.duration)")
    p.add_argument("--no-early-stop", action="store_true",
                   help="run every start for the full duration (default: stop once certified)")
    p.add_argument("--block", type=integer("block", minimum=1), default=None,
                   help="starts per task, in row order (default: 200 on the reduced model, "
                        "1 on the arm)")
    p.add_argument("--no-figures", action="store_true", help="no basin_<law>.png")
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..scenario import load
    from ..studies.basin import basin
    from ..studies.basin_start import BasinParams
    from .args import with_engine

    sc = with_engine(load(a.scenario), a.engine, a.plant)
    params = BasinParams(x1=a.x1, x2=a.x2, laws=a.laws, plant=a.plant, duration=a.duration,
                         early_stop=not a.no_early_stop, block=a.block)
    res = basin(sc, params, a.out, a.workers, a.scheduler, enabled(a),
                figures=not a.no_figures, limits=limits_of(a), announce=announce, force=a.force)
    n = params.x1[2] * params.x2[2]
    print(f"basin: {n} starts x {len(res.summary)} laws, computed {res.computed} tasks in "
          f"{res.elapsed_s:.1f} s; {a.out}/basin.csv, .md, .json"
          + ("" if a.no_figures else ", basin_<law>.png"))
    for law, s in res.summary.items():
        line = (f"  {law}: clean {s['counts']['clean']}/{s['cells']} "
                f"({s['clean_fraction']:.3g}), area {s['clean_area']:.4g} mm*mm/s")
        agree = res.meta.get("agreement")
        if agree:
            line += f"; agrees with the reduced model on {agree[law]:.3g} of the starts"
        print(line)
    for note in res.meta.get("notes", []):
        print(f"basin: note: {note}")
    return 0
