"""``hyforce sweep``: Table I (design columns, no-bounce start boundaries per law), resumable."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..core.control import LAWS
from ..errors import InputError
from . import montecarlo as mc
from .args import (
    announce,
    integer,
    laws_list,
    limit_flags,
    limit_options,
    limits_of,
    number,
    numbers,
    study_options,
    verb,
)
from .progress import enabled

NAME = "sweep"
SUMMARY = "stiffness sweep: Table I (design + no-bounce start boundaries per law)"
EXAMPLE = ("hyforce sweep scenarios/paper_nominal.toml --ke 1,5,10,20,50,100,200,500 "
           "--out results/table1")
LIMITS = ("--max-rows", "--max-steps", "--max-runs")
FLAGS = {"sweep.ke": "--ke", "sweep.laws": "--laws", "sweep.tol": "--tol",
         "sweep.rtol": "--rtol", "sweep.out": "--out", "sweep.workers": "--workers",
         "sweep.scheduler": "--scheduler", "sweep.plant": "--plant"} | {
         k: v for k, v in mc.FLAGS.items() if k not in mc.BOX_FLAGS} | {
         "montecarlo.sigma": "--noise"} | limit_flags(*LIMITS)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    from ..studies.sweep_case import SweepParams

    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    study_options(p)
    p.add_argument("--ke", type=numbers("ke", positive=True), default=None,
                   help="comma list of stiffnesses [N/mm], e.g. 1,5,10,20,50,100,200,500 "
                        "(required unless --noise)")
    p.add_argument("--laws", type=laws_list, default=None,
                   help=f"comma list of laws: {', '.join(LAWS)} (re-designed per ke with design "
                        "= 'auto'), impedance, guarded, spott, affine (the scenario's own affine "
                        "law) or .toml law files (fixed laws: their controller at every ke); "
                        "default all three built-in laws (hybrid,threshold with --noise), or the "
                        "scenario's own law when it is fixed (affine, or design = 'manual')")
    p.add_argument("--noise", type=numbers("noise"), default=None,
                   help="force noise stds [N]: run the Monte Carlo instead (as hyforce "
                        "montecarlo --sigma)")
    p.add_argument("--runs", type=integer("runs", minimum=1), default=None,
                   help="with --noise: runs per (law, sigma)")
    p.add_argument("--seed", type=integer("seed", minimum=0), default=None,
                   help="with --noise: base seed (default: the scenario's noise.seed)")
    p.add_argument("--tol", type=number("tol", minimum=0), default=SweepParams.tol,
                   help="absolute bisection tolerance [mm]; 0: none (then --rtol only)")
    p.add_argument("--rtol", type=number("rtol", minimum=0), default=SweepParams.rtol,
                   help="relative bisection tolerance; 0: none")
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..scenario import load
    from ..studies.sweep import sweep
    from ..studies.sweep_case import LAWS3, SweepParams
    from .args import with_engine

    if a.noise is not None:  # ``hyforce sweep SCENARIO --noise ...`` = ``hyforce montecarlo``
        return mc.study(a, a.noise, a.laws or mc.LAWS_DEFAULT)
    if a.ke is None:
        raise InputError("--ke", "required (or --noise for the Monte Carlo)")
    if a.tol <= 0 and a.rtol <= 0:
        raise InputError("--tol", "--tol or --rtol must be > 0")
    sc = with_engine(load(a.scenario), a.engine, a.plant)
    params = SweepParams(ke=a.ke, laws=a.laws or LAWS3, tol=a.tol if a.tol > 0 else math.inf,
                         rtol=a.rtol, plant=a.plant)
    res = sweep(sc, params, a.out, a.workers, a.scheduler, enabled(a),
                limits=limits_of(a), announce=announce, force=a.force)
    nlaws = len(res.meta["params"]["laws"])
    print(f"sweep: {len(params.ke)} ke x {nlaws} laws, computed {res.computed} "
          f"cases in {res.elapsed_s:.1f} s; tables in {a.out}/table.csv, table.md, table.json")
    for n in res.meta.get("notes", []):
        print(f"sweep: note: {n}")
    if res.monotone_violations:
        print(f"sweep: non-monotone bounce set: {res.monotone_violations}", file=sys.stderr)
    return 0
