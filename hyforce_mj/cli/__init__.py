"""``hyforce``: the command line. Exit codes: 0 done, 2 bad input, 3 run failed.

One module per verb (``NAME``, ``SUMMARY``, ``EXAMPLE``, ``add_parser``, ``cmd`` and
``FLAGS``: the domain fields its errors may name, e.g. ``sweep.tol``, mapped to the flag the
user typed, ``--tol``); shared converters and options in :mod:`hyforce_mj.cli.args`. Errors
print one line on stderr naming the flag, the field or the cause; ``--debug`` (before or after
the verb) prints the traceback before that line, with the same exit code. A closed stdout
(``hyforce ... --json | head``) ends the command quietly with :data:`EXIT_PIPE` = 141
(128 + SIGPIPE, what a shell reports for a Unix tool the signal ends, so ``set -o pipefail``
treats it alike; nothing printed, the rest of the output discarded). The command sets
``MUJOCO_GL=egl`` (offscreen rendering) and ``MPLBACKEND=Agg`` unless they are set: the
library itself never does.
"""

from __future__ import annotations

import os
import re
import sys
import traceback
from collections.abc import Sequence
from types import ModuleType

from ..errors import HyforceError, InputError, RunError
from ..sim.budget import LimitError
from . import (
    basin,
    calibrate,
    compare,
    contact_models,
    design,
    engines,
    figures,
    laws,
    montecarlo,
    plot,
    robots,
    run,
    setup,
    slide,
    solref,
    sweep,
    video,
)
from .args import Parser, glue_ranges

EXIT_OK, EXIT_INPUT, EXIT_RUN = 0, 2, 3
EXIT_PIPE = 141  #: stdout closed early (128 + SIGPIPE): quiet, see the module docstring
VERBS: tuple[ModuleType, ...] = (design, run, compare, engines, calibrate, solref, setup, sweep,
                                 montecarlo, basin, slide, video, figures, plot, laws,
                                 contact_models, robots)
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
    ``--runs``) in a limit's refusal; an output folder's ``force=True`` (hyforce_mj.io.outfolder)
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


def _fail(debug: bool, code: int, line: str) -> int:
    """Print the error's one ``line`` on stderr (after the traceback with ``--debug``) and
    return ``code``: the exit code never depends on ``--debug``."""
    if debug:
        traceback.print_exc(file=sys.stderr)
    print(line, file=sys.stderr)
    return code


def _closed_stdout(debug: bool) -> int:
    """stdout's reader went away (``| head``): point stdout at /dev/null so nothing more
    (nor the interpreter's final flush) fails on it, print nothing (the traceback with
    ``--debug``), return :data:`EXIT_PIPE`."""
    if debug:
        try:
            traceback.print_exc(file=sys.stderr)
        except OSError:  # stderr went the same way
            pass
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout has no file descriptor (a test's capture)
        pass
    return EXIT_PIPE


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
            code = EXIT_OK if args.version else EXIT_INPUT
        else:
            code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        return _closed_stdout(debug)
    except InputError as e:
        field = _field(e, verb)
        return _fail(debug, EXIT_INPUT,
                     f"hyforce: error: {f'{field}: ' if field else ''}{_message(e, verb)}")
    except RunError as e:
        return _fail(debug, EXIT_RUN, f"hyforce: {e.headline}")
    except HyforceError as e:
        return _fail(debug, EXIT_RUN, f"hyforce: error: {e}")
    except OSError as e:  # a file the verb wrote or read: its path and the OS reason
        where = f"{e.filename}: " if e.filename else ""
        return _fail(debug, EXIT_RUN, f"hyforce: error: {where}{e.strerror or e}")
    except Exception as e:  # noqa: BLE001 - never a traceback without --debug
        return _fail(debug, EXIT_RUN, f"hyforce: internal error: {type(e).__name__}: {e} "
                                      "(rerun with --debug for the traceback)")
    except KeyboardInterrupt:
        print("hyforce: interrupted", file=sys.stderr)
        return 130
