"""What every verb shares: argument converters, the help format, the study options.

Converters are argparse ``type=`` callables; a bad value is an ``InputError`` naming the flag
(one line, exit 2), raised before anything runs or is written.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import InputError


def number(name: str, *, positive: bool = False, minimum: float | None = None
           ) -> Callable[[str], float]:
    """``--name``: a finite number (``> 0`` if ``positive``, ``>= minimum`` if given)."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise InputError(f"--{name}", f"must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise InputError(f"--{name}", f"must be finite, got {text!r}")
        if positive and not v > 0:
            raise InputError(f"--{name}", f"must be > 0, got {text!r}")
        if minimum is not None and not v >= minimum:
            raise InputError(f"--{name}", f"must be >= {minimum:g}, got {text!r}")
        return v

    return conv


def integer(name: str, *, minimum: int | None = None) -> Callable[[str], int]:
    """``--name``: a whole number (``>= minimum`` if given)."""

    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise InputError(f"--{name}", f"must be a whole number, got {text!r}") from None
        if minimum is not None and v < minimum:
            raise InputError(f"--{name}", f"must be >= {minimum}, got {v}")
        return v

    return conv


def numbers(name: str, *, positive: bool = False) -> Callable[[str], tuple[float, ...]]:
    """``--name``: a comma list of distinct finite numbers, each ``> 0`` or ``>= 0``."""

    def conv(text: str) -> tuple[float, ...]:
        try:
            vals = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise InputError(f"--{name}", f"must be comma-separated numbers, got {text!r}") from None
        if not vals or not all(math.isfinite(v) and (v > 0 or not positive and v >= 0)
                               for v in vals):
            raise InputError(f"--{name}", f"must be finite numbers {'> 0' if positive else '>= 0'}"
                             f", got {text!r}")
        if len(set(vals)) != len(vals):
            raise InputError(f"--{name}", f"has duplicates: {text!r}")
        return vals

    return conv


def value_or_range(name: str) -> Callable[[str], float | tuple[float, float]]:
    """``--name``: a finite number ``> 0``, or a range ``LO:HI`` with ``0 < LO <= HI``."""

    def conv(text: str) -> float | tuple[float, float]:
        if ":" not in text:
            return number(name, positive=True)(text)
        parts = text.split(":")
        if len(parts) != 2:
            raise InputError(f"--{name}", f"must be a number or a range LO:HI, got {text!r}")
        lo, hi = (number(name, positive=True)(v) for v in parts)
        if not lo <= hi:
            raise InputError(f"--{name}", f"range LO:HI needs LO <= HI, got {text!r}")
        return lo, hi

    return conv


def names(name: str, valid: Sequence[str]) -> Callable[[str], tuple[str, ...]]:
    """``--name``: a comma list of words out of ``valid``."""

    def conv(text: str) -> tuple[str, ...]:
        vals = tuple(v.strip() for v in text.split(",") if v.strip())
        if not vals or any(v not in valid for v in vals):
            raise InputError(f"--{name}", f"must be a comma list of {', '.join(valid)}, "
                                          f"got {text!r}")
        return vals

    return conv


def laws_list(text: str) -> tuple[str, ...]:
    """``--laws``: a comma list of study laws (``lawset.check_laws``: built-in and shipped
    names, ``affine``, ``.toml`` law files)."""
    from ..studies.lawset import check_laws

    return check_laws(tuple(v.strip() for v in text.split(",") if v.strip()), "--laws")


class Parser(argparse.ArgumentParser):
    """argparse that raises InputError (one line, exit 2) instead of printing usage."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError("usage", message)


class Help(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout (the example) and shows every option's default, unless
    its help states the default in words or there is none to show."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        d = action.default
        if (not action.option_strings or "default" in text or d is None or d is False
                or d is argparse.SUPPRESS):
            return text
        shown = ",".join(map(_show, d)) if isinstance(d, tuple | list) else _show(d)
        return f"{text} (default: {shown.replace('%', '%%')})"


def _show(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def verb(sub: Any, name: str, summary: str, example: str) -> argparse.ArgumentParser:
    """A verb's parser: its one-line ``summary``, every default shown, ``example`` below the
    options, and ``--debug`` accepted after the verb too."""
    p = sub.add_parser(name, help=summary, description=summary, formatter_class=Help,
                       epilog=f"example:\n  {example}")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the traceback of an error")
    return p


FORCE_HELP = ("write into an --out folder that holds files hyforce did not write (they are "
              "kept: only hyforce's own files there are ever replaced)")


def force_option(p: argparse.ArgumentParser, help: str = FORCE_HELP) -> None:
    """``--force``: see :mod:`hyforce_mj.io.outfolder` (never replaces a file of someone else)."""
    p.add_argument("--force", action="store_true", help=help)


def study_options(p: argparse.ArgumentParser) -> None:
    """Options of the journaled studies (sweep, montecarlo, basin)."""
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", required=True, help="output folder (journal + tables); rerun the "
                                                "same command to resume an interrupted study")
    force_option(p)
    p.add_argument("--workers", type=integer("workers", minimum=1), default=None,
                   help="processes (default: all cores)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address, or 'local' for a LocalCluster (default: none, "
                        "a local process pool)")
    p.add_argument("--plant", choices=["reduced", "arm"], default=None,
                   help="override plant.kind (default: the scenario's)")
    engine_option(p)
    from .progress import add_options

    add_options(p)


def scenario_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario TOML file")


def json_options(p: argparse.ArgumentParser, what: str) -> None:
    """``--out FILE`` (also write the JSON there) and ``--json`` (print it): ``emit``'s pair."""
    p.add_argument("--out", default=None, help="also write the JSON to this file")
    p.add_argument("--json", action="store_true", help=f"print the {what} as one JSON object")
    force_option(p, "replace an --out FILE that hyforce did not write")


#: the limits a verb may raise: flag -> (Limits field, help); errors name ``limits.<field>``
LIMIT_OPTIONS = {
    "--max-rows": ("max_rows", "trajectory rows (of one run; a study: of its largest run)"),
    "--max-steps": ("max_steps", "MuJoCo physics steps (arm, all runs)"),
    "--max-runs": ("max_runs", "runs (a study)"),
    "--max-frames": ("max_frames", "frames (a film)"),
}


def limit_flags(*flags: str) -> dict[str, str]:
    """A verb's ``FLAGS`` entries for its limit options: ``limits.max_rows`` -> ``--max-rows``."""
    return {f"limits.{LIMIT_OPTIONS[f][0]}": f for f in flags}


def limit_options(p: argparse.ArgumentParser, *flags: str) -> None:
    """``--max-rows`` etc.: raise (or lower) the job's limits (hyforce_mj.sim.budget.Limits)."""
    from ..sim.budget import Limits, count

    d = Limits()
    for flag in flags:
        name, text = LIMIT_OPTIONS[flag]
        p.add_argument(flag, dest=name, type=_limit(flag), default=None, metavar="N",
                       help=f"refuse the job above N {text} (default {count(getattr(d, name))}; "
                            "inf: no limit)")


def _limit(flag: str) -> Callable[[str], float]:
    """A limit: a number > 0, or ``inf`` (no limit)."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise InputError(flag, f"must be a number > 0 or inf, got {text!r}") from None
        if not v > 0:  # (nan too)
            raise InputError(flag, f"must be > 0 (inf: no limit), got {text!r}")
        return v

    return conv


def limits_of(a: argparse.Namespace) -> Any:
    """The ``Limits`` the flags of ``limit_options`` ask for (the defaults otherwise)."""
    from ..sim.budget import limits

    return limits(None, **{name: getattr(a, name, None) for name, _ in LIMIT_OPTIONS.values()})


def announce(est: Any) -> None:
    """Say a job's estimate on stderr, one line, before it starts."""
    import sys

    print(f"hyforce: estimate: {est.describe()}", file=sys.stderr)


_RANGE = re.compile(r"^-[\d.][^:]*(:[^:]*)+$")  #: LO:HI:N with a negative LO, e.g. -5:0:200


def glue_ranges(argv: list[str]) -> list[str]:
    """``--x1 -5:0:200`` as ``--x1=-5:0:200``: argparse would take a value starting with '-'
    that is not a plain number for an option; a colon range never is one."""
    out: list[str] = []
    for tok in argv:
        if out and _RANGE.match(tok) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def engine_option(p: argparse.ArgumentParser) -> None:
    """``--engine``: the arm's physics engine (sets the scenario's ``arm.engine``)."""
    from ..scenario.arm import ENGINES

    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="the arm's physics engine, sets arm.engine (default: the scenario's, "
                        "else mujoco; drake needs the extra: pip install \".[drake]\")")


def with_engine(sc: Any, engine: str | None, plant: str | None = None) -> Any:
    """The scenario with ``arm.engine = engine`` when the run is on the arm (``plant``, else
    the scenario's kind; a reduced run has no engine); pydrake is checked here, before
    anything runs or is written, when the arm's engine is Drake (the error names ``--engine``
    if the flag asked for it, else the scenario's ``arm.engine``)."""
    if (plant or sc.plant.kind) != "arm":
        return sc
    if engine is not None and (sc.arm is None or sc.arm.engine != engine):
        sc = sc.with_values(arm={"engine": engine})
    if sc.arm is not None and sc.arm.engine == "drake":
        from ..drake import require

        require("--engine" if engine == "drake" else "arm.engine")
    return sc
