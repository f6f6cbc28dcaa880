"""``hyforce montecarlo``: seeded force-noise runs per (law, sigma), journaled and resumable;
``--ke LO:HI --be LO:HI`` also draw the true surface per run."""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import InputError
from ..studies.lawset import LAW_NAMES, OWN
from .args import (
    announce,
    integer,
    laws_list,
    limit_flags,
    limit_options,
    limits_of,
    numbers,
    study_options,
    value_or_range,
    verb,
)
from .progress import enabled

NAME = "montecarlo"
SUMMARY = "force-noise Monte Carlo per law and sigma"
EXAMPLE = ("hyforce montecarlo scenarios/paper_nominal.toml --sigma 0.01,0.5,1,2 --runs 20 "
           "--out results/mc")
LIMITS = ("--max-rows", "--max-steps", "--max-runs")
FLAGS = {"montecarlo.sigma": "--sigma", "montecarlo.runs": "--runs", "montecarlo.seed": "--seed",
         "montecarlo.laws": "--laws", "montecarlo.out": "--out",
         "montecarlo.workers": "--workers", "montecarlo.scheduler": "--scheduler",
         "montecarlo.plant": "--plant", "montecarlo.ke_range": "--ke",
         "montecarlo.be_range": "--be"} | limit_flags(*LIMITS)
LAWS_DEFAULT = ("hybrid", "threshold")
BOX_FLAGS = ("montecarlo.ke_range", "montecarlo.be_range")  #: not on ``sweep --noise``


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    study_options(p)
    p.add_argument("--sigma", type=numbers("sigma"), required=True,
                   help="comma list of force noise std [N], e.g. 0.01,0.5,1,2")
    p.add_argument("--runs", type=integer("runs", minimum=1), required=True,
                   help="runs per (law, sigma)")
    p.add_argument("--laws", type=laws_list, default=LAWS_DEFAULT,
                   help=f"comma list of laws: {', '.join(LAW_NAMES)}, {OWN} (the scenario's "
                        "own affine law) or .toml law files (their [controller] and initial.q); "
                        f"an affine scenario runs {OWN} unless other laws are given")
    p.add_argument("--seed", type=integer("seed", minimum=0), default=None,
                   help="base seed (default: the scenario's noise.seed)")
    p.add_argument("--ke", type=value_or_range("ke"), default=None,
                   help="draw the true ke [N/mm] uniformly from LO:HI per run (the controller "
                        "keeps its design; default: the scenario's ke)")
    p.add_argument("--be", type=value_or_range("be"), default=None,
                   help="draw the true be [N*s/mm] uniformly from LO:HI per run (default: the "
                        "scenario's be)")
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    box = {k: (v if isinstance(v, tuple) else (v, v)) for k, v in
           (("ke_range", a.ke), ("be_range", a.be)) if v is not None}
    return study(a, a.sigma, a.laws, box)


def study(a: argparse.Namespace, sigma: tuple[float, ...], laws: tuple[str, ...],
          box: dict[str, tuple[float, float]] | None = None) -> int:
    """Run the Monte Carlo of ``a`` (montecarlo's or ``sweep --noise``'s arguments)."""
    from ..scenario import load
    from ..studies.montecarlo import MCParams, montecarlo
    from .args import with_engine

    if a.runs is None:
        raise InputError("--runs", "required with --noise")
    sc = with_engine(load(a.scenario), a.engine, a.plant)
    seed = sc.noise.seed if a.seed is None else a.seed
    box = box or {}
    params = MCParams(sigma=sigma, runs=a.runs, laws=laws, seed=seed, plant=a.plant,
                      sample_time=sc.noise.sample_time if sc.noise.sample_time > 0 else 1e-3,
                      ke_range=box.get("ke_range"), be_range=box.get("be_range"))
    res = montecarlo(sc, params, a.out, a.workers, a.scheduler, enabled(a),
                     limits=limits_of(a), announce=announce, force=a.force)
    print(f"montecarlo: {len(res.rows)} (law, sigma) rows, computed {res.computed}"
          f" runs in {res.elapsed_s:.1f} s; tables in {a.out}/montecarlo.csv, .md, .json")
    for n in res.meta.get("notes", []):
        print(f"montecarlo: note: {n}")
    return 0
