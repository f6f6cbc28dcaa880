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
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core import certificate
from ..core.control import LAWS
from ..errors import InputError
from ..io.table import Table
from ..scenario import Scenario, as_scenario, from_dict
from ..sim.budget import NO_LIMITS, Estimate, Hint, Limits, estimate_run, estimate_study
from ..sim.budget import limits as make_limits
from ..sim.sensing import describe_runs
from ..sim.trajectory import BOUNCE_DEFINITION
from .basin_start import (
    BLOCK,
    CSV_COLUMNS,
    STATUS,
    BasinParams,
    Task,
    cells,
    centres,
    law_scenario,
)
from .executor import StudyResult, run_study
from .journal import fingerprint
from .lawset import control_period, files_hash, label, notes, own_default, settling, with_sensor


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
    per_law = {law: law_scenario(raw, law, params) for law in params.laws}  # once per law
    certs = {label(law): settling(per_law[law]).to_dict() for law in params.laws}
    said = notes(sc, params.laws, "basin.laws")
    files = files_hash(params.laws, "basin.laws")
    n = params.x1[2] * params.x2[2]
    tasks = [Task(raw, law, k0, min(k0 + block, n), params, plant, per_law[law])
             for law in params.laws for k0 in range(0, n, block)]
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

    sensor = describe_runs(sc.noise, sc.sensor, plant, control_period(sc))

    def make(recs: dict[str, Any]) -> tuple[Table, str, dict[str, Any]]:
        nonlocal agree
        table, md, meta = with_sensor(tables(params, plant, recs, tasks, certs, said), sensor)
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
