"""Figures (PNG; matplotlib ``Figure`` objects: no pyplot state, no backend chosen): phase
portraits (paper Figs. 7-9) and time series.

The phase portrait draws, in (x1 [mm], x2 [mm/s]), for the hybrid and threshold laws: level
sets of the force loop's V_F = z^T P_f z around (x1F, 0) (grey: r_max/16, r_max/4; green: the
largest one, r_max, inside x1 >= 0, drawn closed: the axes always hold it), its tangent point
(0, v*) with x1 = 0 (v* the largest admissible impact velocity), level sets of the position
loop's Lyapunov function (light blue, :func:`position_lyapunov`), the lines fc = gamma1 and
fc = gamma2 (``ke*x1 + be*x2 = gamma``), the surface x1 = 0, the equilibria (x1F, 0) and
(xP, 0), the impact point, and the trajectory with arcs coloured by mode q. The discontinuous
law (Sec. III) switches on x1, not on the force: neither the gamma lines nor V_F are drawn.

An affine law (``law = "affine"``) is drawn as itself (:func:`draw_affine`): its mode names
and colours (by name, :func:`mode_colours`, shared with the film), each guard's switching
line, and each mode's own equilibria (:func:`affine_equilibria`, closed form), only where
that mode's flow applies; none of the built-in laws' sets.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..core.affine import AffineController, AffineGuard, Measurement
from ..sim.trajectory import COLUMNS

MODE_COLOURS = {0: "tab:blue", 1: "tab:red"}
MODE_NAMES = {0: "position (q=0)", 1: "force (q=1)"}
VP_COLOUR = "#9ecae1"  #: light blue: position-mode level sets
FORCE_LAWS = ("hybrid", "threshold")  #: laws that switch on the measured force
_MORE_COLOURS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                 "tab:cyan", "tab:gray")  # modes q >= 2 of an affine law
#: fixed colours of the common mode names (case ignored); any other name gets a palette colour
#: from a hash of the name: the same name has the same colour in every law, figure and film
NAMED_MODE_COLOURS = {"position": "tab:blue", "approach": "tab:blue", "force": "tab:red"}
_NAME_PALETTE = tuple(c for c in _MORE_COLOURS if c != "tab:gray")  # grey reads as "no mode"


def _mode_colour(q: int) -> str:
    return MODE_COLOURS.get(q) or _MORE_COLOURS[(q - 2) % len(_MORE_COLOURS)]


def _mode_name(q: int) -> str:
    return MODE_NAMES.get(q) or f"mode q={q}"


def mode_colours(names: Sequence[str]) -> list[str]:
    """A matplotlib colour per mode, keyed by its name: ``NAMED_MODE_COLOURS`` (position and
    approach blue, force red: the built-in laws' colours), any other name the palette entry
    its CRC-32 picks. Within one law a colour already taken moves on to the next free palette
    entry (two modes never share a colour while the palette lasts)."""
    out: list[str] = []
    for n in names:
        c = NAMED_MODE_COLOURS.get(n.lower())
        if c is None or c in out:
            k = zlib.crc32(n.encode("utf-8"))
            ring = [_NAME_PALETTE[(k + i) % len(_NAME_PALETTE)] for i in range(len(_NAME_PALETTE))]
            c = next((r for r in ring if r not in out), ring[0])
        out.append(c)
    return out


def _col(data: np.ndarray, name: str) -> np.ndarray:
    return data[:, COLUMNS.index(name)]


def uses_force_thresholds(des: dict[str, Any] | None) -> bool:
    """Whether the design's law switches on fc = gamma (hybrid, threshold; a design view
    without ``law`` counts as hybrid)."""
    return des is not None and des.get("law", "hybrid") in FORCE_LAWS


def _mode_arcs(ax: Any, x: np.ndarray, y: np.ndarray, q: np.ndarray,
               names: Sequence[str] | None = None, **kw: Any) -> None:
    """Plot (x, y) in pieces of constant q, each in its mode's colour; ``names``: the law's
    mode names (legend "name (q=i)", colours by name: :func:`mode_colours`), else the
    built-in laws' "position (q=0)", "force (q=1)" and colours by index."""
    if len(x) == 0:
        return
    cols = mode_colours(names) if names else []
    cuts = np.flatnonzero(np.diff(q) != 0) + 1
    starts = np.r_[0, cuts]
    ends = np.r_[cuts, len(x)]
    seen: set[int] = set()
    for a, b in zip(starts, ends, strict=True):
        m = int(q[a])
        named = names is not None and 0 <= m < len(names)
        name = f"{names[m]} (q={m})" if named else _mode_name(m)  # type: ignore[index]
        lab = name if m not in seen and kw.get("label", True) else None
        seen.add(m)
        ax.plot(x[a:b], y[a:b], color=cols[m] if named else _mode_colour(m),
                lw=kw.get("lw", 1.6), label=lab, alpha=kw.get("alpha", 1.0))


@dataclass(frozen=True, slots=True)
class Equilibrium:
    """A rest point ``(x1, 0)`` of one mode's closed loop on the reduced plant
    ``m x2' = u - fc``: ``x1`` [mm] (None: every point of the cell on x2 = 0 is one, the
    loop having no restoring term there), ``contact`` (x1 >= 0, fc = ke*x1) or free flight
    (x1 < 0, fc = 0), ``fc`` [N] there; ``stable``: both coefficients of the cell's
    ``x1'' + a1 x1' + a0 x1 = b0`` positive (None for a continuum)."""

    mode: int
    name: str
    x1: float | None
    contact: bool
    fc: float
    stable: bool | None


def affine_equilibria(law: AffineController, ke: float, be: float,
                      contact: str = "bilateral") -> list[Equilibrium]:
    """Every equilibrium each mode of ``law`` has (in mode order, free flight first), in
    closed form. Mode ``u = a x1 + b x2 + c fc + d`` at rest (x2 = 0): in free flight
    (fc = 0) ``a x1 + d = 0``, ``x1* = -d/a``, kept if x1* < 0; in contact (fc = ke x1)
    ``(a + (c - 1) ke) x1 + d = 0``, ``x1* = -d/(a + (c - 1) ke)``, kept if x1* >= 0; a zero
    coefficient with d = 0 makes the whole cell's x2 = 0 line rest points (``x1 = None``).
    A point is kept only in the mode's flow set (no guard of the mode holds there: else
    the law jumps away). be does not move a rest point; the unilateral contact has none
    more (its released cell, fc = 0 at x1 >= 0, needs ke*x1 + be*x2 < 0: never at rest), so
    ``contact`` ("bilateral" | "unilateral") changes nothing but is taken for clarity.
    Stability in contact: ``a0 = -(a + (c - 1) ke)``, ``a1 = -(b + (c - 1) be)`` (times 1/m,
    m > 0), in free flight ``a0 = -a``, ``a1 = -b``."""
    if contact not in ("bilateral", "unilateral"):
        raise ValueError(f"contact must be 'bilateral' or 'unilateral', got {contact!r}")
    out: list[Equilibrium] = []
    for q, (name, u) in enumerate(zip(law.modes, law.laws, strict=True)):
        for in_contact, f1, f2 in ((False, 0.0, 0.0), (True, ke, be)):
            k0 = u.kx1 + (u.kfc - 1.0) * f1  # u - fc at rest = k0 x1 + u0
            k1 = u.kx2 + (u.kfc - 1.0) * f2
            if k0 == 0.0:
                if u.u0 == 0.0:
                    out.append(Equilibrium(q, name, None, in_contact, math.nan, None))
                continue
            x1 = -u.u0 / k0
            if (x1 >= 0.0) != in_contact or not math.isfinite(x1):
                continue
            fc = f1 * x1 if in_contact else 0.0
            if any(g.active(Measurement(x1, 0.0, fc)) for g in law.guards(q)):
                continue  # in the mode's jump set: not a rest point of the law
            out.append(Equilibrium(q, name, x1, in_contact, fc, -k0 > 0.0 and -k1 > 0.0))
    return out


def _in_flow_set(law: AffineController, q: int, x1: np.ndarray, ke: float) -> np.ndarray:
    """Whether each rest point (x1, 0) lies in mode q's flow set (fc = ke*x1 at x1 >= 0)."""
    return np.array([not any(g.active(Measurement(float(x), 0.0, ke * float(x) if x >= 0 else 0.0))
                             for g in law.guards(q)) for x in x1], dtype=bool)


def guard_label(law: AffineController, q: int, g: AffineGuard) -> str:
    """"from→to: fc ≥ 0.5 N" (single-signal guards: fc [N], x1 [mm]), else the guard's
    linear form "from→to: 1 x1 + 0.1 x2 ≥ 0"."""
    arrow = f"{law.modes[q]}→{law.modes[g.target]}"
    if g.level is not None and g.sense != 0:
        rel = (">" if g.strict else "≥") if g.sense > 0 else ("<" if g.strict else "≤")
        return f"{arrow}: {g.signal} {rel} {g.level:.4g} {'N' if g.signal == 'fc' else 'mm'}"
    terms = [f"{w:.3g} {v}" for w, v in ((g.w1, "x1"), (g.w2, "x2"), (g.w3, "fc")) if w != 0.0]
    if g.w0 != 0.0 or not terms:
        terms.append(f"{g.w0:.3g}")
    return f"{arrow}: {' + '.join(terms)} {'>' if g.strict else '≥'} 0"


def force_thresholds(law: AffineController) -> list[tuple[float, int, str]]:
    """``(level [N], target mode, label)`` of every guard of the form measured force >= c or
    <= c (``AffineGuard.signal == "fc"``), in mode and file order."""
    return [(float(g.level), g.target, guard_label(law, q, g))
            for q, gs in enumerate(law.guard_table) for g in gs
            if g.signal == "fc" and g.level is not None]


def _guard_points(g: AffineGuard, ke: float, be: float, unilateral: bool,
                  xlim: tuple[float, float], ylim: tuple[float, float]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The guard's boundary ``w1 x1 + w2 x2 + w3 fc + w0 = 0`` in the phase plane, piece by
    piece (free flight fc = 0; contact fc = ke x1 + be x2; unilateral released fc = 0), as
    points with NaN between the pieces."""
    def cell(x: np.ndarray, y: np.ndarray, c: int) -> np.ndarray:
        f = ke * x + be * y
        return {0: x < 0, 1: (x >= 0) & ((f >= 0) | (not unilateral)),
                2: (x >= 0) & (f < 0) & unilateral}[c]

    xs_all: list[Any] = []
    ys_all: list[Any] = []
    for c, (f1, f2) in enumerate(((0.0, 0.0), (ke, be), (0.0, 0.0))):
        c1, c2 = g.w1 + g.w3 * f1, g.w2 + g.w3 * f2
        if c2 != 0.0:
            x = np.linspace(*xlim, 600)
            y = -(g.w0 + c1 * x) / c2
        elif c1 != 0.0:
            y = np.linspace(*ylim, 600)
            x = np.full_like(y, -g.w0 / c1)
        else:
            continue
        keep = cell(x, y, c) & (y >= ylim[0]) & (y <= ylim[1])
        xs_all += [np.where(keep, x, np.nan), [np.nan]]
        ys_all += [np.where(keep, y, np.nan), [np.nan]]
    if not xs_all:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(xs_all), np.concatenate(ys_all)


_GUARD_STYLES = ("--", "-.", ":", (0, (6, 2, 1, 2, 1, 2)))


def _surface(ax: Any) -> None:
    """The surface x1 = 0 and its label, inside the axes on the free side (no gamma line
    there); the label is clipped off the axes (a run stopped before the surface): outside
    them it stretched the layout ("Tight layout not applied")."""
    ax.axvline(0.0, color="k", lw=0.8)
    ax.annotate("surface x1 = 0", (0.0, 1.0), xycoords=("data", "axes fraction"),
                xytext=(-3, -4), textcoords="offset points", rotation=90, ha="right",
                va="top", fontsize=8, annotation_clip=True,
                bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})


def draw_affine(ax: Any, law: AffineController, ke: float, be: float, contact: str,
                xlim: tuple[float, float], ylim: tuple[float, float],
                x1d: float | None = None) -> None:
    """An affine law's own drawing: the surface x1 = 0, each guard's switching line (in the
    colour of the mode it jumps to; fc = ke*x1 + be*x2 in contact, 0 out of it), each mode's
    equilibria (:func:`affine_equilibria`; filled marker stable, hollow unstable, a thick line
    for a continuum of rest points), the file's ``x1d`` if given. No V_P, V_F or the built-in
    laws' equilibria: this law has none of them."""
    cols = mode_colours(law.modes)
    _surface(ax)
    i = 0
    for q, gs in enumerate(law.guard_table):
        for g in gs:
            x, y = _guard_points(g, ke, be, contact == "unilateral", xlim, ylim)
            if np.isfinite(x).any():
                ax.plot(x, y, color=cols[g.target], ls=_GUARD_STYLES[i % len(_GUARD_STYLES)],
                        lw=1.0, label=guard_label(law, q, g))
                i += 1
    if x1d is not None:
        ax.axvline(x1d, color="0.5", ls=":", lw=0.8, label=f"x1d = {x1d:.4g} mm")
    xs = np.linspace(*xlim, 400)
    eqs = affine_equilibria(law, ke, be, contact)
    for q in sorted({e.mode for e in eqs if e.x1 is None}):  # continua: one entry per mode
        cells = [e.contact for e in eqs if e.mode == q and e.x1 is None]
        keep = np.isin(xs >= 0, cells) & _in_flow_set(law, q, xs, ke)
        if keep.any():
            where = ("in free flight and in contact" if len(cells) == 2
                     else "in contact" if cells[0] else "in free flight")
            ax.plot(xs, np.where(keep, 0.0, np.nan), color=cols[q], lw=4, alpha=0.45,
                    solid_capstyle="butt", label=f"{law.modes[q]}: at rest anywhere {where}")
    for e in eqs:
        where = "in contact" if e.contact else "in free flight"
        if e.x1 is None:
            continue
        stab = "" if e.stable else ", unstable"
        ax.plot(e.x1, 0.0, "o" if e.contact else "s", ms=8, mec="k", mew=1.2,
                mfc=cols[e.mode] if e.stable else "none",
                label=f"{e.name} equilibrium {where}: x1 = {e.x1:.4g} mm"
                      + (f", fc = {e.fc:.4g} N" if e.contact else "") + stab)


def ellipse_box(des: dict[str, Any], r: float | None = None) -> tuple[float, float, float, float]:
    """Bounding box (x1_min, x1_max, x2_min, x2_max) [mm, mm/s] of V_F <= r (default r_max):
    half-widths sqrt(r b / det P) in x1 and sqrt(r a / det P) in x2."""
    P = np.array(des["P"], dtype=float)
    r = des["r_max"] if r is None else r
    det = float(np.linalg.det(P))
    hx, hy = np.sqrt(r * P[1, 1] / det), np.sqrt(r * P[0, 0] / det)
    return des["x1F"] - hx, des["x1F"] + hx, -hy, hy


def tangent_velocity(des: dict[str, Any]) -> float:
    """v* [mm/s]: the design's, else the point (0, v) where V_F = r_max touches x1 = 0,
    v = c x1F / b."""
    if des.get("v_max") is not None:
        return float(des["v_max"])
    P = np.array(des["P"], dtype=float)
    return float(P[0, 1] * des["x1F"] / P[1, 1])


def position_lyapunov(des: dict[str, Any], x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """The position loop's Lyapunov function (per unit mass, [mm^2/s^2]), its total energy:
    ``V_P = x2^2 + kp (x1 - x1d)^2 + (ke/m) max(x1, 0)^2 - V_P(xP, 0)``; along the position
    mode's flow ``V_P' = -2 (kd + (be/m)[x1 >= 0]) x2^2 <= 0``, its minimum 0 at (xP, 0).
    ke/m from the design view: ``kp (x1d - xP) / xP``."""
    kp, x1d, xP = float(des["kp"]), float(des["x1d"]), float(des["xP"])
    kem = kp * (x1d - xP) / xP if xP > 0 else 0.0

    def u(x: Any) -> Any:
        return kp * (x - x1d) ** 2 + kem * np.maximum(x, 0.0) ** 2

    return x2 * x2 + u(x1) - u(xP)


def design_limits(des: dict[str, Any], xlim: tuple[float, float], ylim: tuple[float, float]
                  ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axes limits that also hold the closed ellipse V_F = r_max (force-threshold laws)."""
    if not uses_force_thresholds(des):
        return xlim, ylim
    x0, x1, y0, y1 = ellipse_box(des)
    px, py = 0.05 * (x1 - x0), 0.08 * (y1 - y0)
    return ((min(xlim[0], x0 - px), max(xlim[1], x1 + px)),
            (min(ylim[0], y0 - py), max(ylim[1], y1 + py)))


def draw_design(ax: Any, des: dict[str, Any], xlim: tuple[float, float],
                ylim: tuple[float, float], levels: bool = True,
                start: tuple[float, float] | None = None,
                lines: Sequence[tuple[float, str, str]] | None = None) -> None:
    """Level sets, switching lines, surface and equilibria of a design (dict form);
    ``start`` (x1, x2): the position-mode level set through it is drawn too; ``lines``: the
    force lines ``fc = g`` to draw as (g [N], label, style); default gamma1, gamma2 for the
    laws that switch on the force, none for the discontinuous law."""
    ke, be = des["ke"], des["be"]
    xs = np.linspace(*xlim, 400)
    force = uses_force_thresholds(des)
    _surface(ax)
    X, Y = np.meshgrid(np.linspace(*xlim, 400), np.linspace(*ylim, 400))
    if levels and all(k in des for k in ("kp", "x1d", "xP")) and des["x1d"] is not None:
        VP = position_lyapunov(des, X, Y)
        v0 = (float(position_lyapunov(des, np.array(start[0]), np.array(start[1])))
              if start is not None else float(np.percentile(VP, 20)))
        vs = [v0 / 16, v0 / 4, v0] if v0 > 0 else []  # the last one through the start
        if vs:
            ax.contour(X, Y, VP, levels=vs, colors=VP_COLOUR, linewidths=0.8, linestyles=":")
            ax.add_line(Line2D([], [], color=VP_COLOUR, lw=0.8, ls=":",
                               label=r"position-mode level sets $V_P$"))
    if lines is None:
        lines = (((des["gamma1"], r"$f_c=\gamma_1$", "--"),
                  (des["gamma2"], r"$f_c=\gamma_2$", "-.")) if force else ())
    for g, name, ls in lines:
        xx = xs[xs >= 0]
        ax.plot(xx, (g - ke * xx) / be, color="0.3", ls=ls, lw=1.0, label=name)
    if levels and force:
        P = np.array(des["P"])
        Z1, Z2 = X - des["x1F"], Y
        V = P[0, 0] * Z1 * Z1 + 2 * P[0, 1] * Z1 * Z2 + P[1, 1] * Z2 * Z2
        r = des["r_max"]
        ax.contour(X, Y, V, levels=[r / 16, r / 4], colors="0.75", linewidths=0.7)
        ax.contour(X, Y, V, levels=[r], colors="tab:green", linewidths=1.2)
        ax.plot([], [], color="0.75", lw=0.7, label=r"$V_F$ level sets ($r_{max}/16$, $/4$)")
        ax.plot([], [], color="tab:green", lw=1.2, label=rf"$V_F = r_{{max}}$ = {r:.3g}")
        vs_ = tangent_velocity(des)
        ax.plot(0.0, vs_, "D", color="tab:green", mec="k", ms=6,
                label=rf"$v^*$ = {vs_:.3g} mm/s (max impact velocity)")
    ax.plot(des["x1F"], 0.0, "k*", ms=10, label=r"force equilibrium $(f_d/k_e, 0)$")
    ax.plot(des["xP"], 0.0, "kx", ms=7, label="position equilibrium in contact")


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
