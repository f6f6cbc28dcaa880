"""``hyforce contact-models``: Kelvin-Voigt designs on Hunt-Crossley surfaces (reduced model)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .args import force_option, names, number, numbers, verb
from .output import check_out

NAME = "contact-models"
SUMMARY = ("a Kelvin-Voigt design on Hunt-Crossley surfaces of the same ke across dissipation: "
           "bounces, overshoot, switches, time into the band, Lemma 5.1's conditions")
EXAMPLE = ("hyforce contact-models paper_nominal robust_box --dissipation 0,0.01,0.06,0.5 "
           "--out results/contact_models")
FLAGS = {"contact_models.out": "--out", "contact_models.dissipation": "--dissipation",
         "contact_models.starts": "--starts", "contact_models.hydroelastic": "--hydroelastic",
         "contact_models.hydro_duration": "--hydro-duration"}
STARTS = ("scenario", "v*", "3v*")  # (studies.contact_models.STARTS; the parser stays light)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    p.add_argument("scenario", nargs="+",
                   help="Kelvin-Voigt design scenarios (reduced, design auto or robust)")
    p.add_argument("--dissipation", type=numbers("dissipation"), default=None,
                   help="comma list of Hunt-Crossley dissipations [s/mm] (default "
                        "0,0.01,0.03,0.06,0.1,0.2,0.5,1,2,5)")
    p.add_argument("--starts", type=names("starts", STARTS), default=STARTS,
                   help="comma list of starts: scenario (its [initial]), v* and 3v* (impact at "
                        "the design's v*, at 3 v*); default all three")
    p.add_argument("--hydroelastic", type=numbers("hydroelastic"), default=(),
                   help="also hydroelastic plates of the same static stiffness on the Drake arm "
                        "(needs the [drake] extra; ~80 s a run): a comma list of their "
                        "dissipations [s/mm], e.g. 0,0.06,0.5")
    p.add_argument("--hydro-duration", type=number("hydro-duration", positive=True),
                   default=2.0, help="simulated time of each hydroelastic run [s]")
    p.add_argument("--map", action="store_true",
                   help="also a no-bounce map per contact model for each design (12 x 12 "
                        "starts, x1_0 in [-5, 0] mm, x2_0 in [0, 20] mm/s; Kelvin-Voigt and "
                        "Hunt-Crossley d = 0.01, 0.06, 0.5): contact_models_map.png")
    p.add_argument("--out", default=None,
                   help="output folder (contact_models.csv, .md, .json, .png)")
    force_option(p)
    p.add_argument("--json", action="store_true", help="print contact_models.json")
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..io.results import dumps
    from ..scenario import load
    from ..studies.contact_map import no_bounce_map
    from ..studies.contact_models import FILES, MAP_FILE, ContactModelsParams, study, write

    check_out(a.out, folder=True, force=a.force, names=FILES + (MAP_FILE,))  # before any work
    if a.hydroelastic:
        from ..drake import require

        require("--hydroelastic")
    params = (ContactModelsParams(starts=a.starts, hydroelastic=a.hydroelastic,
                                  hydro_duration=a.hydro_duration) if a.dissipation is None
              else ContactModelsParams(a.dissipation, a.starts, a.hydroelastic, a.hydro_duration))
    scenarios = [load(s) for s in a.scenario]
    res = study(scenarios, params)
    maps = [no_bounce_map(sc) for sc in scenarios] if a.map else []
    if a.out:
        files = write(res, a.out, force=a.force, maps=maps)
        print("contact-models: wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    if a.json:
        print(dumps(res.to_dict() | ({"maps": [m.to_dict() for m in maps]} if maps else {})))
    else:
        print(res.markdown + "".join("\n" + m.markdown() for m in maps), end="")
    return 0
