"""Force-noise Monte Carlo (paper Fig. 9): N seeded runs per (law, sigma).

Each run is the scenario with ``noise.force_std = sigma`` [N] on the measured force, sampled
every ``noise.sample_time`` s (1 ms if the scenario's is 0), seed
``SeedSequence(base, spawn_key=(sigma index, run index))`` (the same seed for every law:
common random numbers). Per run (units N, mm, s):

* ``switches``: controller jumps; ``bounced``: >= 1 bounce (trajectory.BOUNCE_DEFINITION);
* ``false_detections``: switches q 0 -> 1 taken while the true x1 < 0 (free flight); an
  affine law: jumps out of its start mode while x1 < 0 (``lawset.detection``);

Laws (``hyforce_mj.studies.lawset``): the built-in ones (the scenario's gains), the shipped affine
laws impedance, guarded, spott, law files (``*.toml``: their controller and start mode replace
the scenario's; their other sections are not used, listed in the notes where they differ)
and ``"affine"``, the scenario's own affine law (the default on an affine scenario).
* ``rms_error``: RMS over time of the *true* fc - fd over the last half of the run (t >= T/2;
  ``trajectory.time_rms``: a jump's two rows at one instant count once);
* final x1, x2, fc, q; "in force mode" (``final_q1_rate``): the fraction of runs ending in
  the law's force mode (``lawset.force_mode``: q = 1 of a built-in law; an affine law's mode
  named "force", else its force-loop mode; empty if it has neither).

With ``ke_range`` / ``be_range`` (``--ke 5:20 --be 0.2:0.4``) each run also draws the true
surface uniformly from that box (:func:`surface`; the same surface for every law at a run
index); the controller keeps its design (``design = "auto"``: designed for the scenario's
own ``[environment]``, i.e. a model mismatch; ``"robust"``: its box). Records gain ``ke, be``
and ``montecarlo.json`` a ``surfaces`` list (one entry per run).

Per (law, sigma) the table gives bounce rate, switch mean/max, false detections (mean, rate of
runs with any), RMS error mean/max, final-state mean/std. Journaled and resumable like the sweep
(with an output folder; in memory without one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.control import LAWS
from ..core.robust import check_range
from ..errors import InputError
from ..io.table import Table
from ..loop.run import PLANTS, LoopOptions, run
from ..scenario import Scenario, as_scenario
from ..sim import trajectory
from ..sim.budget import NO_LIMITS, Estimate, Hint, Limits, estimate_run, estimate_study
from ..sim.budget import limits as make_limits
from ..sim.sensing import describe_pipeline
from ..sim.trajectory import BOUNCE_DEFINITION, COLUMNS, Solution, time_rms
from .executor import StudyResult, fingerprint, run_study
from .lawset import (
    check_laws,
    detection,
    files_hash,
    force_mode,
    label,
    law_scenario,
    notes,
    own_default,
)

AGG_COLUMNS = ("law", "sigma", "runs", "bounce_rate", "switches_mean", "switches_max",
               "false_detections_mean", "false_detection_rate", "rms_error_mean",
               "rms_error_max", "final_x1_mean", "final_x1_std", "final_fc_mean",
               "final_fc_std", "final_q1_rate", "failed")


#: the laws of a Monte Carlo by default (on an affine scenario: its own, ``lawset.OWN``)
DEFAULT_LAWS: tuple[str, ...] = ("hybrid", "threshold")


@dataclass(frozen=True)
class MCParams:
    """Result-affecting parameters (journaled)."""

    sigma: tuple[float, ...]  #: force noise std [N]
    runs: int
    laws: tuple[str, ...] = DEFAULT_LAWS
    seed: int = 0  #: base seed
    sample_time: float = 1e-3  #: sensor period [s]
    plant: str | None = None
    ke_range: tuple[float, float] | None = None  #: draw the true ke [N/mm] uniformly from it
    be_range: tuple[float, float] | None = None  #: draw the true be [N*s/mm] uniformly from it

    @property
    def box(self) -> bool:
        """Whether the true surface is drawn per run."""
        return self.ke_range is not None or self.be_range is not None

    def journal(self) -> dict[str, Any]:
        """The journaled parameters (the surface box only when drawn, so journals of runs
        without one stay valid)."""
        d = asdict(self)
        for k in ("ke_range", "be_range"):
            if d[k] is None:
                d.pop(k)
        return d

    def __post_init__(self) -> None:
        """Refuse bad values naming the field (``montecarlo.sigma``, ``montecarlo.runs``, ...)."""
        sig = tuple(self.sigma)
        if not sig or not all(isinstance(v, int | float) and not isinstance(v, bool)
                              and math.isfinite(v) and v >= 0 for v in sig):
            raise InputError("montecarlo.sigma", f"must be finite force noise stds >= 0 [N], "
                                                 f"got {sig!r}")
        if len(set(sig)) != len(sig):
            raise InputError("montecarlo.sigma", f"has duplicates: {sig!r}")
        for name in ("runs", "seed"):
            v = getattr(self, name)
            lo = 1 if name == "runs" else 0
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise InputError(f"montecarlo.{name}", f"must be a whole number >= {lo}, got {v!r}")
        laws = check_laws(self.laws, "montecarlo.laws")
        if not (isinstance(self.sample_time, int | float) and self.sample_time > 0
                and math.isfinite(self.sample_time)):
            raise InputError("montecarlo.sample_time", f"must be > 0 [s], got {self.sample_time!r}")
        if self.plant is not None and self.plant not in PLANTS:
            raise InputError("montecarlo.plant", f"must be one of {', '.join(PLANTS)}, "
                                                 f"got {self.plant!r}")
        object.__setattr__(self, "sigma", tuple(float(v) for v in sig))
        object.__setattr__(self, "laws", laws)
        for name in ("ke_range", "be_range"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_range(f"montecarlo.{name}", v, InputError))


@dataclass(frozen=True)
class MCTask:
    #: the law's scenario (``lawset.law_scenario``, made once per law): each run is a typed
    #: variant of it (its seed, its sigma, a drawn surface), designed once for the study
    scenario: Scenario
    law: str
    sigma_index: int
    run_index: int
    params: MCParams

    @property
    def sigma(self) -> float:
        return self.params.sigma[self.sigma_index]

    @property
    def key(self) -> str:
        return run_key(self.law, self.sigma, self.run_index)


def run_key(law: str, sigma: float, run_index: int) -> str:
    """A run's journal key."""
    return f"law={law}|sigma={sigma!r}|run={run_index}"


def run_seed(base: int, sigma_index: int, run_index: int) -> int:
    """Deterministic 63-bit seed of one run."""
    ss = np.random.SeedSequence(entropy=base, spawn_key=(sigma_index, run_index))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def surface(params: MCParams, sc: Scenario, sigma_index: int, run_index: int
            ) -> tuple[float, float]:
    """The true (ke, be) of one run: uniform in ``ke_range x be_range`` (a range not given:
    the scenario's value), from ``Generator(PCG64(SeedSequence(seed, spawn_key=(sigma
    index, run index, 1))))``, two draws (ke, then be): the same surface for every law."""
    ke, be = sc.environment.ke, sc.environment.be
    ss = np.random.SeedSequence(entropy=params.seed, spawn_key=(sigma_index, run_index, 1))
    w = np.random.Generator(np.random.PCG64(ss)).random(2)
    if params.ke_range is not None:
        ke = params.ke_range[0] + float(w[0]) * (params.ke_range[1] - params.ke_range[0])
    if params.be_range is not None:
        be = params.be_range[0] + float(w[1]) * (params.be_range[1] - params.be_range[0])
    return ke, be


def task_scenario(t: MCTask) -> Scenario:
    """The run's scenario: the law's, with the run's noise (sigma, period, seed) and, with
    a box, its drawn true surface (a typed variant: the design is the law's, untouched)."""
    sc = t.scenario
    changes: dict[str, dict[str, Any]] = {"noise": {
        "force_std": float(t.sigma), "sample_time": t.params.sample_time,
        "seed": run_seed(t.params.seed, t.sigma_index, t.run_index)}}
    if t.params.box:
        # the truth is drawn; the controller keeps its design: with design = "auto" its
        # belief stays the scenario's surface (the resolved design_ke, design_be)
        ke, be = surface(t.params, sc, t.sigma_index, t.run_index)
        changes["environment"] = {"ke": ke, "be": be}
        if sc.controller.design == "auto":
            changes["controller"] = {"design_ke": sc.controller.design_ke,
                                     "design_be": sc.controller.design_be}
    return sc.replace(**changes)


def false_detections(sol: Solution, leaves: int = 0, enters: int | None = 1) -> int:
    """Switches q 0 -> 1 (``leaves`` -> ``enters``; None: any other mode) taken while the
    true x1 < 0 (free flight)."""
    data = sol.data
    return trajectory.false_detections(sol.jumps, data[:, COLUMNS.index("t")],
                                       data[:, COLUMNS.index("x1")], leaves, enters)


def one_run(t: MCTask) -> dict[str, Any]:
    """Metrics of one noisy run (see module docstring)."""
    sc = task_scenario(t)
    res = run(sc, plant=t.params.plant, loop=LoopOptions(limits=NO_LIMITS))  # the study's total was checked
    m, sol = res.metrics, res.solution
    data = sol.data
    tcol = data[:, COLUMNS.index("t")]
    false = false_detections(sol, *detection(sc))
    late = tcol >= 0.5 * tcol[-1]
    err = data[late, COLUMNS.index("fc")] - float(sc.controller.fd)  # type: ignore[arg-type]
    return {"law": t.law, "sigma": t.sigma, "run": t.run_index, "seed": sc.noise.seed,
            "switches": m.switches, "bounces": m.bounces, "false_detections": false,
            "rms_error": time_rms(tcol[late], err), "final_x1": m.final_position,
            "final_x2": m.final_velocity, "final_fc": m.final_force,
            "final_q": m.final_mode, "force_mode": force_mode(sc),
            "termination": m.termination} | (
                {"ke": sc.environment.ke, "be": sc.environment.be} if t.params.box else {})


def aggregate(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Statistics of the runs of one (law, sigma), in run order (deterministic)."""
    recs = sorted(recs, key=lambda r: r["run"])

    def arr(k: str) -> np.ndarray:
        return np.array([float(r[k]) for r in recs])

    sw, fd = arr("switches"), arr("false_detections")
    fm = recs[0].get("force_mode", 1)  # journals before affine laws: built-in laws, q = 1
    return {"law": recs[0]["law"], "sigma": recs[0]["sigma"], "runs": len(recs),
            "bounce_rate": float(np.mean(arr("bounces") > 0)),
            "switches_mean": float(np.mean(sw)), "switches_max": int(np.max(sw)),
            "false_detections_mean": float(np.mean(fd)),
            "false_detection_rate": float(np.mean(fd > 0)),
            "rms_error_mean": float(np.mean(arr("rms_error"))),
            "rms_error_max": float(np.max(arr("rms_error"))),
            "final_x1_mean": float(np.mean(arr("final_x1"))),
            "final_x1_std": float(np.std(arr("final_x1"))),
            "final_fc_mean": float(np.mean(arr("final_fc"))),
            "final_fc_std": float(np.std(arr("final_fc"))),
            "final_q1_rate": None if fm is None else float(np.mean([r["final_q"] == fm
                                                                    for r in recs])),
            "failed": sum(r["termination"] != "time" for r in recs)}


def tables(params: MCParams, records: dict[str, Any], sensor: dict[str, Any] | None = None,
           notes: list[str] | None = None) -> tuple[Table, str, dict[str, Any]]:
    """(montecarlo.csv as a Table, montecarlo.md, montecarlo.json); deterministic.
    ``sensor``: what shaped the measurement (``sensing.describe_pipeline``): montecarlo.json's
    ``sensor`` and a line of montecarlo.md; ``notes``: what the study did not use (law files'
    other sections), in .md and .json."""
    rows = []
    for law in params.laws:
        for si in range(len(params.sigma)):
            keys = [run_key(law, params.sigma[si], i) for i in range(params.runs)]
            rows.append(aggregate([records[k] for k in keys]) | {"law": label(law)})
    md = ["| law | sigma [N] | runs | bounce rate | switches mean | max | false det. mean | "
          "rms(fc-fd) [N] | final x1 [mm] | final fc [N] | in force mode |", "|---" * 11 + "|"]
    for r in rows:
        md.append(f"| {r['law']} | {r['sigma']:g} | {r['runs']} | {r['bounce_rate']:.3g} | "
                  f"{r['switches_mean']:.4g} | {r['switches_max']} | "
                  f"{r['false_detections_mean']:.3g} | {r['rms_error_mean']:.4g} | "
                  f"{r['final_x1_mean']:.4g} ± {r['final_x1_std']:.2g} | "
                  f"{r['final_fc_mean']:.4g} ± {r['final_fc_std']:.2g} | "
                  f"{'-' if r['final_q1_rate'] is None else format(r['final_q1_rate'], '.3g')} |")
    meta = {"params": asdict(params), "bounce_definition": BOUNCE_DEFINITION,
            "definitions": __doc__, "rows": rows}
    if params.box:  # per run: the drawn surface and what happened on it (figures, bins)
        meta["surfaces"] = [{k: records[run_key(law, params.sigma[si], i)][k]
                             for k in ("law", "sigma", "run", "ke", "be", "switches",
                                       "bounces", "false_detections", "termination")}
                            for law in params.laws for si in range(len(params.sigma))
                            for i in range(params.runs)]
    builtin = all(law in LAWS for law in params.laws)
    md += ["", f"Bounce: {BOUNCE_DEFINITION}. False detection: a switch q 0 -> 1 "
           + ("" if builtin else "(an affine law: a jump out of its start mode) ")
           + "while the true x1 < 0. rms(fc - fd): true force over the last half of each run."
           + ("" if builtin else " In force mode: runs ending in the law's force mode (an "
              "affine law: its mode named 'force', else its force-loop mode; '-': none).")]
    if sensor is not None:
        meta["sensor"] = sensor
        md += ["", sensor["text"] + "."]
    if notes:
        meta["notes"] = list(notes)
        md += ["", *(f"Note: {n}." for n in notes)]
    return Table.from_records(AGG_COLUMNS, rows), "\n".join(md) + "\n", meta


@dataclass(frozen=True)
class MonteCarloResult(StudyResult):
    """A finished Monte Carlo: ``table`` (montecarlo.csv, one row per (law, sigma)),
    ``markdown`` (montecarlo.md), ``meta`` (montecarlo.json), ``computed`` runs."""

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The table's rows as dicts (AGG_COLUMNS)."""
        return list(self.meta["rows"])


def estimate(scenario: Scenario, params: MCParams) -> Estimate:
    """The Monte Carlo's cost before it starts: ``len(laws)*len(sigma)*runs`` runs of the
    sampled loop at ``params.sample_time`` (rows) and, on the arm, its physics steps."""
    n = len(params.laws) * len(params.sigma) * params.runs
    first = law_scenario(scenario, params.laws[0], "montecarlo.laws")
    one = estimate_run(task_scenario(MCTask(first, params.laws[0], 0, 0, params)), params.plant,
                       written=False)
    hint = Hint("montecarlo.runs", "lower montecarlo.runs or give fewer montecarlo.sigma or "
                                   "montecarlo.laws")
    return estimate_study(one * n, hint, "montecarlo")


def montecarlo(scenario: Scenario | str | Path, params: MCParams,
               out: str | Path | None = None, workers: int | None = None,
               scheduler: str | None = None, progress: bool = False, *,
               limits: Limits | None = None, max_rows: float | None = None,
               max_steps: float | None = None, max_runs: float | None = None,
               announce: Callable[[Estimate], None] | None = None,
               force: bool = False) -> MonteCarloResult:
    """Run the Monte Carlo of ``params`` on ``scenario``.

    With ``out``: journaled in ``out/journal.jsonl`` (resumable; a journal of other
    parameters is refused, field ``montecarlo.out``) and the tables written to
    ``out/montecarlo.csv``, ``.md``, ``.json``; without it nothing is written. ``workers``,
    ``scheduler``, ``progress``, ``limits``, ``max_rows``, ``max_steps``, ``max_runs``,
    ``announce`` as for :func:`hyforce_mj.studies.sweep.sweep` (the total: :func:`estimate`)."""
    scenario = as_scenario(scenario)
    params = replace(params, laws=own_default(scenario, params.laws, DEFAULT_LAWS))
    est = estimate(scenario, params)
    est.check(make_limits(limits, max_rows=max_rows, max_steps=max_steps, max_runs=max_runs))
    raw = scenario.raw  # (its fingerprint: the journal's)
    # the runs keep the scenario's [sensor] and x1, x2 noise; force_std is each row's sigma
    sensor = describe_pipeline(scenario.noise, scenario.sensor, params.sample_time,
                               force_std=params.sigma)
    per_law = {law: law_scenario(scenario, law, "montecarlo.laws") for law in params.laws}
    tasks = [MCTask(per_law[law], law, si, i, params) for law in params.laws
             for si in range(len(params.sigma)) for i in range(params.runs)]
    files = files_hash(params.laws, "montecarlo.laws")  # a changed law file: another study
    said = notes(scenario, params.laws, "montecarlo.laws")
    return run_study(MonteCarloResult, "montecarlo", "run", one_run, tasks,
                     [t.key for t in tasks], {"scenario_hash": fingerprint(raw), **params.journal()}
                     | ({"law_files": files} if files else {}),
                     lambda recs: tables(params, recs, sensor, said), out, "montecarlo", workers,
                     scheduler, progress,
                     None if announce is None else lambda todo, n: announce(est * (todo / n)),
                     force=force)
