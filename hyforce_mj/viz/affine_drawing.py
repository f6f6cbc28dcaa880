"""An affine law (``law = "affine"``) drawn as itself in the phase plane (x1 [mm],
x2 [mm/s]; :func:`draw_affine`): its mode names and colours (by name,
:func:`~hyforce_mj.viz.colours.mode_colours`, shared with the film), each guard's switching
line (:func:`guard_label`, :func:`force_thresholds`), and each mode's own equilibria
(:func:`affine_equilibria`, closed form), only where that mode's flow applies; none of the
built-in laws' sets."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.affine import AffineController, AffineGuard, Measurement
from .colours import mode_colours
from .design_drawing import _surface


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
