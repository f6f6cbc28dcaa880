"""Figures of runs (PNG; matplotlib ``Figure`` objects: no pyplot state, no backend chosen):
phase portraits (paper Figs. 7-9), time series and the no-bounce (basin) maps.

The phase portrait draws the trajectory in (x1 [mm], x2 [mm/s]) with arcs coloured by mode q
(:mod:`~hyforce_mj.viz.colours`), the impact point, and the law: the built-in laws' design
(level sets of V_F and V_P, the gamma lines, the equilibria:
:func:`~hyforce_mj.viz.design_drawing.draw_design`) or an affine law as itself (its guards
and its modes' own equilibria: :func:`~hyforce_mj.viz.affine_drawing.draw_affine`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..core.affine import AffineController
from ..sim.trajectory import COLUMNS
from .affine_drawing import _GUARD_STYLES, affine_equilibria, draw_affine, force_thresholds
from .colours import _mode_arcs, mode_colours
from .design_drawing import design_limits, draw_design, uses_force_thresholds


def _col(data: np.ndarray, name: str) -> np.ndarray:
    return data[:, COLUMNS.index(name)]


def _span(lo: float, hi: float, floor: float, pad: float) -> tuple[float, float]:
    """Axis limits around [lo, hi]: ``pad`` of the span each side, the span at least
    ``floor`` (a run that barely moved, e.g. stopped at its first samples, would otherwise
    get limits 1e-9 apart: unreadable ticks and matplotlib's "Tight layout not applied")."""
    mid, half = 0.5 * (lo + hi), 0.5 * max(hi - lo, floor)
    return mid - half * (1 + 2 * pad), mid + half * (1 + 2 * pad)


def phase_portrait(runs: list[tuple[np.ndarray, str]], des: dict[str, Any] | None,
                   path: str | Path, title: str = "", impact: tuple[float, float] | None = None,
                   dashed_first: bool = False, modes: Sequence[str] | None = None,
                   law: AffineController | None = None, contact: str = "bilateral") -> Path:
    """Phase portrait of one or more trajectories (data arrays with labels) -> PNG
    (:func:`phase_figure`, saved to ``path``)."""
    fig = phase_figure(runs, des, title, impact, dashed_first, modes, law, contact)
    fig.savefig(path)
    return Path(path)


def phase_figure(runs: list[tuple[np.ndarray, str]], des: dict[str, Any] | None,
                 title: str = "", impact: tuple[float, float] | None = None,
                 dashed_first: bool = False, modes: Sequence[str] | None = None,
                 law: AffineController | None = None, contact: str = "bilateral") -> Figure:
    """The phase portrait's figure. ``modes``: the law's mode names (legend and colours of a
    single trajectory's arcs); ``law``: an affine law, drawn by :func:`draw_affine` (its
    guards and its own equilibria, on the surface ``des["ke"], des["be"]`` with
    ``contact``) instead of ``draw_design``."""
    fig = Figure(figsize=(7.5, 5.5), dpi=130)
    ax = fig.subplots()
    allx = np.concatenate([_col(d, "x1") for d, _ in runs])
    ally = np.concatenate([_col(d, "x2") for d, _ in runs])
    if len(allx) == 0:
        allx = ally = np.zeros(1)
    xlim = _span(float(allx.min()), float(allx.max()), 0.02, 0.08)  # mm
    ylim = _span(float(ally.min()), float(ally.max()), 0.2, 0.12)  # mm/s
    if law is not None and des is not None:
        # the equilibria on the canvas when they are near it (within one span each side)
        w = xlim[1] - xlim[0]
        eq = [e.x1 for e in affine_equilibria(law, des["ke"], des["be"], contact)
              if e.x1 is not None and xlim[0] - w <= e.x1 <= xlim[1] + w]
        if eq:
            xlim = (min(xlim[0], min(eq) - 0.04 * w), max(xlim[1], max(eq) + 0.04 * w))
            h = ylim[1] - ylim[0]
            ylim = (min(ylim[0], -0.05 * h), max(ylim[1], 0.05 * h))
        draw_affine(ax, law, des["ke"], des["be"], contact, xlim, ylim, des.get("x1d"))
    elif des is not None:
        xlim, ylim = design_limits(des, xlim, ylim)
        d0 = runs[0][0]
        start = (float(_col(d0, "x1")[0]), float(_col(d0, "x2")[0])) if len(d0) else None
        draw_design(ax, des, xlim, ylim, start=start)
    else:
        ax.axvline(0.0, color="k", lw=0.8, label="surface x1 = 0")
    for i, (d, lab) in enumerate(runs):
        if len(runs) == 1:
            _mode_arcs(ax, _col(d, "x1"), _col(d, "x2"), _col(d, "q"), modes)
        else:
            style = "--" if dashed_first and i == 0 else "-"
            ax.plot(_col(d, "x1"), _col(d, "x2"), ls=style, lw=1.3, label=lab)
    if impact is not None:
        ax.plot(*impact, "o", mfc="none", mec="k", ms=8, label=f"impact ({impact[1]:.3g} mm/s)")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(r"$x_1$ penetration [mm]")
    ax.set_ylabel(r"$x_2$ velocity [mm/s]")
    ax.set_title(title or "phase portrait")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def time_series(data: np.ndarray, des: dict[str, Any] | None, path: str | Path,
                title: str = "", modes: list[str] | None = None,
                law: AffineController | None = None) -> Path:
    """x1, fc (true and measured) and q against t -> PNG (gamma lines only for the laws
    that switch on the force; ``modes``: the mode names of an affine law, for the q axis;
    ``law``: an affine law, whose force thresholds (:func:`force_thresholds`) are drawn)."""
    t = _col(data, "t")
    fig = Figure(figsize=(7.5, 6.5), dpi=130)
    axs = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [2, 2, 1]})
    axs[0].plot(t, _col(data, "x1"), color="k", lw=1.2)
    axs[0].axhline(0.0, color="0.5", lw=0.8)
    axs[0].set_ylabel(r"$x_1$ [mm]")
    fm, fc = _col(data, "fm"), _col(data, "fc")
    if not np.array_equal(fm, fc):
        axs[1].plot(t, fm, color="0.7", lw=0.6, label="measured $f_m$")
    axs[1].plot(t, fc, color="k", lw=1.2, label="contact force $f_c$")
    if des is not None:
        axs[1].axhline(des["fd"], color="tab:green", ls=":", label=r"$f_d$")
        if uses_force_thresholds(des):
            axs[1].axhline(des["gamma1"], color="0.3", ls="--", lw=0.9, label=r"$\gamma_1$")
            axs[1].axhline(des["gamma2"], color="0.3", ls="-.", lw=0.9, label=r"$\gamma_2$")
    if law is not None:
        cols = mode_colours(law.modes)
        for i, (level, target, lab) in enumerate(force_thresholds(law)):
            axs[1].axhline(level, color=cols[target], lw=0.9, label=lab,
                           ls=_GUARD_STYLES[i % len(_GUARD_STYLES)])
    axs[1].set_ylabel("force [N]")
    axs[1].legend(fontsize=7, loc="best")
    axs[2].step(t, _col(data, "q"), where="post", color="tab:red")
    qmax = int(np.nanmax(_col(data, "q"))) if len(data) else 1
    if modes:
        axs[2].set_yticks(list(range(len(modes))), modes)
    elif qmax <= 1:
        axs[2].set_yticks([0, 1], ["position", "force"])
    else:
        axs[2].set_yticks(list(range(qmax + 1)))
        axs[2].set_ylabel("mode q")
    axs[2].set_xlabel("t [s]")
    for a in axs:
        a.grid(alpha=0.3)
    axs[0].set_title(title or "time series")
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


#: status -> colour of the basin maps (hyforce_mj.studies.basin_start.STATUS)
STATUS_COLOURS = {"clean": "#4daf4a", "bounce": "#e41a1c", "zeno": "#984ea3",
                  "false_detection": "#ff7f00", "failed": "0.35"}


def basin_map(status: np.ndarray, x1: tuple[float, float, int], x2: tuple[float, float, int],
              des: dict[str, Any] | None, summary: dict[str, Any], impact: np.ndarray,
              path: str | Path, title: str = "") -> Path:
    """A no-bounce map over Fig. 7's axes -> PNG: each start's status (``status``: words,
    shape (n_x2, n_x1)) on its cell, the contour where the impact velocity equals the design's
    v* (``impact`` [mm/s], NaN: no contact), and ``draw_design``'s level sets, the law's
    force lines (``des["law"]``: hybrid gamma1, gamma2; threshold gamma; discontinuous none)
    and equilibria at x1 >= 0 (``des`` None: a law without such a design, e.g. an affine
    law: the statuses and the surface only)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    names = list(STATUS_COLOURS)
    idx = np.vectorize(names.index)(status).astype(float)
    fig = Figure(figsize=(9.5, 5.5), dpi=130)
    ax = fig.subplots()
    e1 = np.linspace(x1[0], x1[1], x1[2] + 1)
    e2 = np.linspace(x2[0], x2[1], x2[2] + 1)
    ax.pcolormesh(e1, e2, idx, cmap=ListedColormap([STATUS_COLOURS[k] for k in names]),
                  vmin=-0.5, vmax=len(names) - 0.5, shading="flat", alpha=0.85)
    right = 0.08 * (x1[1] - x1[0]) if des is None else max(
        1.25 * max(des["x1F"] + (des["r_max"] / des["P"][0][0]) ** 0.5, des["xP"]),
        0.08 * (x1[1] - x1[0]))
    xlim = (x1[0], max(x1[1], 0.0) + right)
    ylim = (min(x2[0], 0.0) - 0.05 * (x2[1] - x2[0]), x2[1])
    if des is None:
        law = "affine"
        ax.axvline(0.0, color="k", lw=0.8)
    else:
        law = des.get("law", "hybrid")
        lines = {"hybrid": None, "discontinuous": (),
                 "threshold": ((des["gamma1"], r"$f_c=\gamma$", "--"),)}[law]
        draw_design(ax, des, xlim, ylim, lines=lines)
    v = None if des is None else des.get("v_max")
    if v is not None:
        if law == "discontinuous":  # draw_design marks v* for the laws that switch on fc
            ax.plot(0.0, v, "o", mfc="none", mec="k", ms=7, label=f"v* = {v:.3g} mm/s at x1 = 0")
        c1 = 0.5 * (e1[1:] + e1[:-1])
        c2 = 0.5 * (e2[1:] + e2[:-1])
        if np.isfinite(impact).sum() > 3 and np.nanmin(impact) < v < np.nanmax(impact):
            ax.contour(c1, c2, impact, levels=[v], colors="k", linewidths=1.0, linestyles=":")
            ax.plot([], [], "k:", lw=1.0, label="impact velocity = v*")
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=STATUS_COLOURS[k]) for k in names]
    labels += [f"{k} ({summary['counts'][k]})" for k in names]
    ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(r"$x_1$ penetration [mm] (start $x_1(0)$ left of the surface)")
    ax.set_ylabel(r"$x_2$ velocity [mm/s]")
    ax.set_title(f"{title or 'no-bounce map'}: clean {summary['clean_fraction']:.1%} "
                 f"of the grid, area {summary['clean_area']:.4g} mm*mm/s", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)
