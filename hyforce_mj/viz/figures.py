"""Paper figures (matplotlib, PNG, 130 dpi) and the docs gallery (``hyforce figures``).

* Fig. 7: ``plots.phase_portrait`` of the nominal run (reused as is);
* Fig. 8: phase portraits for ke = 5, 10, 25, 50 N/mm on one plot (each ke re-designed as in
  sweep.py: kf, x1d, gamma1, gamma2 from the design rule), with each design's fc = gamma2 line
  and force equilibrium (fd/ke, 0) in the trajectory's colour, and an impact faster than the
  design's v* named in the legend; axes not normalised (mm, mm/s);
* Fig. 9: the shipped noise set ``scenarios/fig9_sigma*.toml`` (their ``[noise]`` sections:
  sigma = 0.01, 0.5, 1, 2 N, 1 ms sensor, seeds 1-4; the one source of these numbers, also
  quoted by the README) with the noise-free trajectory dashed
  (``plots.phase_portrait(dashed_first=True)``); a run that hits faster than v* says so;
* ``sweep_plot``: the no-bounce boundaries |x0| [mm] per law vs ke (log-log) from a table.csv;
  a case with no clean start at all (e.g. ``none:zeno``) is marked at the bottom, not dropped.
"""

from __future__ import annotations

import copy
import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from ..core.paper import PAPER
from ..errors import InputError
from ..io.results import read_trajectory
from ..loop.run import RunResult, run
from ..loop.summary import design_view
from ..scenario import SHIPPED, Scenario, from_dict, load, resolve
from ..sim.sensing import describe_pipeline
from .plots import phase_portrait, time_series

NOMINAL = SHIPPED / "paper_nominal.toml"
KES = (5.0, 10.0, 25.0, 50.0)  #: Fig. 8 stiffnesses [N/mm]
SIGMAS = (0.01, 0.5, 1.0, 2.0)  #: Fig. 9 force-noise standard deviations [N]
DPI = 130


def redesign(sc: Scenario, ke: float) -> Scenario:
    """``sc`` at stiffness ke [N/mm] with kf, x1d, gamma1, gamma2 re-designed (design = auto)."""
    raw = copy.deepcopy(sc.raw)
    for k in ("kf", "x1d", "gamma1", "gamma2", "gamma"):
        raw.setdefault("controller", {}).pop(k, None)
    raw["controller"]["design"] = "auto"
    raw.setdefault("environment", {})["ke"] = float(ke)
    return from_dict(raw, name=f"{sc.name}_ke{ke:g}", source_hash=sc.source_hash)


def _impact(res: RunResult) -> tuple[float, float] | None:
    v = res.metrics.impact_velocity
    return (0.0, float(v)) if v is not None else None


def fig7(sc: Scenario, path: str | Path) -> tuple[Path, RunResult]:
    """Fig. 7: the scenario's phase portrait (level sets, gamma lines, equilibria, impact)."""
    res = run(sc)
    p = phase_portrait([(res.solution.data, sc.name)], design_view(sc), path,
                       f"Fig. 7: {sc.name} (ke = {sc.environment.ke:g} N/mm)", _impact(res))
    return p, res


def fig8(sc: Scenario, path: str | Path, kes: tuple[float, ...] = KES) -> tuple[Path, dict[float, Any]]:
    """Fig. 8: one trajectory per stiffness ke [N/mm]; returns the path and ke -> Line2D."""
    fig = Figure(figsize=(7.5, 5.5), dpi=DPI)
    ax = fig.subplots()
    lines: dict[float, Any] = {}
    xs: list[np.ndarray] = []
    for i, ke in enumerate(kes):
        s = redesign(sc, ke)
        res = run(s)
        d = res.solution.data
        col = f"C{i}"
        des = design_view(s)
        vmax, iv = des.get("v_max", np.nan), res.metrics.impact_velocity
        fast = f", impact {iv:.3g} mm/s > v*" if iv is not None and iv > vmax else ""
        (lines[ke],) = ax.plot(d[:, 2], d[:, 3], color=col, lw=1.4,
                               label=f"ke = {ke:g} N/mm (v* = {vmax:.3g} mm/s{fast})")
        ax.plot(des["x1F"], 0.0, "*", color=col, mec="k", ms=11)
        xx = np.linspace(0.0, max(float(d[:, 2].max()), des["x1F"]) * 1.1, 50)
        ax.plot(xx, (des["gamma2"] - ke * xx) / des["be"], color=col, ls="--", lw=0.9)
        xs.append(d[:, 2:4])
    allv = np.concatenate(xs)
    ax.set_ylim(allv[:, 1].min() - 0.15 * np.ptp(allv[:, 1]), allv[:, 1].max() + 0.15 * np.ptp(allv[:, 1]))
    ax.axvline(0.0, color="k", lw=0.8)
    ax.plot([], [], "*", color="0.6", mec="k", ms=11,
            label=r"force equilibrium $(f_d/k_e, 0)$, in its ke's colour")
    ax.plot([], [], "--", color="0.6", lw=0.9,
            label=r"switching line $f_c = \gamma_2$, in its ke's colour")
    ax.set_xlabel(r"$x_1$ penetration [mm]")
    ax.set_ylabel(r"$x_2$ velocity [mm/s]")
    ax.set_title(f"Fig. 8: stiffness ke = {', '.join(f'{k:g}' for k in kes)} N/mm, "
                 f"fd = {sc.fd:g} N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    return Path(path), lines


NOISE_SET = tuple(SHIPPED / f"fig9_sigma{t}.toml" for t in ("0p01", "0p5", "1p0", "2p0"))
"""The Fig. 9 noise set: shipped scenarios whose ``[noise]`` sections are the one source of
the figure's noise (sigma, sample time, seed)."""


def noise_set() -> dict[float, dict[str, Any]]:
    """sigma [N] -> the ``[noise]`` section of its shipped ``fig9_sigma*.toml``."""
    out: dict[float, dict[str, Any]] = {}
    for f in NOISE_SET:
        n = load(f).noise
        out[float(n.force_std)] = {"force_std": float(n.force_std), "sample_time": n.sample_time,
                                   "seed": n.seed}
    return out


def noisy(sc: Scenario, sigma: float, sample_time: float = 1e-3, seed: int | None = None) -> Scenario:
    """``sc`` with Gaussian force-measurement noise sigma [N], sampled every sample_time [s];
    ``seed`` None: the shipped noise set's seed for that sigma (:func:`noise_set`), else 1."""
    if seed is None:
        seed = int(noise_set().get(float(sigma), {}).get("seed", 1))
    return sc.with_values(noise={"force_std": float(sigma), "sample_time": sample_time, "seed": seed})


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 'es' if word.endswith('h') else 's'}"


def fig9(sc: Scenario, path: str | Path, sigmas: tuple[float, ...] | None = None,
         seed: int | None = None) -> tuple[Path, list[RunResult]]:
    """Fig. 9: noise-free (dashed) and noisy trajectories; returns the path and the runs.
    The noise of each sigma is the shipped noise set's (:func:`noise_set`; ``sigmas`` None:
    all of it); ``seed`` overrides its seeds. Runs that hit faster than v* say so."""
    shipped = noise_set()
    sigmas = tuple(shipped) if sigmas is None else sigmas
    noise = [dict(shipped.get(float(s), {"force_std": float(s), "sample_time": 1e-3, "seed": 1}))
             for s in sigmas]
    if seed is not None:
        for n in noise:
            n["seed"] = seed
    runs = [run(sc)] + [run(sc.with_values(noise=n)) for n in noise]
    des = design_view(sc)
    vmax = des.get("v_max")
    # a scenario's own noise and [sensor] stages act too: said, never "no noise" where some did
    own = describe_pipeline(sc.noise, sc.sensor, runs[0].sample_time)
    labels = ["no noise" if own["ideal"] else own["text"].removeprefix("sensor: ")]
    rest = describe_pipeline(sc.noise, sc.sensor, runs[-1].sample_time if noise else 0.0,
                             force_std=0.0)
    extra = "" if rest["ideal"] else ("\nin every run: " + rest["text"].removeprefix("sensor: ")
                                      .replace("noise-free, ", ""))
    for s, r in zip(sigmas, runs[1:], strict=True):
        iv = r.metrics.impact_velocity
        fast = (f"; impact {iv:.3g} mm/s > v*" if vmax is not None and iv is not None
                and iv > vmax else "")
        labels.append(rf"$\sigma$ = {s:g} N ({_plural(r.metrics.switches, 'switch')}{fast})")
    from cycler import cycler

    colours = ["k", "tab:orange", "tab:purple", "tab:red", "tab:brown", "tab:cyan"]  # no green:
    with matplotlib.rc_context({"axes.prop_cycle": cycler(color=colours)}):  # V_F = r_max is green
        p = phase_portrait([(r.solution.data, lab) for r, lab in zip(runs, labels, strict=True)],
                           des, path, f"Fig. 9: force noise ({sc.name}; noise of fig9_sigma*.toml)"
                           + extra,
                           dashed_first=True)
    return p, runs


BoundaryColumns = dict[str, tuple[np.ndarray, np.ndarray]]


def boundaries(table: str | Path) -> tuple[np.ndarray, BoundaryColumns]:
    """``(ke, {law: (x0, is_bound)})`` [N/mm, mm] from a sweep's table.csv. With the
    ``x0_<law>_status`` columns (sweep.X0_STATUS) beyond_cap / beyond_reach are bounds and
    empty cells NaN; without them (tables of versions before the status columns) ``<-1000.0``
    is a bound and ``none:..`` NaN."""
    need = ("ke", "x0_hybrid", "x0_discontinuous", "x0_threshold")
    try:
        with open(table, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise InputError("figures.sweep", f"no such file: {table}") from None
    missing = [c for c in need if not rows or c not in rows[0]]
    if missing:
        raise InputError("figures.sweep", f"{table} lacks columns {', '.join(missing)}")

    def cell(text: str | None, status: str | None) -> tuple[float, bool]:
        text = (text or "").strip()
        if status is None and text.startswith("<"):
            return float(text[1:]), True
        try:
            return float(text), status in ("beyond_cap", "beyond_reach")
        except ValueError:
            return math.nan, False

    out: BoundaryColumns = {}
    for law in ("hybrid", "discontinuous", "threshold"):
        name = f"x0_{law}"
        vals = [cell(r[name], r.get(f"{name}_status")) for r in rows]
        out[law] = np.array([v for v, _ in vals]), np.array([b for _, b in vals], dtype=bool)
    return np.array([float(r["ke"]) for r in rows]), out


def _reasons(table: str | Path) -> dict[tuple[str, float], str]:
    """(law, ke) -> why a table.csv cell has no boundary: its ``x0_<law>_status`` (e.g.
    "zeno"), or the reason of an older table's ``none:zeno`` text."""
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[tuple[str, float], str] = {}
    for r in rows:
        for law in ("hybrid", "discontinuous", "threshold"):
            text = (r.get(f"x0_{law}") or "").strip()
            status = (r.get(f"x0_{law}_status") or "").strip()
            if status and status not in ("ok", "beyond_cap", "beyond_reach"):
                out[(law, float(r["ke"]))] = status
            elif text.startswith("none"):
                out[(law, float(r["ke"]))] = text.partition(":")[2] or "none"
    return out


def sweep_plot(table: str | Path, path: str | Path) -> Path:
    """No-bounce boundaries |x0| [mm] per law vs ke [N/mm] (log-log) from sweep's table.csv
    (:func:`boundaries`; a bound is drawn as an open triangle at the bound)."""
    ke, cols = boundaries(table)
    order = np.argsort(ke)
    fig = Figure(figsize=(7.0, 4.8), dpi=DPI)
    ax = fig.subplots()
    missing: list[tuple[str, np.ndarray, str]] = []
    for law, mk in (("hybrid", "o-"), ("discontinuous", "s-"), ("threshold", "^-")):
        x0, bound = cols[law]
        line, = ax.plot(ke[order], np.abs(x0)[order], mk, ms=5, label=f"{law} (simulated)")
        if bound.any():  # no bounce found up to the cap: an arrow up at the cap
            ax.plot(ke[bound], np.abs(x0[bound]), "^", ms=11, mfc="none",
                    mec=line.get_color(), label=f"{law}: none up to the cap")
        if np.isnan(x0).any():
            missing.append((law, ke[np.isnan(x0)], to_hex(line.get_color())))
    pk = np.array(sorted(PAPER))
    ax.plot(pk, [abs(PAPER[k][3]) for k in pk], "o", mfc="none", mec="k", label="hybrid (paper Table I)")
    ax.plot(pk, [abs(PAPER[k][4]) for k in pk], "s", mfc="none", mec="0.5",
            label="discontinuous (paper Table I)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    reasons = _reasons(table)
    for law, kes, col in missing:  # no clean start at all: marked on the bottom edge
        why = ", ".join(sorted({reasons.get((law, float(k)), "none") for k in kes}))
        ax.plot(kes, np.full(len(kes), 0.03), "X", ms=10, color=col, mec="k",
                transform=ax.get_xaxis_transform(), clip_on=False,
                label=f"{law}: no clean start ({why}) at ke = {', '.join(f'{k:g}' for k in kes)}")
    ax.set_xlabel(r"environment stiffness $k_e$ [N/mm]")
    ax.set_ylabel(r"farthest start without bounce $|x_1(0)|$ [mm]")
    ax.set_title("No-bounce boundary vs stiffness (x2(0) = 0, q(0) = 0)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def from_runs(folders: list[str | Path], path: str | Path, title: str = "") -> Path:
    """One phase portrait of saved run folders (summary.json + trajectory.csv); the first
    folder's design is drawn, one trajectory per folder (labelled by its folder name)."""
    from .runfolder import _affine_law, _contact

    runs, designs, laws = [], [], []
    for f in map(Path, folders):
        sj, tc = f / "summary.json", f / "trajectory.csv"
        if not (sj.is_file() and tc.is_file()):
            raise InputError("figures.runs", f"{f} is not a result folder (summary.json, "
                                             "trajectory.csv)")
        summary = json.loads(sj.read_text())
        designs.append(summary.get("design"))
        law = _affine_law(summary)  # an affine law: drawn as itself (its guards, equilibria)
        laws.append((law.to_tables() if law is not None else None, law, _contact(summary)))
        runs.append((read_trajectory(tc), f.name))
    des = designs[0] if designs and all(same_design(designs[0], d) for d in designs) else None
    if des is not None and any(a[0] != laws[0][0] for a in laws):
        des = None  # affine laws of other modes or guards: nothing in common to draw
    title = title or "saved runs"
    if des is None and len(designs) > 1:
        title += " (different designs: no level sets or switching lines drawn)"
    _, law, contact = laws[0] if laws else (None, None, "bilateral")
    return phase_portrait(runs, des, path, title, law=law if des is not None else None,
                          contact=contact)


def same_design(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool:
    """Whether two design views draw the same level sets and lines (ke, be, fd, gammas,
    x1d, kp, law; relative 1e-12)."""
    if a is None or b is None:
        return a is b
    for k in ("ke", "be", "fd", "gamma1", "gamma2", "x1d", "kp", "xP", "r_max"):
        x, y = a.get(k), b.get(k)
        if (x is None) != (y is None) or (x is not None and abs(x - y) > 1e-12 * max(abs(x), 1)):
            return False
    return a.get("law") == b.get("law")


def gallery(out: str | Path, scenario: str | Path = NOMINAL, sweep: str | Path | None = None,
            progress: Callable[[int, int], None] | None = None, *, force: bool = False
            ) -> list[Path]:
    """fig7.png, fig8.png, fig9.png, timeseries.png (and sweep.png) in ``out`` (reduced plant),
    each whole, beside the folder's other files (``outfolder.writing``: others' files there
    need ``force``); ``progress(done, total)`` after each figure."""
    from ..io.outfolder import claim, writing

    if not resolve(scenario).is_file():
        raise InputError("figures.scenario", f"no such file: {scenario}")
    names = ["fig7.png", "fig8.png", "fig9.png", "timeseries.png"] + (["sweep.png"] if sweep else [])
    claim(out, "figures.out", force=force, names=names)  # before any work
    sc = load(scenario)
    if sc.plant.kind != "reduced":
        sc = sc.with_values(plant={"kind": "reduced"})
    with writing(out, "figures.out", "figures", force=force) as d:
        names = [p.name for p in _gallery(d, sc, sweep, progress)]
    return [Path(out) / n for n in names]


def _gallery(d: Path, sc: Scenario, sweep: str | Path | None,
             progress: Callable[[int, int], None] | None) -> list[Path]:
    total = 5 if sweep is not None else 4
    report = progress or (lambda done, total: None)
    report(0, total)
    p7, res = fig7(sc, d / "fig7.png")
    paths = [p7]
    report(1, total)
    jobs: list[Callable[[], Path]] = [
        lambda: fig8(sc, d / "fig8.png")[0], lambda: fig9(sc, d / "fig9.png")[0],
        lambda: time_series(res.solution.data, design_view(sc), d / "timeseries.png",
                            f"{sc.name}: time series")]
    if sweep is not None:
        jobs.append(lambda: sweep_plot(sweep, d / "sweep.png"))
    for job in jobs:
        paths.append(job())
        report(len(paths), total)
    return paths
