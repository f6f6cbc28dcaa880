"""``hyforce video``: an MP4 film of a scenario with the mode / force overlay."""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Any

from ..loop.run import PLANTS
from ..viz.video import PRESET_NAMES, VideoOptions
from .args import (
    announce,
    force_option,
    integer,
    limit_flags,
    limit_options,
    limits_of,
    number,
    scenario_arg,
    verb,
)
from .progress import add_options, enabled

NAME = "video"
SUMMARY = "film a scenario (MP4, H.264, offscreen MuJoCo)"
EXAMPLE = "hyforce video scenarios/arm_nominal.toml --out arm.mp4 --preset pretty"
LIMITS = ("--max-frames", "--max-rows", "--max-steps")
FLAGS = {"plant": "--plant", "video.preset": "--preset", "video.width": "--width", "video.height": "--height",
         "video.fps": "--fps", "video.duration": "--duration", "video.out": "--out"} | \
    limit_flags(*LIMITS)
_D = VideoOptions()


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = verb(sub, NAME, SUMMARY, EXAMPLE)
    scenario_arg(p)
    p.add_argument("--out", required=True, help="output FILE.mp4 (written atomically)")
    force_option(p, "replace an --out FILE.mp4 that hyforce did not write")
    p.add_argument("--plant", choices=PLANTS, default=None,
                   help="override plant.kind (default: the scenario's; arm: a reduced "
                        "scenario filmed on the arm, as run --plant arm runs it)")
    p.add_argument("--preset", default=_D.preset,
                   help=f"{' | '.join(PRESET_NAMES)}: fast has no shadows, reflections or skybox")
    p.add_argument("--width", type=integer("width"), default=_D.width, help="frame width [px]")
    p.add_argument("--height", type=integer("height"), default=_D.height, help="frame height [px]")
    p.add_argument("--fps", type=number("fps"), default=_D.fps, help="frames per simulated second")
    p.add_argument("--duration", type=number("duration"), default=None,
                   help="simulated time to film [s] (default: the scenario's run.duration)")
    add_options(p)
    limit_options(p, *LIMITS)
    p.set_defaults(func=cmd)
    return p


def cmd(a: argparse.Namespace) -> int:
    from ..viz.video import export

    opts = VideoOptions(a.preset, a.width, a.height, a.fps, a.duration)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:  # killed: clean up the temporary file
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    r = export(a.scenario, a.out, opts, progress=enabled(a), limits=limits_of(a),
               announce=announce, plant=a.plant, force=a.force)
    for note in r.notes:
        print(f"hyforce: note: {note}", file=sys.stderr)
    print(f"{r.path}: {r.frames} frames {r.width}x{r.height} at {r.fps:g} fps ({r.duration:g} s, "
          f"{r.plant} plant); render {r.render_fps:.1f} frames/s, total {r.total_s:.1f} s")
    return 0
