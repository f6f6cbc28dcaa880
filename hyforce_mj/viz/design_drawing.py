"""The built-in laws' design in the phase plane (x1 [mm], x2 [mm/s]) of Figs. 7-9
(:func:`draw_design`), for the hybrid and threshold laws: level sets of the force loop's
V_F = z^T P_f z around (x1F, 0) (grey: r_max/16, r_max/4; green: the largest one, r_max,
inside x1 >= 0, drawn closed: the axes always hold it, :func:`design_limits`), its tangent
point (0, v*) with x1 = 0 (v* the largest admissible impact velocity), level sets of the
position loop's Lyapunov function (light blue, :func:`position_lyapunov`), the lines
fc = gamma1 and fc = gamma2 (``ke*x1 + be*x2 = gamma``), the surface x1 = 0 and the
equilibria (x1F, 0) and (xP, 0). The discontinuous law (Sec. III) switches on x1, not on the
force: neither the gamma lines nor V_F are drawn."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.lines import Line2D

VP_COLOUR = "#9ecae1"  #: light blue: position-mode level sets
FORCE_LAWS = ("hybrid", "threshold")  #: laws that switch on the measured force


def uses_force_thresholds(des: dict[str, Any] | None) -> bool:
    """Whether the design's law switches on fc = gamma (hybrid, threshold; a design view
    without ``law`` counts as hybrid)."""
    return des is not None and des.get("law", "hybrid") in FORCE_LAWS


def _surface(ax: Any) -> None:
    """The surface x1 = 0 and its label, inside the axes on the free side (no gamma line
    there); the label is clipped off the axes (a run stopped before the surface): outside
    them it stretched the layout ("Tight layout not applied")."""
    ax.axvline(0.0, color="k", lw=0.8)
    ax.annotate("surface x1 = 0", (0.0, 1.0), xycoords=("data", "axes fraction"),
                xytext=(-3, -4), textcoords="offset points", rotation=90, ha="right",
                va="top", fontsize=8, annotation_clip=True,
                bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})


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
