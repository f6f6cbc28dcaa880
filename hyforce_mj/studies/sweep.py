"""Stiffness sweep: the paper's Table I (design columns and no-bounce start boundaries).

For each stiffness ke [N/mm] the scenario is re-designed (``design = "auto"``; the scenario's
kf, x1d, gamma1, gamma2, gamma are dropped so every ke gets the paper's rule: kf = B/A,
x1d = 2 x1d_min, gammas mid-range) and, for each law, the farthest start ``x1(0) < 0``
(``x2(0) = 0``, ``q = 0``) from which the loop makes contact without a bounce is found:

* outcome of one start: "clean" iff the run has no bounce (trajectory.BOUNCE_DEFINITION), ended
  normally and is *certified settled*: q = 1 and ``V_F(z) = z^T P_f z < r_cert/2`` with
  ``z = (x1 - fd/ke, x2)``, ``r_cert = min(r_max, (fd - g)^2 / n^T P_f^-1 n)``, g the force
  below which the law leaves force mode (gamma1; gamma for threshold; none for discontinuous).
  Inside that level set V_F decreases, x1 > 0 and fc > g, so no later bounce can occur
  (exact for the reduced plant). ``ke, be`` and P_f are the true surface's
  (``lawset.certificate_of``; under a model mismatch not the design's): no certificate
  (kf outside Lemma 5.1's interval there, noisy measurement) means never certified.
  Duration: the scenario's run.duration, doubled until certified (at most ``MAX_DOUBLINGS``
  times; never certified counts as not clean);
* bracket: from ``-start`` (0.01 mm) outwards by factors of 2 until a start is not clean or
  ``-cap`` (1000 mm) is reached (reported as beyond the cap);
* bisection until the bracket width is <= min(tol, rtol*|x0|) (defaults 1e-3 mm, 1e-4);
* assumption: clean starts form an interval [x0, 0). Checked at 0.1, 0.3, 0.5, 0.7, 0.9,
  0.99 * x0 (must be clean) and 1.01, 2 * x_bounce (must not); violations are reported.

**Fixed laws.** A law that is not re-designed (the scenario's design is not "auto", an
affine law: ``"affine"``, the scenario's own and the default on an affine scenario, a shipped
one or a ``.toml`` law file, ``hyforce_mj.studies.lawset``) keeps its controller at every ke; only
``environment.ke`` changes. Its design columns are empty, and "certified settled" is the
law's own rule (``lawset.settling``: Lemma 5.1's certificate with its given gains, or in an
affine law's force-loop mode; a law without one: the true force ends in the band
``|fc - fd| <= 5 % fd``). A law outside the three built-in ones gets the columns
``x0_<law>``, ``xb_<law>``, ``x0_<law>_status`` (after :data:`CSV_COLUMNS`; a law file's
stem). The re-design replaces the scenario's given kf, x1d, gamma1, gamma2, gamma: the
tables' ``notes`` say which, with the values that replaced them.

Tables, one row per ke: ``table.csv`` (:data:`CSV_COLUMNS`) holds numbers only in its numeric
columns (design columns, ``x0_<law>`` [mm], ``xb_<law>`` the nearest bouncing start [mm];
empty where there is none) and one word per law in ``x0_<law>_status`` (:data:`X0_STATUS`:
ok | beyond_cap | beyond_reach | zeno | diverged | jumps | bounce | uncertified);
``table.md`` keeps the human wording (``<-1000.0``, ``none:zeno``) beside the paper's columns;
``table.json`` the parameters, definitions and every case record.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from ..core.paper import PAPER
from ..io.table import Table
from ..scenario import Scenario, as_scenario
from ..sim.budget import Estimate, Hint, Limits, estimate_run, estimate_study, sweep_runs_bound
from ..sim.budget import limits as make_limits
from ..sim.sensing import describe_runs
from ..sim.trajectory import BOUNCE_DEFINITION
from .executor import StudyResult, run_study
from .journal import fingerprint
from .lawset import control_period, files_hash, label, law_scenario, notes, with_sensor
from .lawset import own_default as _own_default
from .sweep_case import (
    DESIGNED,
    INSIDE,
    LAWS3,
    MAX_DOUBLINGS,
    OUTSIDE,
    Case,
    SweepParams,
    boundary,
    case_scenario,
    designed,
)

CSV_COLUMNS = ("ke", "x1d", "v_max", "kf", "gamma1", "gamma2", "x0_hybrid",
               "x0_discontinuous", "x0_threshold", "xb_hybrid", "xb_discontinuous",
               "xb_threshold", "x0_hybrid_status", "x0_discontinuous_status",
               "x0_threshold_status")
#: the words of the ``x0_<law>_status`` columns (table.csv; table.json "x0_status")
X0_STATUS = {
    "ok": "x0 bisected: the farthest clean start within the tolerance; xb the nearest bounce",
    "beyond_cap": "no bounce from any start up to the cap: x0 = -cap is a bound, xb empty",
    "beyond_reach": "arm: no bounce from any start the arm can be placed at: x0 = the farthest "
                    "such start (a bound), xb empty",
    "zeno": "not clean even from -start: that run stopped as zeno; x0 empty, xb = -start",
    "diverged": "not clean even from -start: that run diverged; x0 empty, xb = -start",
    "jumps": "not clean even from -start: that run hit max_jumps; x0 empty, xb = -start",
    "bounce": "not clean even from -start: it bounced; x0 empty, xb = -start",
    "uncertified": "not clean even from -start: no bounce, but never certified settled; "
                   "x0 empty, xb = -start",
}


def own_laws(sc: Scenario, laws: tuple[str, ...]) -> tuple[str, ...]:
    """The sweep's laws on ``sc``: the default three on a scenario whose own law is fixed (an
    affine law, or a built-in one of design "manual" or "robust") become that law alone."""
    if tuple(laws) != LAWS3 or sc.controller.design == "auto":
        return tuple(laws)
    return _own_default(sc, laws, LAWS3) if sc.affine is not None else (sc.controller.law,)



def _x0_text(rec: dict[str, Any], cap: float) -> str:
    """table.md's wording of x0: a number, '<bound' or 'none:<termination>'."""
    if rec["status"] == "beyond_cap":
        return f"<{-cap!r}"
    if rec["status"] == "beyond_reach":  # no bounce up to the farthest reachable start
        return f"<{rec['x0']!r}"
    if rec["status"].startswith("fails_at_start"):
        return "none:" + rec["status"].split("(")[1].split(",")[0]
    return repr(rec["x0"])


def x0_status(rec: dict[str, Any]) -> str:
    """The ``x0_<law>_status`` word of one case record (see ``X0_STATUS``)."""
    st = rec["status"]
    if st == "bisected":
        return "ok"
    if st in ("beyond_cap", "beyond_reach"):
        return st
    # "fails_at_start (<termination>, <n> bounces)": the run from -start
    term, bounces = st.split("(")[1].rstrip(")").split(", ")
    if term != "time":
        return term
    return "bounce" if int(bounces.split()[0]) > 0 else "uncertified"


def columns(params: SweepParams) -> tuple[str, ...]:
    """table.csv's columns: :data:`CSV_COLUMNS`, then ``x0_<law>``, ``xb_<law>``,
    ``x0_<law>_status`` of each law outside the three built-in ones."""
    extra = [label(v) for v in params.laws if v not in LAWS3]
    return CSV_COLUMNS + tuple(f"{k}_{n}{s}" for n in extra
                               for k, s in (("x0", ""), ("xb", ""), ("x0", "_status")))


def replaced(params: SweepParams, recs: dict[str, dict[str, Any]], raw: dict[str, Any]
             ) -> str | None:
    """The note naming the scenario's given values the per-ke re-design replaced (kf, x1d,
    gamma1, gamma2, gamma), with the values that replaced them; None if none."""
    ctrl = raw.get("controller", {})
    laws = [v for v in params.laws if designed(raw, v)]
    given = [k for k in DESIGNED if k in ctrl and laws]
    if not given:
        return None
    unit = {"kf": "", "x1d": " mm"}
    parts = []
    for k in given:
        vals = []
        for ke in sorted(params.ke):
            v = next((recs[Case(raw, ke, law, params).key].get(k) for law in laws
                      if recs[Case(raw, ke, law, params).key].get(k) is not None), None)
            vals.append(f"{'-' if v is None else format(v, '.4g')} at ke = {ke:g}")
        parts.append(f"{k} = {ctrl[k]!r}{unit.get(k, ' N')} by {', '.join(vals)}")
    return ("design = 'auto': the per-ke re-design replaced the scenario's given "
            + "; ".join(parts) + " (ke in N/mm; to sweep the given gains, set design = "
            "'manual' with all of them)")


def tables(params: SweepParams, recs: dict[str, dict[str, Any]], raw: dict[str, Any],
           said: list[str] | None = None) -> tuple[Table, str, dict[str, Any]]:
    """(table.csv as a Table, table.md, table.json), rows in ke order; deterministic.
    ``said``: notes on law files (``lawset.notes``); the re-design's note is added."""
    if not all(v in LAWS3 and designed(raw, v) for v in params.laws):
        return _tables_fixed(params, recs, raw, said)
    rows: list[dict[str, Any]] = []
    md = ["| ke | x1d ours | x1d paper | v* ours | v* paper | kf ours | kf paper | "
          "x0 Hc ours | x0 Hc paper | x0 disc ours | x0 disc paper | x0 threshold ours |",
          "|---" * 12 + "|"]
    for ke in sorted(params.ke):
        by = {law: recs[Case(raw, ke, law, params).key] for law in params.laws}
        d = next(iter(by.values()))
        row: dict[str, Any] = {"ke": float(ke)} | {k: d[k] for k in CSV_COLUMNS[1:6]}
        for law in LAWS3:
            rec = by.get(law)
            row[f"x0_{law}"] = rec["x0"] if rec else None
            row[f"xb_{law}"] = rec["x_bounce"] if rec else None
            row[f"x0_{law}_status"] = x0_status(rec) if rec else None
        rows.append(row)
        x0 = {law: _x0_text(by[law], params.cap) if law in by else "" for law in LAWS3}
        pp = PAPER.get(int(ke)) if float(ke).is_integer() else None

        def num(text: str) -> str:
            try:
                return f"{float(text):.4g}"
            except ValueError:
                return text or "-"

        ref = [f"{v:g}" for v in pp] if pp else ["-"] * 5
        md.append(f"| {ke:g} | {d['x1d']:.4f} | {ref[0]} | {d['v_max']:.4f} | {ref[1]} | "
                  f"{d['kf']:.4g} | {ref[2]} | {num(x0['hybrid'])} | {ref[3]} | "
                  f"{num(x0['discontinuous'])} | {ref[4]} | {num(x0['threshold'])} |")
    viol = {k: r["monotone_violations"] for k, r in sorted(recs.items())
            if r["monotone_violations"]}
    meta = _meta(params, recs, raw, viol)
    md += ["", f"Units: mm, mm/s, N. x0 = farthest start x1(0) (x2(0) = 0, q = 0) without "
           f"bounce ({BOUNCE_DEFINITION}), tolerance {meta['tolerance']}; '<x' = no bounce "
           "from any start up to x (the cap, or on the arm the farthest start it can be placed "
           "at); 'none:zeno' = not clean even from -start (e.g. threshold gamma = "
           "gamma2 > fd at ke = 1: the force equilibrium is below the threshold). kf paper at "
           "ke = 10 is a misprint (text: 40). The paper's x0 "
           "columns do not follow from simulating the stated model; ours are not tuned.",
           f"Monotonicity assumption: {meta['assumption']}; violations: {viol or 'none'}."]
    _notes(md, meta, params, recs, raw, said)
    return Table.from_records(CSV_COLUMNS, rows), "\n".join(md) + "\n", meta


def _meta(params: SweepParams, recs: dict[str, dict[str, Any]], raw: dict[str, Any],
          viol: dict[str, Any], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """table.json's object (``extra``: a fixed-law sweep's keys, after the design rule)."""
    return {"bounce_definition": BOUNCE_DEFINITION, "params": asdict(params),
            "scenario_hash": fingerprint(raw), "design_rule": __doc__.split("\n\n")[1],
            **(extra or {}),
            "tolerance": f"bracket width <= min({params.tol:g} mm, {params.rtol:g} * |x0|)",
            "assumption": "clean starts form an interval [x0, 0); checked at "
                          f"{INSIDE} * x0 (clean) and {OUTSIDE} * x_bounce (bounce)",
            "monotone_violations": viol, "x0_status": X0_STATUS,
            "cases": [recs[k] for k in sorted(recs)]}


def _notes(md: list[str], meta: dict[str, Any], params: SweepParams,
           recs: dict[str, dict[str, Any]], raw: dict[str, Any], said: list[str] | None
           ) -> None:
    """The tables' notes (``meta["notes"]``, a "Note:" line each in table.md)."""
    out = [n for n in (replaced(params, recs, raw),) if n] + list(said or [])
    if out:
        meta["notes"] = out
        md += ["", *(f"Note: {n}." for n in out)]


def _tables_fixed(params: SweepParams, recs: dict[str, dict[str, Any]], raw: dict[str, Any],
                  said: list[str] | None) -> tuple[Table, str, dict[str, Any]]:
    """:func:`tables` of a sweep with a fixed law (or a law outside the three built-in
    ones): design columns only for the re-designed laws, one x0 column per law."""
    any_designed = any(designed(raw, v) for v in params.laws)
    names = [label(v) for v in params.laws]
    md = ["| ke |" + (" x1d [mm] | v* [mm/s] | kf |" if any_designed else "")
          + "".join(f" x0 {n} [mm] |" for n in names),
          "|---" * (1 + 3 * any_designed + len(names)) + "|"]
    rows: list[dict[str, Any]] = []
    for ke in sorted(params.ke):
        by = {v: recs[Case(raw, ke, v, params).key] for v in params.laws}
        d = next((r for v, r in by.items() if designed(raw, v)), None)
        row: dict[str, Any] = dict.fromkeys(columns(params)) | {"ke": float(ke)} | {
            k: d[k] if d else None for k in CSV_COLUMNS[1:6]}
        for v, rec in by.items():
            n = label(v)
            row[f"x0_{n}"], row[f"xb_{n}"] = rec["x0"], rec["x_bounce"]
            row[f"x0_{n}_status"] = x0_status(rec)
        rows.append(row)

        def num(text: str) -> str:
            try:
                return f"{float(text):.4g}"
            except ValueError:
                return text or "-"

        des = (f" {d['x1d']:.4f} | {d['v_max']:.4f} | {d['kf']:.4g} |" if d else
               " - | - | - |") if any_designed else ""
        md.append(f"| {ke:g} |{des}" + "".join(f" {num(_x0_text(by[v], params.cap))} |"
                                               for v in params.laws))
    viol = {k: r["monotone_violations"] for k, r in sorted(recs.items())
            if r["monotone_violations"]}
    fixed = [label(v) for v in params.laws if not designed(raw, v)]
    by_rule: dict[str, dict[str, list[str]]] = {}
    for r in sorted(recs.values(), key=lambda r: r["ke"]):
        if "settling" in r:
            by_rule.setdefault(label(r["law"]), {}).setdefault(r["settling"], []).append(
                f"{r['ke']:g}")
    rules = [f"{n}: " + ", ".join(f"{rule} at ke = {', '.join(k)}" for rule, k in d.items())
             for n, d in by_rule.items()]
    meta = _meta(params, recs, raw, viol, {"fixed_laws": fixed, "settling": rules})
    md += ["", f"Units: mm, mm/s, N. x0 = farthest start x1(0) (x2(0) = 0, q = 0; an affine "
           f"law: its start mode) without bounce ({BOUNCE_DEFINITION}) that ends settled, "
           f"tolerance {meta['tolerance']}; '<x' = no bounce from any start up to x; "
           "'none:<why>' = not clean even from -start. Fixed laws (their controller as given "
           f"at every ke, no design columns): {', '.join(fixed) or 'none'}; settled: "
           + ("; ".join(rules) or "certified (Lemma 5.1)") + ".",
           f"Monotonicity assumption: {meta['assumption']}; violations: {viol or 'none'}."]
    _notes(md, meta, params, recs, raw, said)
    return Table.from_records(columns(params), rows), "\n".join(md) + "\n", meta


@dataclass(frozen=True)
class SweepResult(StudyResult):
    """A finished sweep: ``table`` (table.csv), ``markdown`` (table.md), ``meta``
    (table.json: parameters, definitions, every case record), ``computed`` cases."""

    @property
    def cases(self) -> list[dict[str, Any]]:
        """One record per (ke, law): status, x0, x_bounce, width, checks, design columns."""
        return list(self.meta["cases"])

    @property
    def monotone_violations(self) -> dict[str, list[float]]:
        return dict(self.meta["monotone_violations"])


def estimate(scenario: Scenario, params: SweepParams) -> Estimate:
    """The sweep's cost, bounded before it starts: per (ke, law) at most
    ``budget.sweep_runs_bound`` runs of the scenario's duration D from ``-start`` (rows on the
    200-step output grid, or the sampled loop's; the arm's physics steps): what the limits
    check. A run not certified settled is repeated at 2D, 4D, ... up to 2**MAX_DOUBLINGS D;
    ``upper`` counts every start with all of them (7 runs, 127 D simulated each), the most
    the sweep can cost, where most starts are certified (or bounce) at D: said, not checked
    (the arm's Table I, ~1 min, would be refused by max_steps at 1.3e9 physics steps)."""
    bound = sweep_runs_bound(params.start, params.cap, params.tol, params.rtol,
                             len(INSIDE) + len(OUTSIDE))
    raw = scenario.raw
    total: Estimate | None = None
    for ke in params.ke:
        for law in params.laws:
            sc = case_scenario(raw, ke, law)
            durations = [sc.run.duration * 2 ** k for k in range(MAX_DOUBLINGS + 1)]
            ladder = [estimate_run(sc, params.plant, written=False, output_dt=d / 200,
                                   duration=d) for d in durations]
            one = replace(ladder[0], upper=sum(ladder[1:], ladder[0])) * bound
            total = one if total is None else total + one
    assert total is not None
    hint = Hint("sweep.ke", "give fewer sweep.ke or sweep.laws")
    return estimate_study(total, hint, "sweep")


def sweep(scenario: Scenario | str | Path, params: SweepParams, out: str | Path | None = None,
          workers: int | None = None, scheduler: str | None = None,
          progress: bool = False, *, limits: Limits | None = None,
          max_rows: float | None = None, max_steps: float | None = None,
          max_runs: float | None = None,
          announce: Callable[[Estimate], None] | None = None, force: bool = False) -> SweepResult:
    """Run the sweep of ``params`` on ``scenario``: design = "auto" re-designs the built-in
    laws per ke; a fixed law keeps its controller (module docstring). On an affine scenario,
    or one of design "manual" or "robust", the default laws are its own.

    With ``out``: journaled in ``out/journal.jsonl`` (an interrupted sweep resumes with the
    same call; a journal of other parameters is refused, field ``sweep.out``) and the tables
    written to ``out/table.csv``, ``table.md``, ``table.json``; without it nothing is
    written. ``workers``: processes (default all cores); ``scheduler``: a Dask address or
    "local"; ``progress``: a bar on stderr. Before any work its total (:func:`estimate`) is
    refused above ``limits`` (``max_rows=`` ... raise one: ``budget.LimitError``, exit 2);
    once the journal is open, ``announce`` gets the part still to compute."""
    scenario = as_scenario(scenario)
    params = replace(params, laws=own_laws(scenario, params.laws))
    est = estimate(scenario, params)
    est.check(make_limits(limits, max_rows=max_rows, max_steps=max_steps, max_runs=max_runs))
    raw = copy.deepcopy(scenario.raw)
    per_law = {law: law_scenario(scenario, law, "sweep.laws") for law in params.laws}
    cases = [Case(raw, ke, law, params, per_law[law]) for ke in sorted(params.ke)
             for law in params.laws]
    said = notes(scenario, params.laws, "sweep.laws")
    files = files_hash(params.laws, "sweep.laws")
    plant = params.plant or scenario.plant.kind
    sensor = describe_runs(scenario.noise, scenario.sensor, plant, control_period(scenario))
    return run_study(SweepResult, "sweep", "case", boundary, cases, [c.key for c in cases],
                     {"scenario_hash": fingerprint(raw), **asdict(params)}
                     | ({"law_files": files} if files else {}),
                     lambda recs: with_sensor(tables(params, recs, raw, said), sensor), out,
                     "table", workers,
                     scheduler, progress,
                     None if announce is None else lambda todo, n: announce(est * (todo / n)),
                     force=force)
