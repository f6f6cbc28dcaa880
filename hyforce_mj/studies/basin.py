"""No-bounce maps: a grid of approach states, each start classified per law.

Grid: ``x1 = (lo, hi, n)`` [mm] and ``x2 = (lo, hi, n)`` [mm/s] split each range into ``n``
cells of equal width; a start ``(x1_0, x2_0)`` is a cell's centre (``x1_0 < 0``: free),
``q = 0`` (an affine law: its own start mode, ``initial.q``). Each start runs the law (gains
as designed or given; ``hyforce_mj.studies.lawset``: built-in, shipped, the scenario's own affine
law ``"affine"``, the default on an affine scenario, or a ``.toml`` law file) for
``duration`` s (default ``run.duration``) on the reduced model or the arm. Its ``status``
is the first of these that applies (:data:`STATUS`; units mm, mm/s, N):

* ``failed``: the run diverged or reached ``run.max_jumps`` (termination diverged, jumps);
* ``zeno``: the simulator stopped the run as Zeno (more than 16 jumps at one instant; or two
  jumps closer than ``run.chatter_dwell`` when that is > 0);
* ``bounce``: contact lost after the first contact (trajectory.BOUNCE_DEFINITION);
* ``false_detection``: a switch to force mode (q 0 -> 1) while the true ``x1 < 0`` (an
  affine law: a jump out of its start mode);
* ``clean``: none of these, and the run ended *certified* (``hyforce_mj.core.certificate``:
  q = 1 and ``V_F(z) < r_cert/2`` inside Lemma 5.1's sublevel set that lies in contact,
  ``x1 > 0``, and above the force at which the law leaves force mode; an affine law: the
  same in its force-loop mode, ``lawset.settling``; a law without one: the true force ends
  in the band ``|fc - fd| <= 5 % fd``, and no early stop);
* ``failed`` also: none of the above and not certified by the end (no contact yet, or not
  settled in force mode: e.g. stuck in position mode below the threshold).

**Early stop** (``early_stop``, default on): a run ends as soon as its state is certified
(termination ``stopped``, time ``t_end``), since from there it can neither leave contact nor
switch back (for the reduced plant with continuous measurement exactly; for a sampled
controller or the arm within the certificate's margin; never with measurement noise, and
not on the arm with natural inertia, whose plant mass is only known inside the run). The
sampled loop (arm, or a reduced scenario with ``noise.sample_time > 0``) checks it at every
sample; the exact reduced simulation at its events only, where it costs its events and not
its duration anyway (the flow to the end after the last switch is one closed-form segment).
``tests/test_basin.py`` checks the early-stopped map against full-length runs, cell by cell.

Tables: ``basin.csv`` (:data:`CSV_COLUMNS`), one row per (law, start), law order then
``x2_0`` then ``x1_0``: words only in ``law``, ``status``, ``termination``; numbers only
elsewhere (empty where there is none, e.g. no impact). ``basin.md``: per law the counts of
each status, the clean fraction and the clean area (cells x cell area, mm * mm/s); on the arm
also the fraction of cells whose status agrees with the reduced model on the same grid
(unilateral contact, as the arm's). ``basin.json``: parameters, definitions, the
certificates, the per-law summary. ``basin_<law>.png``: the map over the paper's Fig. 7
axes with the level sets and thresholds. Journaled and resumable like the sweep
(one task per ``block`` consecutive starts in row order, x2_0 outer, x1_0 inner; its journal
record is the list of its starts' values in :data:`RECORD` order).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core import certificate
from ..core.control import LAWS
from ..errors import InputError
from ..io.table import Table
from ..loop.run import PLANTS, LoopOptions, run
from ..scenario import Scenario, as_scenario, from_dict
from ..sim.budget import NO_LIMITS, Estimate, Hint, Limits, estimate_run, estimate_study
from ..sim.budget import limits as make_limits
from ..sim.trajectory import BOUNCE_DEFINITION, Metrics, false_detections
from .executor import StudyResult, fingerprint, run_study
from .lawset import (
    Settling,
    check_laws,
    detection,
    files_hash,
    label,
    notes,
    own_default,
    settling,
    start_mode,
    with_law,
)

STATUS = {
    "clean": "no bounce, no false detection, ended certified (q = 1 and V_F < r_cert/2: "
             "stays in force mode and in contact; an affine law: in its force-loop mode; a "
             "law without one: the true force ends in the band |fc - fd| <= 5 % fd)",
    "bounce": BOUNCE_DEFINITION,
    "zeno": "the simulator stopped the run as Zeno (> 16 jumps at one instant, or two jumps "
            "closer than run.chatter_dwell)",
    "false_detection": "a switch q 0 -> 1 (an affine law: a jump out of its start mode) while "
                       "the true x1 < 0, and no bounce",
    "failed": "diverged, reached run.max_jumps, or not certified by the end of the run",
}
CSV_COLUMNS = ("law", "x1_0", "x2_0", "status", "termination", "impact_velocity",
               "impact_time", "switches", "bounces", "contacts", "false_detections",
               "max_penetration", "final_x1", "final_x2", "final_fc", "final_q", "t_end",
               "certified")
MAX_CELLS = 4000  #: largest n per axis
#: starts per task on the reduced model: ~50 ms of work, so the journal's one fsync'd line
#: per task and the pool's hand-over are a few % of it
BLOCK = 200
Axis = tuple[float, float, int]


def centres(axis: Axis) -> np.ndarray:
    """The ``n`` cell centres of ``(lo, hi, n)``."""
    lo, hi, n = axis
    return lo + (np.arange(n) + 0.5) * ((hi - lo) / n)


def _axis(value: Any, field: str) -> Axis:
    try:
        lo, hi, n = value
    except (TypeError, ValueError):
        raise InputError(field, f"must be (lo, hi, n), got {value!r}") from None
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in (lo, hi)) or not lo < hi:
        raise InputError(field, f"needs finite lo < hi, got {value!r}")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CELLS:
        raise InputError(field, f"n must be a whole number in 1..{MAX_CELLS}, got {n!r}")
    return (float(lo), float(hi), n)


@dataclass(frozen=True)
class BasinParams:
    """Result-affecting parameters (all journaled). ``x1`` [mm], ``x2`` [mm/s]: (lo, hi, n)."""

    x1: Axis = (-5.0, 0.0, 200)
    x2: Axis = (0.0, 20.0, 200)
    laws: tuple[str, ...] = LAWS
    plant: str | None = None  #: None: the scenario's plant.kind
    duration: float | None = None  #: run length [s]; None: the scenario's run.duration
    early_stop: bool = True  #: end a run once certified (module docstring)
    block: int | None = None  #: starts per task; None: BLOCK (reduced), 1 (arm)

    def __post_init__(self) -> None:
        """Refuse bad values naming the field (``basin.x1``, ``basin.laws``, ...)."""
        x1, x2 = _axis(self.x1, "basin.x1"), _axis(self.x2, "basin.x2")
        if x1[1] > 0:
            raise InputError("basin.x1", f"starts must be free (hi <= 0 mm), got hi = {x1[1]!r}")
        laws = check_laws(self.laws, "basin.laws")
        if self.plant is not None and self.plant not in PLANTS:
            raise InputError("basin.plant", f"must be one of {', '.join(PLANTS)}, "
                                            f"got {self.plant!r}")
        d = self.duration
        if d is not None and not (isinstance(d, int | float) and not isinstance(d, bool)
                                  and math.isfinite(d) and d > 0):
            raise InputError("basin.duration", f"must be > 0 [s], got {d!r}")
        b = self.block
        if b is not None and (isinstance(b, bool) or not isinstance(b, int) or b < 1):
            raise InputError("basin.block", f"must be a whole number >= 1, got {b!r}")
        if not isinstance(self.early_stop, bool):
            raise InputError("basin.early_stop", f"must be true or false, got {self.early_stop!r}")
        object.__setattr__(self, "x1", x1)
        object.__setattr__(self, "x2", x2)
        object.__setattr__(self, "laws", laws)
        object.__setattr__(self, "duration", None if d is None else float(d))

    @property
    def cell_area(self) -> float:
        """Area of one cell [mm * mm/s]."""
        return (self.x1[1] - self.x1[0]) / self.x1[2] * (self.x2[1] - self.x2[0]) / self.x2[2]


@dataclass(frozen=True)
class Task:
    raw: dict[str, Any]
    law: str
    k0: int  #: first start, row order (x2 index * n_x1 + x1 index)
    k1: int  #: one past the last
    params: BasinParams
    plant: str

    @property
    def key(self) -> str:
        return f"law={self.law}|starts={self.k0}:{self.k1}"


def law_scenario(raw: dict[str, Any], law: str, params: BasinParams) -> Scenario:
    """The scenario with law ``law``, the map's plant (a reduced scenario on the arm gets the
    default ``[arm]`` section, as ``run`` gives it) and run length (gains re-resolved for the
    law: the threshold law's gamma defaults to gamma2; ``lawset.with_law``)."""
    r = with_law(raw, law, field="basin.laws")
    if params.plant is not None:
        r.setdefault("plant", {})["kind"] = params.plant
    if params.duration is not None:
        r.setdefault("run", {})["duration"] = params.duration
    return from_dict(r, name=f"basin_{law}")


def _stop_allowed(sc: Scenario, plant: str) -> bool:
    """Early stop needs a certificate whose plant mass is known before the run."""
    return not (plant == "arm" and sc.arm.inertia == "natural")


RECORD = CSV_COLUMNS[1:]  #: a start's journal record: its values in this order (no law)


def cells(task: Task) -> list[list[Any]]:
    """The records of the task's starts (module docstring), each the list of its
    :data:`RECORD` values (a compact journal line: no repeated keys)."""
    p = task.params
    sc = law_scenario(task.raw, task.law, p)
    settle = settling(sc)
    ctrl = sc.build_controller()
    x1s, x2s, n1 = centres(p.x1), centres(p.x2), p.x1[2]
    stop = settle.stop if (settle.cert is not None and p.early_stop
                           and _stop_allowed(sc, task.plant)) else None
    exact = task.plant == "reduced" and sc.noise.sample_time == 0
    recs = (start(sc, ctrl, settle, float(x1s[k % n1]), float(x2s[k // n1]), task.plant, stop,
                  exact) for k in range(task.k0, task.k1))
    return [[r[k] for k in RECORD] for r in recs]


def start(sc: Scenario, ctrl: Any, settle: Settling, x1: float, x2: float,
          plant: str, stop: Any, exact: bool) -> dict[str, Any]:
    """Run one start ``(x1, x2)``, q = 0 (an affine law: its start mode), and classify it."""
    dur = sc.run.duration
    q0 = start_mode(sc)
    if exact:  # the initial state is not validated beyond being finite: skip re-validation;
        # no output grid (the closed-form flow between events is all the run needs)
        s = replace(sc, initial=replace(sc.initial, x1=x1, x2=x2, q=q0),
                    run=replace(sc.run, output_dt=dur))
        res = run(s, plant="reduced", controller=ctrl, loop=LoopOptions(stop=stop))
    else:
        s = sc.with_values(initial={"x1": x1, "x2": x2, "q": q0})
        res = run(s, plant=plant, loop=LoopOptions(stop=stop))
    m = res.metrics
    false = false_detections(res.solution.jumps, res.t, res.x1, *detection(sc))
    q = m.final_mode if m.final_mode is not None else -1
    cert_end = settle.certified(m.final_position, m.final_velocity, q)
    done = settle.settled(m.final_position, m.final_velocity, q, m.final_force)
    return {"x1_0": x1, "x2_0": x2, "status": classify(m, false, done),
            "termination": m.termination, "impact_velocity": m.impact_velocity,
            "impact_time": m.impact_time, "switches": m.switches, "bounces": m.bounces,
            "contacts": m.contacts, "false_detections": false,
            "max_penetration": m.max_penetration, "final_x1": m.final_position,
            "final_x2": m.final_velocity, "final_fc": m.final_force, "final_q": m.final_mode,
            "t_end": m.final_time, "certified": int(cert_end)}


def classify(m: Metrics, false: int, certified: bool) -> str:
    """The status word of one run (module docstring, in that order); ``certified``: the run
    ended settled (certified; a law without certificate: in the force band)."""
    if m.termination in ("diverged", "jumps"):
        return "failed"
    if m.termination == "zeno":
        return "zeno"
    if m.bounces > 0:
        return "bounce"
    if false > 0:
        return "false_detection"
    return "clean" if certified else "failed"


def summary(params: BasinParams, table: Table) -> dict[str, dict[str, Any]]:
    """Per law: counts of each status, clean cells, fraction and area [mm * mm/s]."""
    out = {}
    total = params.x1[2] * params.x2[2]
    law, status, term = (CSV_COLUMNS.index(c) for c in ("law", "status", "termination"))
    for name in map(label, params.laws):
        rows = [r for r in table.rows if r[law] == name]
        st = [r[status] for r in rows]
        counts = {k: st.count(k) for k in STATUS}
        out[name] = {"cells": len(st), "counts": counts,
                     "clean_fraction": counts["clean"] / total,
                     "clean_area": counts["clean"] * params.cell_area,
                     "grid_area": total * params.cell_area,
                     "stopped_early": sum(r[term] == "stopped" for r in rows)}
    return out


def agreement(a: Table, b: Table) -> dict[str, float]:
    """Per law, the fraction of starts with the same status in two maps of the same grid."""
    def by(t: Table) -> dict[tuple[Any, ...], Any]:
        return {(r["law"], r["x1_0"], r["x2_0"]): r["status"] for r in t}

    da, db = by(a), by(b)
    if set(da) != set(db):
        raise InputError("basin.grid", "the two maps do not cover the same laws and starts")
    laws = sorted({k[0] for k in da})
    return {law: float(np.mean([da[k] == db[k] for k in da if k[0] == law])) for law in laws}


def tables(params: BasinParams, plant: str, records: dict[str, Any], tasks: list[Task],
           certs: dict[str, Any], said: list[str] | None = None
           ) -> tuple[Table, str, dict[str, Any]]:
    """(basin.csv as a Table, basin.md, basin.json); deterministic, task order. ``certs``: per
    law label, ``Settling.to_dict`` (None: no certificate, judged by the band); ``said``: the
    study's notes (law files' sections not used), in .md and .json."""
    table = Table(CSV_COLUMNS, tuple((label(t.law), *rec) for t in tasks
                                     for rec in records[t.key]))
    summ = summary(params, table)
    builtin = all(law in LAWS for law in params.laws)
    md = [f"No-bounce map ({plant}): x1_0 in [{params.x1[0]:g}, {params.x1[1]:g}] mm x "
          f"x2_0 in [{params.x2[0]:g}, {params.x2[1]:g}] mm/s, {params.x1[2]} x {params.x2[2]} "
          "starts (cell centres), q = 0" + ("" if builtin else " (an affine law: its start "
                                            "mode)") + ".", "",
          "| law | clean | bounce | zeno | false detection | failed | clean fraction | "
          "clean area [mm*mm/s] |", "|---" * 8 + "|"]
    for law, s in summ.items():
        c = s["counts"]
        md.append(f"| {law} | {c['clean']} | {c['bounce']} | {c['zeno']} | "
                  f"{c['false_detection']} | {c['failed']} | {s['clean_fraction']:.4g} | "
                  f"{s['clean_area']:.4g} |")
    md += ["", "Status: " + "; ".join(f"{k} = {v}" for k, v in STATUS.items()) + "."]
    band = [k for k, v in certs.items() if v is None]
    if not builtin and band:
        md += ["", "No certificate (no certifiable force-loop mode, or noise): "
               + ", ".join(band) + "; clean there = ends in the force band, no early stop."]
    if said:
        md += ["", *(f"Note: {n}." for n in said)]
    meta = {"params": asdict(params), "plant": plant, "status": STATUS,
            "bounce_definition": BOUNCE_DEFINITION, "certificate": certificate.__doc__,
            "certificates": certs, "summary": summ, "cell_area": params.cell_area,
            "x1_0": centres(params.x1).tolist(), "x2_0": centres(params.x2).tolist()}
    if said:
        meta["notes"] = list(said)
    return table, "\n".join(md) + "\n", meta


@dataclass(frozen=True)
class BasinResult(StudyResult):
    """A finished map: ``table`` (basin.csv), ``markdown`` (basin.md), ``meta`` (basin.json),
    ``computed`` tasks; ``figures``: the PNGs written (with an output folder)."""

    @property
    def summary(self) -> dict[str, dict[str, Any]]:
        """Per law: counts, clean_fraction, clean_area [mm * mm/s] (module docstring)."""
        return dict(self.meta["summary"])

    def status(self, law: str) -> np.ndarray:
        """The statuses of ``law`` as an (n_x2, n_x1) array of words (row = x2_0)."""
        p = self.meta["params"]
        st = [r["status"] for r in self.table if r["law"] == law]
        return np.array(st, dtype=object).reshape(p["x2"][2], p["x1"][2])


def estimate(scenario: Scenario | str | Path, params: BasinParams | None = None) -> Estimate:
    """The map's cost before it starts: one full-length run per law and start (an upper
    bound: the early stop ends most runs sooner) and, on the arm, the reduced map of the same
    grid as well. Nothing of the runs is written (rows are counted, not bytes)."""
    params = params or BasinParams()
    sc = as_scenario(scenario)
    plant = params.plant or sc.plant.kind
    raw = copy.deepcopy(sc.raw)
    n = params.x1[2] * params.x2[2]
    total: Estimate | None = None
    for law in params.laws:
        one = estimate_run(law_scenario(raw, law, replace(params, plant=plant)), plant,
                           written=False) * n
        if plant == "arm":
            one = one + estimate_run(law_scenario(raw, law, replace(params, plant="reduced")),
                                     "reduced", written=False) * n
        total = one if total is None else total + one
    assert total is not None  # BasinParams refuses an empty law list
    hint = Hint("basin.x1", "give fewer starts (the counts of basin.x1, basin.x2) or fewer "
                            "basin.laws")
    return estimate_study(total, hint, "basin")


def basin(scenario: Scenario | str | Path, params: BasinParams | None = None,
          out: str | Path | None = None, workers: int | None = None,
          scheduler: str | None = None, progress: bool = False,
          figures: bool = True, *, limits: Limits | None = None,
          max_rows: float | None = None, max_steps: float | None = None,
          max_runs: float | None = None,
          announce: Callable[[Estimate], None] | None = None, force: bool = False) -> BasinResult:
    """The no-bounce map of ``params`` on ``scenario`` (module docstring).

    With ``out``: journaled in ``out/journal.jsonl`` (an interrupted map resumes with the same
    call; a journal of other parameters is refused, field ``basin.out``), the tables written
    to ``out/basin.csv``, ``.md``, ``.json`` and (``figures``) ``out/basin_<law>.png``;
    without it nothing is written and the Table is in memory. ``workers``: processes (default
    all cores); ``scheduler``: a Dask address or "local"; ``progress``: a bar on stderr. On
    the arm the reduced map of the same grid (unilateral contact) is computed too and the
    agreement of each law's statuses is in ``meta["agreement"]`` and basin.md. ``limits``,
    ``max_rows``, ``max_steps``, ``max_runs``, ``announce`` as for
    :func:`hyforce_mj.studies.sweep.sweep` (the total: :func:`estimate`, checked before any run)."""
    params = params or BasinParams()
    sc = as_scenario(scenario)
    params = replace(params, laws=own_default(sc, params.laws, LAWS))
    est = estimate(sc, params)
    est.check(make_limits(limits, max_rows=max_rows, max_steps=max_steps, max_runs=max_runs))
    plant = params.plant or sc.plant.kind
    raw = copy.deepcopy(sc.raw)
    block = params.block or (BLOCK if plant == "reduced" else 1)
    params = replace(params, plant=plant, block=block)
    certs = {label(law): settling(law_scenario(raw, law, params)).to_dict()  # as tasks do
             for law in params.laws}
    said = notes(sc, params.laws, "basin.laws")
    files = files_hash(params.laws, "basin.laws")
    n = params.x1[2] * params.x2[2]
    tasks = [Task(raw, law, k0, min(k0 + block, n), params, plant) for law in params.laws
             for k0 in range(0, n, block)]
    agree: dict[str, float] | None = None
    ref: Table | None = None
    if plant == "arm":  # the reduced model on the same grid, with the arm's unilateral contact
        r = copy.deepcopy(raw)
        r.setdefault("plant", {}).update(kind="reduced", contact="unilateral")
        r.pop("arm", None)
        r.pop("task", None)
        ref = basin(from_dict(r, name="basin_reduced"), replace(params, plant="reduced",
                                                                block=None),
                    workers=workers, scheduler=scheduler, figures=False,
                    limits=NO_LIMITS).table  # counted in this map's estimate

    def make(recs: dict[str, Any]) -> tuple[Table, str, dict[str, Any]]:
        nonlocal agree
        table, md, meta = tables(params, plant, recs, tasks, certs, said)
        if ref is not None:
            agree = agreement(table, ref)
            meta["agreement"] = agree
            md += ("\nAgreement with the reduced model on the same grid (unilateral contact): "
                   + ", ".join(f"{k} {v:.3g}" for k, v in agree.items()) + " of the starts "
                   "have the same status.\n")
        return table, md, meta

    res = run_study(BasinResult, "basin", "task", cells, tasks, [t.key for t in tasks],
                    {"scenario_hash": fingerprint(raw), **asdict(params)}
                    | ({"law_files": files} if files else {}), make, out,
                    "basin", workers, scheduler, progress,
                    None if announce is None else lambda todo, n: announce(est * (todo / n)),
                    force=force, extra=[f"basin_{label(law)}.png" for law in params.laws] if figures else [])
    if out is not None and figures:
        from ..io.outfolder import writing
        from ..viz.plots import basin_map

        with writing(out, "basin.out", "basin", force=force) as tmp:
            for law in params.laws:
                name = label(law)
                basin_map(res.status(name), params.x1, params.x2, _portrait(raw, law, params),
                          res.summary[name], _impact(res, name), tmp / f"basin_{name}.png",
                          f"{name} ({plant})")
    return res


def _impact(res: BasinResult, law: str) -> np.ndarray:
    p = res.meta["params"]
    v = [r["impact_velocity"] for r in res.table if r["law"] == law]
    return np.array([np.nan if x is None else x for x in v], dtype=float).reshape(
        p["x2"][2], p["x1"][2])


def _portrait(raw: dict[str, Any], law: str, params: BasinParams) -> dict[str, Any] | None:
    """What draw_design draws for this law on the true surface; the thresholds of the law
    (None for a law that is not built in: its map is drawn without a design overlay)."""
    from ..core.design import portrait

    if law not in LAWS:
        return None
    sc = law_scenario(raw, law, params)
    c, e = sc.controller, sc.environment
    g1 = c.gamma1 if law == "hybrid" else c.gamma
    g2 = c.gamma2 if law == "hybrid" else c.gamma
    des = portrait(e.ke, e.be, sc.fd, c.kp, sc.x1d, float(g1 or 0.0),
                   float(g2 or 0.0), c.p1, c.p2, sc.plant.mass)
    des["law"] = law
    des["v_max"] = float(des["P"][0][1] * des["x1F"] / des["P"][1][1])  # c x1F / b
    return des
