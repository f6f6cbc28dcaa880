"""What a job will cost, estimated before it starts, and the limits it must stay within.

One :class:`Estimate` per job (a run, a sweep, a Monte Carlo, a film): trajectory rows
(all runs), bytes written to the result folder, MuJoCo physics steps (arm), runs, frames.
:meth:`Estimate.check` refuses a job above a :class:`Limits` with one line naming the
scenario field that drives the number, the estimate and the remedy (``LimitError``, an
``InputError``: exit 2). Defaults (``Limits()``):

==============  ========  =============================================================
limit           default   what it bounds
==============  ========  =============================================================
``max_rows``    5e7       trajectory rows of one run (a study: of its largest run; a study
                          keeps no trajectory, its total is bounded by max_runs and, on
                          the arm, max_steps): ~4-6 GB of trajectory.csv, ~14 h simulated
                          at 1 ms
``max_steps``   1e9       MuJoCo physics steps of the job (~3 h of the compiled arm step)
``max_runs``    1e5       runs of a study (Monte Carlo runs; a sweep's bound on its runs)
``max_frames``  1e5       frames of a film (~55 min of film at 30 fps)
==============  ========  =============================================================

Counts, for a scenario of duration ``D`` [s]:

* exact reduced simulation: ``floor(D/output_dt) + 1`` grid rows (plus two rows per jump
  and up to two per contact change: not counted);
* sampled loop (noise.sample_time > 0, the arm): ``round(D/period) + 1`` rows, ``period`` the
  sensor or control period; the arm adds ``round(D/arm.timestep)`` physics steps;
* a film: ``max(1, round(D*fps))`` frames (``hyforce_mj.viz.video``).

Bytes per row follow trajectory.csv's format (``results.trajectory_csv``: ``repr`` of each
float, full precision): the time column's width is measured on the run's own grid (``repr``
of ``k*output_dt``; 18 characters for the sampled loop's accumulated times), ``j`` and ``q``
one digit, the five state/force columns :data:`VALUE_CHARS` each, 7 commas and a newline;
plus :data:`FIXED_BYTES` for summary.json, jumps.csv and the two PNGs. Measured against
paper_nominal (81.1 B/row, 0.96 MB in all) and arm_nominal (113.9 B/row, 0.72 MB).
The trace also spills 64 B/row to a temporary file past 32768 rows (not counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from ..errors import InputError

#: characters of one full-precision state/force column (measured means 11.4-20.6 over the
#: columns x1, x2, fc, fm, u of paper_nominal and arm_nominal; 15 is within 20 % of both)
VALUE_CHARS = 15
SAMPLED_T_CHARS = 18  #: repr of an accumulated time (17 significant digits and the point)
FIXED_BYTES = 150_000  #: summary.json + jumps.csv + phase.png + timeseries.png (measured ~152 kB)
HEADER_BYTES = len("t,j,x1,x2,fc,fm,q,u\n")
NOTABLE_ROWS = 1e6  #: a run this large (or NOTABLE_STEPS) says its estimate before it starts
NOTABLE_STEPS = 1e7


class LimitError(InputError):
    """A job refused before it starts: its estimate is above a limit (``limit`` names it)."""

    def __init__(self, field: str, message: str, limit: str = "") -> None:
        super().__init__(field, message)
        self.limit = limit

    def __reduce__(self) -> tuple[type, tuple[str, str, str]]:  # type: ignore[override]
        return (type(self), (self.field, self.message, self.limit))


@dataclass(frozen=True, slots=True)
class Limits:
    """Upper bounds of a job (see the module docstring); ``math.inf`` lifts one."""

    max_rows: float = 5e7
    max_steps: float = 1e9
    max_runs: float = 1e5
    max_frames: float = 1e5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0 \
                    or math.isnan(v):
                raise InputError(f"limits.{f.name}", f"must be a number > 0 (inf: no limit), "
                                                     f"got {v!r}")

    def raised(self, **overrides: float | None) -> Limits:
        """These limits with the given ones replaced (``None``: keep)."""
        return replace(self, **{k: v for k, v in overrides.items() if v is not None})


NO_LIMITS = Limits(math.inf, math.inf, math.inf, math.inf)


def limits(base: Limits | None = None, **overrides: float | None) -> Limits:
    """``base`` (default ``Limits()``) with the keyword limits (``max_rows=`` ...) given."""
    return (base or Limits()).raised(**overrides)


@dataclass(frozen=True, slots=True)
class Hint:
    """What drives one estimated number: the field an error names and how to lower it."""

    field: str
    remedy: str


@dataclass(frozen=True, slots=True)
class Estimate:
    """A job's cost: ``rows`` (all runs), ``bytes`` on disk [B] (0: not estimated),
    ``physics_steps`` (MuJoCo, all runs), ``runs``, ``frames``; the hints name the fields.
    ``run_rows``: the rows of the job's largest run (None: ``rows``, a single run), what
    ``max_rows`` bounds. ``upper``: the most the job can cost when that is more (a sweep's
    reruns of uncertified starts, up to 127x the simulated time): said by :meth:`describe`,
    not checked against the limits (it would refuse jobs that take a fraction of it)."""

    rows: float
    bytes: float
    physics_steps: float
    runs: float = 1
    frames: float = 0
    rows_hint: Hint = Hint("run.duration", "raise run.output_dt or shorten run.duration")
    steps_hint: Hint = Hint("run.duration", "shorten run.duration or raise arm.timestep")
    runs_hint: Hint = Hint("runs", "ask for fewer runs")
    frames_hint: Hint = Hint("video.duration", "shorten video.duration or lower video.fps")
    what: str = "run"
    run_rows: float | None = None
    upper: Estimate | None = None

    @property
    def largest_run_rows(self) -> float:
        """Rows of the job's largest run (what ``max_rows`` bounds)."""
        return self.rows if self.run_rows is None else self.run_rows

    def __mul__(self, k: float) -> Estimate:
        """``k`` runs like this one (rows, bytes, steps and runs scale; not the largest run)."""
        return replace(self, rows=self.rows * k, bytes=self.bytes * k,
                       physics_steps=self.physics_steps * k, runs=self.runs * k,
                       run_rows=self.largest_run_rows,
                       upper=None if self.upper is None else self.upper * k)

    def __add__(self, o: Estimate) -> Estimate:
        upper = None
        if self.upper is not None or o.upper is not None:
            upper = self.most + o.most
        return replace(self, rows=self.rows + o.rows, bytes=self.bytes + o.bytes,
                       physics_steps=self.physics_steps + o.physics_steps,
                       runs=self.runs + o.runs, frames=self.frames + o.frames,
                       run_rows=max(self.largest_run_rows, o.largest_run_rows), upper=upper)

    @property
    def most(self) -> Estimate:
        """``upper`` if there is one, else this estimate (without an ``upper``)."""
        return self.upper if self.upper is not None else self

    def describe(self) -> str:
        """One line: ``1 run, 1.0e4 rows (~1.1 MB), 0 physics steps``."""
        parts = [f"{count(self.runs)} run{'s' if self.runs != 1 else ''}"]
        rows = f"{count(self.rows)} rows"
        parts.append(f"{rows} (~{size(self.bytes)})" if self.bytes else rows)
        parts.append(f"{count(self.physics_steps)} physics steps")
        if self.frames:
            parts.append(f"{count(self.frames)} frames")
        if self.upper is not None:
            u = self.upper
            parts[-1] += (f" (with reruns at most {count(u.runs)} runs, {count(u.rows)} rows, "
                          f"{count(u.physics_steps)} physics steps)")
        return ", ".join(parts)

    @property
    def notable(self) -> bool:
        """Large enough to say before it starts (NOTABLE_ROWS, NOTABLE_STEPS)."""
        return self.rows >= NOTABLE_ROWS or self.physics_steps >= NOTABLE_STEPS

    def check(self, lim: Limits | None = None) -> Estimate:
        """Raise :class:`LimitError` if above ``lim`` (default ``Limits()``); else self."""
        lim = lim or Limits()
        if self.runs > lim.max_runs:
            self._refuse(self.runs_hint, f"would make {count(self.runs)} runs", lim.max_runs,
                         "max_runs")
        if self.largest_run_rows > lim.max_rows:
            disk = f" (~{size(self.bytes)})" if self.bytes else ""
            verb = "write" if self.bytes else "compute"
            one = "a run " if self.runs > 1 else ""
            self._refuse(self.rows_hint, f"{one}would {verb} {count(self.largest_run_rows)} "
                                         f"rows{disk}", lim.max_rows, "max_rows")
        if self.physics_steps > lim.max_steps:
            self._refuse(self.steps_hint, f"would take {count(self.physics_steps)} physics "
                                          "steps", lim.max_steps, "max_steps")
        if self.frames > lim.max_frames:
            self._refuse(self.frames_hint, f"would render {count(self.frames)} frames",
                         lim.max_frames, "max_frames")
        return self

    def _refuse(self, hint: Hint, what: str, limit: float, name: str) -> None:
        raise LimitError(hint.field, f"{what}, above limits.{name} = {count(limit)}; "
                                     f"{hint.remedy}, or raise limits.{name}", name)


def count(v: float) -> str:
    """``10001`` -> ``10001``; ``1e12`` -> ``1.0e12`` (large counts in short scientific form)."""
    if v == math.inf:
        return "inf"
    if v < 1e5:
        return f"{v:.0f}"
    m, e = f"{v:.1e}".split("e")
    return f"{m}e{int(e)}"


def size(b: float) -> str:
    """Bytes in decimal units: ``48 TB``, ``1.2 MB``."""
    for unit, k in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= k:
            v = b / k
            return f"{v:.2g} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{b:.0f} B"


def _t_chars(duration: float, dt: float) -> float:
    """Mean width of ``repr(k*dt)`` over the grid ``k = 0 .. floor(duration/dt)`` (sampled)."""
    k_end = math.floor(duration / dt)
    ks = {round(i * k_end / 64) for i in range(65)}
    return sum(len(repr(k * dt)) for k in ks) / len(ks)


def row_bytes(t_chars: float) -> float:
    """Bytes of one trajectory.csv row whose time column is ``t_chars`` wide."""
    return t_chars + 2 + 5 * VALUE_CHARS + 8


def estimate_run(sc: Any, plant: str | None = None, period: float | None = None,
                 sampled: bool | None = None, written: bool = True,
                 output_dt: float | None = None, duration: float | None = None) -> Estimate:
    """The estimate of one run of the ``Scenario`` ``sc`` (as :func:`hyforce_mj.loop.run.run`
    would run it: ``plant``, ``period`` [s]); ``sampled`` forces the sampled loop (an observed
    run); ``written``: trajectory.csv and the figures are written (``hyforce run``);
    ``output_dt`` [s] replaces ``run.output_dt``, ``duration`` [s] ``run.duration``."""
    kind = plant or sc.plant.kind
    duration = float(sc.run.duration if duration is None else duration)
    arm = kind == "arm"
    if sampled is None:
        sampled = arm or bool(period) or sc.noise.sample_time > 0
    if not sampled:
        dt = float(output_dt or sc.run.output_dt)
        rows = math.floor(duration / dt) + 1.0
        t_chars = _t_chars(duration, dt) if rows < 1e15 else 20.0
        hint = Hint("run.duration", "raise run.output_dt or shorten run.duration")
    else:
        if period:
            p, src = float(period), "the period"
        elif sc.noise.sample_time > 0:
            p, src = float(sc.noise.sample_time), "noise.sample_time"
        elif arm:
            p = float(sc.arm.control_period) if sc.arm is not None else 1e-3
            src = "arm.control_period"
        else:
            p, src = float(sc.run.output_dt), "run.output_dt"
        rows = round(duration / p) + 1.0
        t_chars = SAMPLED_T_CHARS
        hint = Hint("run.duration", f"raise {src} or shorten run.duration")
    steps = 0.0
    if arm:
        ts = float(sc.arm.timestep) if sc.arm is not None else 2.5e-4
        steps = float(round(duration / ts))
    nbytes = (HEADER_BYTES + rows * row_bytes(t_chars) + FIXED_BYTES) if written else 0.0
    return Estimate(rows, nbytes, steps, rows_hint=hint)


def estimate_study(total: Estimate, runs_hint: Hint, what: str) -> Estimate:
    """A study's ``total`` (its runs summed; ``Estimate * k`` for ``k`` alike) with the hints
    that name what lowers it; nothing of the runs is written (a study keeps numbers), so
    ``max_rows`` bounds its largest run (the run's own hint) and the total is bounded by
    ``max_runs`` and ``max_steps``."""
    return replace(total, bytes=0.0, runs_hint=runs_hint, what=what,
                   steps_hint=Hint(total.steps_hint.field,
                                   f"{total.steps_hint.remedy}, or {runs_hint.remedy}"))


def sweep_runs_bound(start: float, cap: float, tol: float, rtol: float, checks: int) -> int:
    """Most runs one (ke, law) of a sweep can take (``hyforce_mj.studies.sweep.boundary``): the
    bracket ``-start * 2**k`` up to ``-cap`` (``1 + ceil(log2(cap/start))``), the bisection
    down to ``min(tol, rtol*|x0|)`` (``ceil(log2(max(cap/tol, 1/rtol)))``, a term dropped when
    ``tol = inf`` or ``rtol = 0``) and the ``checks`` monotonicity runs."""
    bracket = 1 + math.ceil(math.log2(cap / start))
    ratio = max(cap / tol if math.isfinite(tol) else 0.0, 1.0 / rtol if rtol > 0 else 0.0)
    return bracket + max(0, math.ceil(math.log2(max(ratio, 1.0)))) + checks


def estimate_frames(frames: float, run_estimate: Estimate, hint: Hint) -> Estimate:
    """A film of ``frames`` frames over the run ``run_estimate`` (nothing but the film is
    written; its size is not estimated)."""
    return replace(run_estimate, bytes=0.0, frames=float(frames), frames_hint=hint, what="video")
