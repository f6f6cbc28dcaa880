"""A design made for Kelvin-Voigt on Hunt-Crossley surfaces (``hyforce contact-models``,
issue 23 item 4, on the reduced model). Units: N, mm, s.

Each study scenario is a Kelvin-Voigt design (the paper's nominal one, the robust one of
``robust_box.toml``, ...). Its controller is kept as designed (``design = "auto"``: the
belief ``design_ke, design_be`` pinned to the scenario's surface, so kf, x1d, gamma1,
gamma2 do not change) and pressed on Hunt-Crossley surfaces of the same static stiffness
``ke`` with each ``dissipation`` d [s/mm] (``fc = max(0, ke*x1*(1 + d*x2))``), beside its own
Kelvin-Voigt surface (the first row of each block), from three starts:

* ``scenario``: the scenario's ``[initial]`` (the paper's: 1 mm above, at rest);
* ``v*``: about 1 um above the surface on the position law's free flight that hits it at
  the design's maximum admissible impact velocity v* (Sec. V: the fastest impact the
  Kelvin-Voigt certificate admits);
* ``3v*``: the same at 3 v* (beyond the design).

Per run: the laws study's numbers (``laws.metrics``: impact velocity, peak force, overshoot,
bounces, switches, false detections, t in the 5 % band), the free-impact restitution of the
surface at that impact velocity (``HuntCrossley.restitution``), and Lemma 5.1 on the
surface's linearisation at the force equilibrium x1F = fd/ke, a Kelvin-Voigt surface of
damping ``be_lin = d*fd`` (``HuntCrossley.linearized_be``; at d = be/fd the linearisation is
the design's own surface):

* ``kf_ok``: the design's kf lies in Lemma 5.1's interval (k-, k+) for (ke, be_lin), i.e.
  Q_f > 0: V_F decreases near the equilibrium;
* ``cond13``: condition (13), a/c < 2 ke/be_lin (gamma1_max > 0);
* ``gamma1_ok``: gamma1 <= gamma1_max(ke, be_lin) (fc = gamma1 outside L(r_max));
* ``v_ok``: the impact velocity <= v*(ke, be_lin) (relative tolerance 1e-9);
* ``vf_decreasing`` (measured, not linearised): V_F = z^T P_f z of (ke, be_lin) never
  increases along the run while it is in force mode in contact (output rows).

None where be_lin = 0 (d = 0: no damping, no P_f). ``first_bounce`` per design and start:
the smallest and largest d of the grid with a bounce and, where bounces stop as d grows, the
boundary between the last d with a bounce and the next without, bisected (``REFINE`` halvings).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.contact import HuntCrossley
from ..core.design import kf_interval, level_set
from ..errors import InputError
from ..io.table import Table
from ..loop.run import RunResult, run
from ..reduced.flows import Flow
from ..scenario import Scenario, as_scenario
from ..sim.trajectory import BOUNCE_DEFINITION, COLUMNS
from .contact_hydro import hydro_row
from .contact_hydro import markdown as hydro_markdown
from .contact_map import hunt_crossley_variant, map_figure
from .laws import BAND, metrics

__all__ = ["DISSIPATION", "FILES", "MAP_FILE", "STARTS", "ContactModelsParams", "ContactModelsResult",
           "figure", "hunt_crossley_variant", "lemma_conditions", "study", "write"]

#: s/mm: from no damping (e = 1) to e ~ 0.08 at the nominal impact (2.55 mm/s); 0.03 and
#: 0.06 are the design's be/ke (0.03, read in s/mm) and be/fd (0.06: be_lin = be)
DISSIPATION: tuple[float, ...] = (0.0, 0.01, 0.03, 0.06, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
STARTS: tuple[str, ...] = ("scenario", "v*", "3v*")
REFINE = 10  #: halvings of the bounce boundary
_ABOVE = 1e-3  #: mm above the surface of the v* starts
COLUMNS_OUT = ("design", "start", "model", "dissipation", "restitution", "be_lin",
               "impact_velocity", "peak_force", "overshoot", "bounces", "switches",
               "false_detections", "t_band", "kf_ok", "cond13", "gamma1_ok", "v_ok",
               "vf_decreasing", "termination")


@dataclass(frozen=True)
class ContactModelsParams:
    """The dissipations [s/mm] (each finite, >= 0) and the starts (``STARTS``);
    ``hydroelastic``: the dissipations [s/mm] of hydroelastic plates on the Drake arm
    (:mod:`.contact_hydro`; none by default: ~80 s a run), each ``hydro_duration`` [s]."""

    dissipation: tuple[float, ...] = DISSIPATION
    starts: tuple[str, ...] = STARTS
    hydroelastic: tuple[float, ...] = ()
    hydro_duration: float = 2.0

    def __post_init__(self) -> None:
        ds = tuple(self.dissipation)
        if not ds:
            raise InputError("contact_models.dissipation", "needs at least one value [s/mm]")
        for d in ds:
            if isinstance(d, bool) or not isinstance(d, int | float) or not math.isfinite(d) \
                    or d < 0:
                raise InputError("contact_models.dissipation",
                                 f"each value must be a finite number >= 0 [s/mm], got {d!r}")
        bad = [s for s in self.starts if s not in STARTS]
        if bad or not self.starts:
            raise InputError("contact_models.starts", f"must be among {', '.join(STARTS)}, "
                                                      f"got {', '.join(bad) or 'none'}")
        object.__setattr__(self, "dissipation", tuple(sorted({float(d) for d in ds})))
        for d in self.hydroelastic:
            if isinstance(d, bool) or not isinstance(d, int | float) or not math.isfinite(d) \
                    or d < 0:
                raise InputError("contact_models.hydroelastic",
                                 f"each value must be a finite number >= 0 [s/mm], got {d!r}")
        object.__setattr__(self, "hydroelastic",
                           tuple(sorted({float(d) for d in self.hydroelastic})))
        if not (math.isfinite(self.hydro_duration) and self.hydro_duration > 0):
            raise InputError("contact_models.hydro_duration",
                             f"must be > 0 [s], got {self.hydro_duration!r}")
        object.__setattr__(self, "starts", tuple(self.starts))


def _v_star(sc: Scenario) -> float:
    des = sc.design if sc.design is not None else sc.robust
    if des is None:
        raise InputError("contact_models.scenario", f"{sc.name}: needs design = 'auto' or "
                                                    "'robust' (the starts use the design's v*)")
    return float(des.v_max)


def _start(sc: Scenario, start: str, v_star: float) -> Scenario:
    """The start ``start``: the scenario's, or about ``_ABOVE`` mm above the surface on the
    position law's free flight that hits it at exactly v* (3 v*): the closed-form flow
    (``flows.Flow``) run backwards from ``(0, k v*)``."""
    if start == "scenario":
        return sc
    v = (1.0 if start == "v*" else 3.0) * v_star
    c = sc.controller
    free = Flow(c.kp, c.kd, c.kp * sc.x1d)  # x1'' = -kp (x1 - x1d) - kd x2, per unit mass
    x1, x2 = free.at(0.0, v, -_ABOVE / v)
    return sc.replace(initial={"x1": float(x1), "x2": float(x2), "q": 0})


def _p2(sc: Scenario, ke: float, be: float) -> float:
    """P_f's second eigenvalue for the plant (ke, be): the scenario's p2; with design =
    "robust" the ratio its certificate gives that plant (as ``summary.design_view``)."""
    c, rob = sc.controller, sc.robust
    return c.p2 if rob is None else c.p1 / rob.plant_ratio(ke, be)


def lemma_conditions(sc: Scenario, ke: float, be: float, impact: float | None
                     ) -> dict[str, Any]:
    """Lemma 5.1 and Sec. V's conditions of ``sc``'s controller on the Kelvin-Voigt surface
    (ke [N/mm], be [N*s/mm]) (module docstring); all None for be = 0."""
    none = {"kf_range": None, "kf_ok": None, "cond13": None, "gamma1_max": None,
            "gamma1_ok": None, "v_star": None, "v_ok": None}
    if not be > 0.0:
        return none
    c, m = sc.controller, sc.plant.mass
    p1, p2 = c.p1, _p2(sc, ke, be)
    P, x1F, r_max, v_star = level_set(ke / m, be / m, sc.fd / m, p1, p2)
    a, cc = float(P[0, 0]), float(P[0, 1])
    try:
        lo, hi = kf_interval(P, ke / m, be / m)
    except InputError:
        lo = hi = math.nan
    n = np.array([ke / m, be / m])
    g1_max = m * (sc.fd / m - math.sqrt(r_max * float(n @ np.linalg.solve(P, n))))
    g1 = c.gamma1 if c.gamma1 is not None else c.gamma
    kf = float(c.kf)  # type: ignore[arg-type]
    return {"kf_range": None if math.isnan(lo) else [lo, hi],
            "kf_ok": bool(lo < kf < hi) if not math.isnan(lo) else False,
            "cond13": bool(a / cc < 2.0 * ke / be) if cc > 0 else False,
            "gamma1_max": g1_max, "gamma1_ok": None if g1 is None else bool(g1 <= g1_max),
            "v_star": v_star,
            "v_ok": None if impact is None else bool(impact <= v_star * (1 + 1e-9))}


def _vf_decreasing(res: RunResult, ke: float, be: float, p1: float, p2: float) -> bool | None:
    """V_F of (ke, be) never rises along the rows in force mode in contact (None: be = 0 or
    no such rows)."""
    if not be > 0.0:
        return None
    m = res.scenario.plant.mass
    P, x1F, _, _ = level_set(ke / m, be / m, res.scenario.fd / m, p1, p2)
    data = res.data
    q, x1 = data[:, COLUMNS.index("q")], data[:, COLUMNS.index("x1")]
    keep = (q == 1) & (x1 >= 0.0)
    if keep.sum() < 2:
        return None
    z1, z2 = x1[keep] - x1F, data[keep, COLUMNS.index("x2")]
    v = P[0, 0] * z1 * z1 + 2 * P[0, 1] * z1 * z2 + P[1, 1] * z2 * z2
    # consecutive rows of one force-mode stretch (a jump out and back starts a new one)
    idx = np.flatnonzero(keep)
    same = np.diff(idx) == 1
    rise = np.diff(v)[same]
    return bool(np.all(rise <= 1e-12 * max(float(v.max()), 1e-300)))


def _row(sc: Scenario, design: str, start: str, d: float | None) -> tuple[dict[str, Any],
                                                                            RunResult]:
    """One run: the design ``sc`` from ``start`` on Kelvin-Voigt (``d`` None) or on
    Hunt-Crossley ``d``."""
    v_star = _v_star(sc)
    base = sc if d is None else hunt_crossley_variant(sc, d)
    res = run(_start(base, start, v_star))
    m = metrics(res, sc.fd)
    ke = sc.environment.ke
    if d is None:
        be, e = sc.environment.be, None
    else:
        hc = HuntCrossley(ke, d)
        be = hc.linearized_be(sc.fd / ke)
        iv = m["impact_velocity"]
        e = hc.restitution(iv) if iv is not None and iv > 0 else None
    lem = lemma_conditions(sc, ke, be, m["impact_velocity"])
    row = {"design": design, "start": start,
           "model": "kelvin_voigt" if d is None else "hunt_crossley", "dissipation": d,
           "restitution": e, "be_lin": be, **{k: m[k] for k in (
               "impact_velocity", "peak_force", "overshoot", "bounces", "switches",
               "false_detections", "t_band")},
           "kf_ok": lem["kf_ok"], "cond13": lem["cond13"], "gamma1_ok": lem["gamma1_ok"],
           "v_ok": lem["v_ok"],
           "vf_decreasing": _vf_decreasing(res, ke, be, sc.controller.p1, _p2(sc, ke, be)),
           "termination": m["termination"]}
    return row | {"lemma": lem}, res


def _first_bounce(sc: Scenario, design: str, start: str, rows: list[dict[str, Any]]
                  ) -> dict[str, Any]:
    """Where bounces appear along d (module docstring)."""
    hc = [r for r in rows if r["model"] == "hunt_crossley"]
    bouncing = [r["dissipation"] for r in hc if r["bounces"]]
    out: dict[str, Any] = {"design": design, "start": start,
                           "min_d_bounce": min(bouncing) if bouncing else None,
                           "max_d_bounce": max(bouncing) if bouncing else None,
                           "boundary": None}
    if bouncing:
        above = [r["dissipation"] for r in hc if r["dissipation"] > max(bouncing)]
        if above:
            lo, hi = max(bouncing), min(above)
            for _ in range(REFINE):
                mid = 0.5 * (lo + hi)
                if _row(sc, design, start, mid)[0]["bounces"]:
                    lo = mid
                else:
                    hi = mid
            out["boundary"] = [lo, hi]
    return out


@dataclass(frozen=True)
class ContactModelsResult:
    """The study: ``table`` (one row per design, start and surface), ``bounce`` (per design
    and start: where bounces appear along d), ``markdown``, ``traces`` (t [s], fc [N] of each
    Hunt-Crossley run from the scenario's start, by (design, d))."""

    params: ContactModelsParams
    designs: tuple[str, ...]
    table: Table
    bounce: list[dict[str, Any]]
    markdown: str
    lemma: list[dict[str, Any]] = field(repr=False, default_factory=list)
    traces: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = field(
        repr=False, default_factory=dict)
    fd: dict[str, float] = field(default_factory=dict)
    #: the hydroelastic rows on the Drake arm (contact_hydro.COLUMNS_HYDRO; [] without)
    hydro: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """contact_models.json: parameters, definitions, rows, the bounce boundaries and each
        row's Lemma 5.1 numbers."""
        return {"designs": list(self.designs), "fd": self.fd,
                "params": {"dissipation": list(self.params.dissipation),
                           "starts": list(self.params.starts),
                           "hydroelastic": list(self.params.hydroelastic),
                           "hydro_duration": self.params.hydro_duration},
                "band": BAND, "bounce_definition": BOUNCE_DEFINITION, "definitions": __doc__,
                "rows": list(self.table), "bounce": self.bounce, "lemma": self.lemma,
                "hydroelastic": self.hydro}


def study(scenarios: Sequence[Scenario | str | Path], params: ContactModelsParams | None = None
          ) -> ContactModelsResult:
    """Run every design of ``scenarios`` on its Kelvin-Voigt surface and on Hunt-Crossley
    surfaces of each dissipation, from each start; nothing is written."""
    p = params or ContactModelsParams()
    if not scenarios:
        raise InputError("contact_models.scenario", "needs at least one scenario")
    rows: list[dict[str, Any]] = []
    lemma: list[dict[str, Any]] = []
    bounce: list[dict[str, Any]] = []
    traces: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
    hydro: list[dict[str, Any]] = []
    names: list[str] = []
    fds: dict[str, float] = {}
    for item in scenarios:
        sc = as_scenario(item)
        if sc.environment.model != "kelvin_voigt" or sc.plant.kind != "reduced" \
                or sc.affine is not None:
            raise InputError("contact_models.scenario",
                             f"{sc.name}: must be a reduced Kelvin-Voigt scenario of a built-in "
                             f"law (environment.model = 'kelvin_voigt', plant.kind = "
                             f"'reduced')")
        name = sc.name
        names.append(name)
        fds[name] = sc.fd
        for start in p.starts:
            block: list[dict[str, Any]] = []
            for d in (None, *p.dissipation):
                row, res = _row(sc, name, start, d)
                lemma.append({k: row[k] for k in ("design", "start", "model", "dissipation")}
                             | row.pop("lemma"))
                block.append(row)
                if start == "scenario" and d is not None:
                    traces[(name, d)] = (res.t.copy(), res.fc.copy())
            rows += block
            bounce.append(_first_bounce(sc, name, start, block))
            hydro += [hydro_row(sc, _start(sc, start, _v_star(sc)), name, start, d,
                                p.hydro_duration, lemma_conditions) for d in p.hydroelastic]
    table = Table.from_records(COLUMNS_OUT, rows)
    md = _markdown(rows, bounce, fds) + hydro_markdown(hydro, _f)
    return ContactModelsResult(p, tuple(names), table, bounce, md, lemma, traces, fds, hydro)


def _f(v: Any, fmt: str) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    return format(v, fmt)


def _markdown(rows: list[dict[str, Any]], bounce: list[dict[str, Any]],
              fds: dict[str, float]) -> str:
    md = ["| design | start | surface | e | be_lin [N s/mm] | impact [mm/s] | peak fc [N] | "
          "overshoot [N] | bounces | switches | false det. | t in band [s] | kf in (k-, k+) | "
          "(13) | gamma1 <= max | impact <= v* | V_F decreasing |",
          "|---" * 17 + "|"]
    for r in rows:
        surface = ("Kelvin-Voigt" if r["model"] == "kelvin_voigt"
                   else f"HC d = {r['dissipation']:g}")
        md.append(f"| {r['design']} | {r['start']} | {surface} | {_f(r['restitution'], '.3f')} | "
                  f"{_f(r['be_lin'], '.3g')} | {_f(r['impact_velocity'], '.4g')} | "
                  f"{_f(r['peak_force'], '.4g')} | {_f(r['overshoot'], '.3g')} | "
                  f"{r['bounces']} | {r['switches']} | {r['false_detections']} | "
                  f"{_f(r['t_band'], '.3g')} | {_f(r['kf_ok'], '')} | {_f(r['cond13'], '')} | "
                  f"{_f(r['gamma1_ok'], '')} | {_f(r['v_ok'], '')} | "
                  f"{_f(r['vf_decreasing'], '')} |")
    md += ["", "Where bounces appear along the dissipation d [s/mm]:", ""]
    for b in bounce:
        if b["max_d_bounce"] is None:
            text = "no bounce at any d of the grid"
        else:
            text = (f"bounces for d in [{b['min_d_bounce']:g}, {b['max_d_bounce']:g}] of the "
                    "grid")
            if b["boundary"] is not None:
                lo, hi = b["boundary"]
                text += f"; the last bounce between d = {lo:.4g} and {hi:.4g}"
        md.append(f"* {b['design']}, start {b['start']}: {text}")
    fd = ", ".join(f"{k}: fd = {v:g} N" for k, v in fds.items())
    md += ["", f"{fd}; band |fc - fd| <= {BAND * 100:g} % fd. e: the surface's free-impact "
           "restitution at the run's impact velocity. be_lin = d*fd: the Hunt-Crossley "
           "surface's damping at x1F = fd/ke (the Lemma 5.1 columns are for the Kelvin-Voigt "
           f"surface (ke, be_lin)). Bounce: {BOUNCE_DEFINITION}. False detection: a jump out of "
           "position mode while the true x1 < 0. t in band: from when the true fc stays in the "
           "band to the end ('-': not in it at the end of the run)."]
    return "\n".join(md) + "\n"


def figure(res: ContactModelsResult, path: str | Path) -> Path:
    """Overshoot, time into the band and bounces against d (symlog axis), one line per
    design and start, the Kelvin-Voigt runs as dotted horizontal lines -> PNG."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.2), dpi=130)
    axes = fig.subplots(1, 3)
    rows = list(res.table)
    keys = [(r["design"], r["start"]) for r in rows if r["model"] == "kelvin_voigt"]
    styles = ("-", "--", ":", "-.")
    for i, (design, start) in enumerate(keys):
        sel = [r for r in rows if r["design"] == design and r["start"] == start]
        hc = [r for r in sel if r["model"] == "hunt_crossley"]
        kv = next(r for r in sel if r["model"] == "kelvin_voigt")
        d = [r["dissipation"] for r in hc]
        color = f"C{res.designs.index(design) * len(res.params.starts) + i % len(res.params.starts)}"
        label = f"{design}, {start}"
        for ax, key in zip(axes, ("overshoot", "t_band", "bounces"), strict=True):
            y = [math.nan if r[key] is None else r[key] for r in hc]
            ax.plot(d, y, ls=styles[res.designs.index(design) % len(styles)], marker="o",
                    ms=3, color=color, label=label)
            if kv[key] is not None:
                ax.axhline(kv[key], color=color, ls=":", lw=0.8)
    titles = ("overshoot max(fc) - fd [N]", "time into the 5 % band [s]", "bounces")
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xscale("symlog", linthresh=0.01)
        ax.set_xlim(left=0.0)
        ax.set_xlabel("Hunt-Crossley dissipation d [s/mm]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Kelvin-Voigt designs on Hunt-Crossley surfaces of the same ke "
                 "(dotted: the design's own Kelvin-Voigt surface)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


FILES = ("contact_models.csv", "contact_models.md", "contact_models.json",
         "contact_models.png")  #: what ``write`` writes
MAP_FILE = "contact_models_map.png"  #: and with a no-bounce map (``contact_map``)


def write(res: ContactModelsResult, out: str | Path, *, force: bool = False,
          maps: Any = None) -> list[Path]:
    """``out/contact_models.{csv,md,json,png}`` (with ``maps``, a list of
    ``contact_map.MapResult``: their tables appended to the .md, their data under the
    .json's ``maps``, their panels in ``contact_models_map.png``, one row per design), each
    written whole beside the folder's other files (``outfolder.writing``: refused if it
    holds others' files, unless ``force``)."""
    from ..io.outfolder import writing
    from ..io.results import dumps

    out = Path(out)
    maps = list(maps or [])
    doc = res.to_dict() | ({"maps": [m.to_dict() for m in maps]} if maps else {})
    with writing(out, "contact_models.out", "contact-models", force=force) as tmp:
        (tmp / "contact_models.csv").write_text(res.table.to_csv())
        (tmp / "contact_models.md").write_text(res.markdown + "".join(
            "\n" + m.markdown() for m in maps))
        (tmp / "contact_models.json").write_text(dumps(doc) + "\n")
        figure(res, tmp / "contact_models.png")
        if maps:
            map_figure(maps, tmp / MAP_FILE)
    return [out / n for n in FILES] + ([out / MAP_FILE] if maps else [])
