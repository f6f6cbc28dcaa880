"""A comparison of control laws on one environment and start (``hyforce laws``).

Every law runs on the study scenario's ``[plant]``, ``[environment]``, ``[initial]`` x1, x2
and ``[run]`` (and ``[arm]`` with ``plant = "arm"``). Laws:

* ``hybrid``, ``discontinuous``, ``threshold``: the built-in laws with the scenario's gains
  (designed or given: the study scenario must be one of a built-in law);
* ``impedance``, ``guarded``, ``spott``: the shipped affine laws (``scenarios/law_*.toml``;
  their ``[controller]`` and start mode replace the scenario's; their coefficients are the
  nominal case's numbers, fd = 5 N, ke = 10 N/mm);
* a path to a TOML file: that file's ``[controller]`` (e.g. an affine law of your own); its
  other sections are not used (the notes list those that differ from the study scenario);
* ``affine``: the study scenario's own affine law (on an affine scenario the default laws are
  it and the three shipped affine laws).

Per run (units N, mm, s; true force fc, not the measurement; fd = the study scenario's):

* ``impact_velocity``: x2 at the first contact; ``peak_force``: max fc;
  ``overshoot``: max(0, peak_force - fd);
* ``bounces`` (trajectory.BOUNCE_DEFINITION), ``switches`` (controller jumps);
* ``false_detections``: jumps out of the law's start (approach) mode taken while x1 < 0;
* ``t_band``: the time from which |fc - fd| <= 5 % fd holds until the end (None: not in the
  band at the end); ``rms_after``: RMS of fc - fd from t_band on.

With ``sigma > 0``: ``runs`` seeded runs per law with that force noise [N] (sampled at
``noise.sample_time``, 1 ms if 0), seed ``montecarlo.run_seed(seed, 0, i)`` for run i, the
same for every law (common random numbers); the table gives means (``t_band`` and
``rms_after`` over the runs that reached the band, ``in_band`` the fraction that did).
With ``sigma = 0`` every law runs once with the scenario's own ``[noise]`` (its seed).
Either way the scenario's ``[sensor]`` stages act; the rows' ``sigma`` is the force noise
std that acted [N], laws.json's ``sensor`` (``sensing.describe_pipeline``) and a line of
laws.md and of the figure's title state the noise and every active stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.table import Table
from ..loop.run import PLANTS, RunResult, run
from ..scenario import Scenario, as_scenario, from_dict
from ..sim.sensing import describe_pipeline
from ..sim.trajectory import BOUNCE_DEFINITION, COLUMNS, false_detections, time_rms
from .lawset import LAW_NAMES, OWN, SHIPPED_LAWS, check_laws, notes, with_law
from .montecarlo import run_seed

__all__ = ["BAND", "LAW_NAMES", "SHIPPED_LAWS", "LawsParams", "LawsResult", "figure",
           "law_scenario", "metrics", "study", "title", "write"]
BAND = 0.05  #: the force band, a fraction of fd
METRICS = ("impact_velocity", "peak_force", "overshoot", "bounces", "switches",
           "false_detections", "t_band", "rms_after")
COLUMNS_OUT = ("law", "plant", "sigma", "runs", *METRICS, "in_band", "failed")


@dataclass(frozen=True)
class LawsParams:
    """What the study runs: law names (or TOML paths), the plant, force noise (``--noise``;
    0: the scenario's own ``[noise]``), runs, seed."""

    laws: tuple[str, ...] = LAW_NAMES
    plant: str | None = None
    sigma: float = 0.0
    runs: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        laws = check_laws(self.laws, "laws.laws")
        if self.plant is not None and self.plant not in PLANTS:
            raise InputError("laws.plant", f"must be one of {', '.join(PLANTS)}")
        if not (isinstance(self.sigma, int | float) and math.isfinite(self.sigma)
                and self.sigma >= 0):
            raise InputError("laws.sigma", f"must be a finite force noise std >= 0 [N], "
                                           f"got {self.sigma!r}")
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise InputError("laws.runs", f"must be a whole number >= 1, got {self.runs!r}")
        if self.sigma == 0 and self.runs != 1:
            raise InputError("laws.runs", "more than 1 only with a force noise (sigma > 0): "
                                          "a noise-free run is deterministic")
        object.__setattr__(self, "laws", laws)


def law_scenario(sc: Scenario, law: str) -> Scenario:
    """The study scenario ``sc`` with ``law``'s controller (see the module docstring)."""
    raw = with_law(sc.raw, law)  # a law file: loaded, its bad field refused in one line
    return from_dict(raw, name=f"{sc.name}_{Path(law).stem}", source_hash=sc.source_hash)


def metrics(res: RunResult, fd: float) -> dict[str, Any]:
    """The comparison's numbers of one run (module docstring), against the force ``fd`` [N]."""
    m, data = res.metrics, res.data
    t, x1 = data[:, COLUMNS.index("t")], data[:, COLUMNS.index("x1")]
    fc = data[:, COLUMNS.index("fc")]
    # a jump out of the start (approach) mode, into any other, while the true x1 < 0
    false = false_detections(res.jumps, t, x1, leaves=res.scenario.initial.q, enters=None)
    err = fc - fd
    out = np.abs(err) > BAND * fd
    t_band: float | None
    rms: float | None
    if len(out) == 0 or out[-1]:
        t_band, rms = None, None
    else:
        k = int(np.flatnonzero(out)[-1]) + 1 if out.any() else 0
        t_band = float(t[k])
        rms = time_rms(t[k:], err[k:])
    peak = float(np.max(fc)) if len(fc) else math.nan
    return {"impact_velocity": m.impact_velocity, "peak_force": peak,
            "overshoot": max(0.0, peak - fd), "bounces": m.bounces, "switches": m.switches,
            "false_detections": false, "t_band": t_band, "rms_after": rms,
            "termination": m.termination}


@dataclass(frozen=True)
class LawsResult:
    """The study: ``table`` (laws.csv: one row per law), ``markdown`` (laws.md), ``records``
    (every run's metrics), ``traces`` (each law's first run: t [s], fc [N]), ``sensor``
    (what shaped the measurement: ``sensing.describe_pipeline``)."""

    params: LawsParams
    scenario: str
    fd: float
    table: Table
    markdown: str
    records: dict[str, list[dict[str, Any]]]
    traces: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    sensor: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  #: what the study did not use (law files' other sections)

    def to_dict(self) -> dict[str, Any]:
        """laws.json: the parameters, the definitions, the rows and every run's metrics;
        ``noise_source``: "params" (``params.sigma`` > 0, seeded per run) or "scenario" (its
        own ``[noise]``); ``sensor``: the noise and stages that acted."""
        p = self.params
        return {"scenario": self.scenario, "fd": self.fd, "band": BAND,
                "params": {"laws": list(p.laws), "plant": p.plant, "sigma": p.sigma,
                           "runs": p.runs, "seed": p.seed},
                "noise_source": "params" if p.sigma > 0 else "scenario",
                "sensor": self.sensor, "bounce_definition": BOUNCE_DEFINITION,
                "definitions": __doc__, "rows": list(self.table), "runs": self.records} | (
                    {"notes": list(self.notes)} if self.notes else {})


def _mean(vals: list[Any]) -> float | None:
    v = [float(x) for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def study(scenario: Scenario | str | Path, params: LawsParams) -> LawsResult:
    """Run every law of ``params`` on ``scenario`` (module docstring); nothing is written."""
    sc = as_scenario(scenario)
    if sc.affine is not None and params.laws == LAW_NAMES:  # the built-in laws need gains
        params = LawsParams((OWN, *SHIPPED_LAWS), params.plant, params.sigma, params.runs,
                            params.seed)
    fd = sc.fd
    plant = params.plant or sc.plant.kind
    rows, records, traces = [], {}, {}
    sensor: dict[str, Any] = {}
    for law in params.laws:
        base = law_scenario(sc, law)
        recs = []
        for i in range(params.runs):
            s = base
            if params.sigma > 0:
                dt = sc.noise.sample_time if sc.noise.sample_time > 0 else 1e-3
                s = base.with_values(noise={"force_std": params.sigma, "sample_time": dt,
                                            "seed": run_seed(params.seed, 0, i)})
            res = run(s, plant=params.plant)
            recs.append(metrics(res, fd) | {"run": i, "seed": s.noise.seed})
            if i == 0:
                traces[law] = (res.t.copy(), res.fc.copy())
                # every law runs on the study scenario's [noise] and [sensor] (law_scenario
                # replaces only the controller): the first run says what acted
                sensor = sensor or describe_pipeline(s.noise, s.sensor, res.sample_time)
        label = Path(law).stem if law.endswith(".toml") else law
        records[label] = recs
        row: dict[str, Any] = {"law": label, "plant": plant, "sigma": sensor["force_std"],
                               "runs": params.runs}
        for k in METRICS:
            row[k] = _mean([r[k] for r in recs])
        row["in_band"] = float(np.mean([r["t_band"] is not None for r in recs]))
        row["failed"] = sum(r["termination"] in ("diverged", "zeno") for r in recs)
        rows.append(row)
    table = Table.from_records(COLUMNS_OUT, rows)
    said = tuple(notes(sc, params.laws, "laws.laws"))
    md = _markdown(rows, params, fd, sensor) + ("\n" + "".join(f"Note: {n}.\n" for n in said)
                                                if said else "")
    return LawsResult(params, sc.name, fd, table, md, records, traces, sensor, said)


def _f(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _markdown(rows: list[dict[str, Any]], p: LawsParams, fd: float,
              sensor: dict[str, Any]) -> str:
    mean = " (mean)" if p.runs > 1 else ""
    md = ["| law | impact [mm/s] | peak fc [N] | overshoot [N] | bounces | switches | "
          "false det. | t in band [s] | rms after [N] |" + (" in band |" if p.runs > 1 else ""),
          "|---" * (10 if p.runs > 1 else 9) + "|"]
    for r in rows:
        md.append(f"| {r['law']} | {_f(r['impact_velocity'], '.4g')} | "
                  f"{_f(r['peak_force'], '.4g')} | {_f(r['overshoot'], '.3g')} | "
                  f"{_f(r['bounces'], '.3g')} | {_f(r['switches'], '.4g')} | "
                  f"{_f(r['false_detections'], '.3g')} | {_f(r['t_band'], '.4g')} | "
                  f"{_f(r['rms_after'], '.3g')} |"
                  + (f" {r['in_band']:.3g} |" if p.runs > 1 else ""))
    if p.sigma > 0:
        noise = f"force noise sigma = {p.sigma:g} N, {p.runs} seeded runs per law{mean}"
    elif not sensor["ideal"]:
        noise = "one run per law with the scenario's [noise] and [sensor]"
    else:
        noise = "no noise, one run per law"
    md += ["", f"fd = {fd:g} N, band |fc - fd| <= {BAND * 100:g} % fd; {noise}; "
           f"{sensor['text']}. Bounce: "
           f"{BOUNCE_DEFINITION}. False detection: a jump out of the approach (start) mode "
           "while the true x1 < 0. t in band: from when the true fc stays in the band to the "
           "end ('-': not in it at the end); rms after: RMS of fc - fd from then on."]
    return "\n".join(md) + "\n"


def title(res: LawsResult) -> str:
    """laws.png's title: the scenario, ``--noise`` and the sensor line (what acted)."""
    p = res.params
    return (f"{res.scenario}: laws compared"
            + (f", sigma = {p.sigma:g} N (run 0)" if p.sigma > 0 else "")
            + (f"\n{res.sensor['text']}" if res.sensor else ""))


def figure(res: LawsResult, path: str | Path) -> Path:
    """The true force of each law's first run against t, with fd and the band -> PNG."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 5.0), dpi=130)
    ax = fig.subplots()
    fd = res.fd
    ax.axhspan(fd * (1 - BAND), fd * (1 + BAND), color="tab:green", alpha=0.15,
               label=f"|fc - fd| <= {BAND * 100:g} % fd")
    ax.axhline(fd, color="tab:green", ls=":", lw=1.0)
    styles = ("-", "--", "-.", ":")  # laws that take the same path stay visible
    for i, (law, (t, fc)) in enumerate(res.traces.items()):
        ax.plot(t, fc, lw=1.2, ls=styles[i % len(styles)], label=Path(law).stem)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("true contact force fc [N]")
    ax.set_title(title(res), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


FILES = ("laws.csv", "laws.md", "laws.json", "laws.png")  #: what ``write`` writes


def write(res: LawsResult, out: str | Path, *, force: bool = False) -> list[Path]:
    """``out/laws.csv``, ``laws.md``, ``laws.json``, ``laws.png``, each written whole beside
    the folder's other files (``outfolder.writing``: refused if it holds others' files,
    unless ``force``)."""
    from ..io.outfolder import writing
    from ..io.results import dumps

    out = Path(out)
    with writing(out, "laws.out", "laws", force=force) as tmp:
        (tmp / "laws.csv").write_text(res.table.to_csv())
        (tmp / "laws.md").write_text(res.markdown)
        (tmp / "laws.json").write_text(dumps(res.to_dict()) + "\n")
        figure(res, tmp / "laws.png")
    return [out / n for n in FILES]
