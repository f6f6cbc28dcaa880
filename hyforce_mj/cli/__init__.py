"""``hyforce``: the command line. Exit codes: 0 done, 2 bad input, 3 run failed.

One module per verb (``NAME``, ``SUMMARY``, ``EXAMPLE``, ``add_parser``, ``cmd`` and
``FLAGS``: the domain fields its errors may name, e.g. ``sweep.tol``, mapped to the flag the
user typed, ``--tol``); shared converters and options in :mod:`hyforce_mj.cli.args`. Errors
print one line on stderr naming the flag, the field or the cause; ``--debug`` (before or after
the verb) shows the traceback instead. The command sets ``MUJOCO_GL=egl`` (offscreen
rendering) and ``MPLBACKEND=Agg`` unless they are set: the library itself never does.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Sequence
from types import ModuleType

from ..budget import LimitError
from ..errors import HyforceError, InputError, RunError
from . import (
    basin,
    calibrate,
    compare,
    design,
    figures,
    laws,
    montecarlo,
    plot,
    run,
    setup,
    slide,
    sweep,
    video,
)
from .args import Parser, glue_ranges

EXIT_OK, EXIT_INPUT, EXIT_RUN = 0, 2, 3
VERBS: tuple[ModuleType, ...] = (design, run, compare, calibrate, setup, sweep, montecarlo,
                                 basin, slide, video, figures, plot, laws)
DESCRIPTION = "hybrid contact detection and force regulation testbed (units: N, mm, s)"


def build_parser() -> Parser:
    """The whole ``hyforce`` parser (the verb modules import their domain code only when run)."""
    p = Parser(prog="hyforce", description=DESCRIPTION)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="store_true", help="print the version and the verbs")
    sub = p.add_subparsers(dest="verb", metavar="VERB", parser_class=Parser)
    for v in VERBS:
        v.add_parser(sub)
    return p


def overview() -> str:
    """The version and every verb with its one line (bare ``hyforce``, ``--version``)."""
    from ..version import __version__

    width = max(len(v.NAME) for v in VERBS)
    lines = [f"hyforce {__version__}: {DESCRIPTION}",
             "usage: hyforce [--debug] VERB ...   (hyforce VERB --help: options and an example)",
             "", "verbs:"]
    lines += [f"  {v.NAME:<{width}}  {v.SUMMARY}" for v in VERBS]
    return "\n".join(lines)


def _field(e: InputError, verb: str | None) -> str:
    """The error's field as the user typed it: the verb's flag for a domain field it maps."""
    flags: dict[str, str] = next((v.FLAGS for v in VERBS if v.NAME == verb), {})
    return flags.get(e.field, e.field)


def _message(e: InputError, verb: str | None) -> str:
    """The error's message with the domain names the verb maps as the flags the user typed
    (``or raise limits.max_rows`` -> ``or pass --max-rows``; ``montecarlo.runs`` ->
    ``--runs``) in a limit's refusal; an output folder's ``force=True`` (hyforce_mj.outfolder)
    is the flag ``--force`` of every verb that writes."""
    if not isinstance(e, LimitError):
        return e.message.replace("force=True", "--force")
    flags: dict[str, str] = next((v.FLAGS for v in VERBS if v.NAME == verb), {})
    msg = e.message
    for name in sorted(flags, key=len, reverse=True):
        if "." in name:  # whole names only (run.out is not run.output_dt)
            whole = rf"(?<![\w.]){re.escape(name)}(?!\w)"
            msg = re.sub(rf"raise {whole}", f"pass {flags[name]}", msg)
            msg = re.sub(whole, flags[name], msg)
    return msg


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco
    os.environ.setdefault("MPLBACKEND", "Agg")
    debug = "--debug" in argv
    verb = None
    try:
        from ..versions import warn_untested

        warn_untested()
        args = build_parser().parse_args(glue_ranges(argv))
        verb = args.verb
        if args.version or verb is None:
            print(overview())
            # --version asked for it; a bare ``hyforce`` lacks the verb: a usage error
            return EXIT_OK if args.version else EXIT_INPUT
        return int(args.func(args))
    except InputError as e:
        if debug:
            raise
        field = _field(e, verb)
        print(f"hyforce: error: {f'{field}: ' if field else ''}{_message(e, verb)}",
              file=sys.stderr)
        return EXIT_INPUT
    except RunError as e:
        if debug:
            raise
        print(f"hyforce: {e.headline}", file=sys.stderr)
        return EXIT_RUN
    except HyforceError as e:
        if debug:
            raise
        print(f"hyforce: error: {e}", file=sys.stderr)
        return EXIT_RUN
    except OSError as e:  # a file the verb wrote or read: its path and the OS reason
        if debug:
            raise
        where = f"{e.filename}: " if e.filename else ""
        print(f"hyforce: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_RUN
    except Exception as e:  # noqa: BLE001 - never a traceback without --debug
        if debug:
            raise
        print(f"hyforce: internal error: {type(e).__name__}: {e} (rerun with --debug for the "
              "traceback)", file=sys.stderr)
        return EXIT_RUN
    except KeyboardInterrupt:
        print("hyforce: interrupted", file=sys.stderr)
        return 130
