"""Exact flows of ``x1'' + a1*x1' + a0*x1 = b0`` and exact location of linear guards.

Every cell of the reduced closed loop (mode q x contact state) is of this companion form,
so its flow is propagated in closed form (no integrator). With ``phi`` the impulse
response (``phi(0) = 0``, ``phi'(0) = 1``), ``s^2 = a1^2/4 - a0``, ``sigma = -a1/2``::

    phi  = e^{sigma t} sinh(s t)/s         (sin(w t)/w if s^2 < 0, t if s = 0)
    x1(t) = x10*(phi' + a1*phi) + x20*phi + b0*Int(phi)
    x2(t) = -a0*x10*phi + x20*phi' + b0*phi

Guards are affine, ``g(x) = c1*x1 + c2*x2 + d``; the first crossing to ``g >= 0`` is
bracketed on a grid finer than the cell's time constants (grazing maxima are checked on
``g'``) and refined by Brent's method to machine precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq


def _oscillatory(m: Any, sig: float, d: float, t: Any) -> tuple[Any, Any]:
    """``(phi, phi')`` for ``s^2 = d <= 0`` with ``m`` = numpy (arrays) or math (floats)."""
    e = m.exp(sig * t)
    if d < 0.0:
        w = math.sqrt(-d)
        shc = m.sin(w * t) / w
        return e * shc, e * (m.cos(w * t) + sig * shc)
    return e * t, e * (1.0 + sig * t)


def _integral(a0: float, a1: float, t: Any, phi: Any, dphi: Any) -> Any:
    """``Int_0^t phi`` from ``phi, phi'`` (floats or arrays)."""
    if a0 != 0.0:
        return (1.0 - dphi - a1 * phi) / a0
    if a1 != 0.0:
        return (t - phi) / a1
    return 0.5 * t * t


@dataclass(frozen=True, slots=True)
class Flow:
    """The affine flow ``x1'' = -a0*x1 - a1*x2 + b0`` (units: 1/s^2, 1/s, mm/s^2)."""

    a0: float
    a1: float
    b0: float

    @property
    def rate(self) -> float:
        """Fastest time constant's inverse [1/s], used to size the bracketing grid."""
        return max(abs(self.a1), math.sqrt(abs(self.a0)), 1e-9)

    def basis(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(phi, phi', Int_0^t phi)`` at times ``t`` (array, >= 0)."""
        a0, a1 = self.a0, self.a1
        sig = -0.5 * a1
        d = sig * sig - a0
        with np.errstate(over="ignore", invalid="ignore"):
            if d > 0.0:
                s = math.sqrt(d)
                st = s * t
                big = st > 20.0
                e = np.exp(sig * t)
                shc = np.where(big, 0.0, np.sinh(np.where(big, 0.0, st)) / s)
                ch = np.where(big, 0.0, np.cosh(np.where(big, 0.0, st)))
                phi = e * shc
                dphi = e * (ch + sig * shc)
                if np.any(big):
                    lp, lm = sig + s, sig - s
                    ep, em = np.exp(lp * t), np.exp(lm * t)
                    phi = np.where(big, (ep - em) / (2 * s), phi)
                    dphi = np.where(big, (lp * ep - lm * em) / (2 * s), dphi)
            else:
                phi, dphi = _oscillatory(np, sig, d, t)
        return phi, dphi, _integral(a0, a1, t, phi, dphi)

    def state(self, x1: float, x2: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x1(t), x2(t))`` from ``(x1, x2)`` at ``t = 0``."""
        phi, dphi, iphi = self.basis(t)
        y1 = x1 * (dphi + self.a1 * phi) + x2 * phi + self.b0 * iphi
        y2 = -self.a0 * x1 * phi + x2 * dphi + self.b0 * phi
        return y1, y2

    def basis1(self, t: float) -> tuple[float, float, float]:
        """Scalar :meth:`basis` in ``math`` (the root finders' hot path; same formulas)."""
        a0, a1 = self.a0, self.a1
        sig = -0.5 * a1
        d = sig * sig - a0
        try:
            if d > 0.0:
                s = math.sqrt(d)
                st = s * t
                if st > 20.0:
                    lp, lm = sig + s, sig - s
                    ep, em = math.exp(lp * t), math.exp(lm * t)
                    phi = (ep - em) / (2 * s)
                    dphi = (lp * ep - lm * em) / (2 * s)
                else:
                    e = math.exp(sig * t)
                    shc = math.sinh(st) / s
                    phi = e * shc
                    dphi = e * (math.cosh(st) + sig * shc)
            else:
                phi, dphi = _oscillatory(math, sig, d, t)
        except OverflowError:
            return math.inf, math.inf, math.inf
        return phi, dphi, _integral(a0, a1, t, phi, dphi)

    def at(self, x1: float, x2: float, t: float) -> tuple[float, float]:
        """``(x1(t), x2(t))`` at one time ``t`` >= 0 (scalar path of :meth:`state`)."""
        phi, dphi, iphi = self.basis1(t)
        y1 = x1 * (dphi + self.a1 * phi) + x2 * phi + self.b0 * iphi
        y2 = -self.a0 * x1 * phi + x2 * dphi + self.b0 * phi
        return y1, y2

    def accel(self, x1: float | np.ndarray, x2: float | np.ndarray) -> float | np.ndarray:
        return -self.a0 * x1 - self.a1 * x2 + self.b0

    def never_reaches(self, g: LinearGuard, x1: float, x2: float) -> bool:
        """True if the flow from ``(x1, x2)`` can never make ``g >= 0`` (for all t >= 0).

        For ``a0 > 0, a1 >= 0`` the energy ``E = a0*y^2 + x2^2`` (``y = x1 - b0/a0``) has
        ``E' = -2*a1*x2^2 <= 0``, so the ellipse ``E <= E(0)`` is invariant, and on it
        ``max g = g(b0/a0, 0) + sqrt(E(0)*(c1^2/a0 + c2^2))``. A certificate, not a guess.
        """
        a0 = self.a0
        if not (a0 > 0.0 and self.a1 >= 0.0):
            return False
        xe = self.b0 / a0
        y = x1 - xe
        energy = a0 * y * y + x2 * x2
        reach = math.sqrt(energy * (g.c1 * g.c1 / a0 + g.c2 * g.c2))
        centre = g.c1 * xe + g.d
        return centre + reach * (1.0 + 1e-9) + 1e-300 < -1e-12 * (abs(centre) + reach)


@dataclass(frozen=True, slots=True)
class LinearGuard:
    """``g(x) = c1*x1 + c2*x2 + d``; an event is the first crossing to ``g >= 0``."""

    c1: float
    c2: float
    d: float

    def value(self, x1: float | np.ndarray, x2: float | np.ndarray) -> float | np.ndarray:
        return self.c1 * x1 + self.c2 * x2 + self.d

    def rate(self, flow: Flow, x1: float | np.ndarray, x2: float | np.ndarray) -> float | np.ndarray:
        return self.c1 * x2 + self.c2 * flow.accel(x1, x2)


_GRID = 64  # grid points per bracketing chunk
_RTOL = 4 * float(np.finfo(float).eps)  # brentq's smallest relative tolerance


def first_crossing(
    flow: Flow, x1: float, x2: float, guards: list[LinearGuard], horizon: float
) -> tuple[float, int]:
    """Earliest ``t`` in ``(0, horizon]`` at which some guard reaches ``g >= 0`` from below.

    Returns ``(t, index)``; ``(horizon, -1)`` when no guard fires. A guard that starts on
    its boundary and moves away (``g = 0``, ``g' < 0``) does not fire at ``t = 0``.
    """
    if not guards or horizon <= 0.0:
        return horizon, -1
    h = 0.25 / flow.rate
    t0 = 0.0
    live = list(range(len(guards)))
    a, b = x1, x2  # state at the chunk start
    while t0 < horizon:
        live = [i for i in live if not flow.never_reaches(guards[i], a, b)]
        if not live:
            return horizon, -1
        t1 = min(horizon, t0 + _GRID * h)
        n = max(2, int(math.ceil((t1 - t0) / h)) + 1)
        ts = np.linspace(t0, t1, n)
        y1, y2 = flow.state(x1, x2, ts)
        if not (np.all(np.isfinite(y1)) and np.all(np.isfinite(y2))):
            return float(ts[0]), -2  # overflow: caller reports divergence
        a, b = float(y1[-1]), float(y2[-1])
        best_t, best_i = math.inf, -1
        for i in live:
            g = guards[i]
            gv = np.asarray(g.value(y1, y2))
            gr = np.asarray(g.rate(flow, y1, y2))
            tc = _crossing_in(flow, x1, x2, g, ts, gv, gr)
            if tc is not None and tc < best_t:
                best_t, best_i = tc, i
        if best_i >= 0:
            return best_t, best_i
        t0 = t1
    return horizon, -1


def _crossing_in(
    flow: Flow, x1: float, x2: float, g: LinearGuard,
    ts: np.ndarray, gv: np.ndarray, gr: np.ndarray,
) -> float | None:
    """First crossing of one guard on the sampled chunk (None if none)."""

    def gt(t: float) -> float:
        a, b = flow.at(x1, x2, t)
        return float(g.value(a, b))

    def grt(t: float) -> float:
        a, b = flow.at(x1, x2, t)
        return float(g.rate(flow, a, b))

    scale = float(np.max(np.abs(gv))) + abs(g.d) + 1e-300
    tol = 1e-13 * scale
    lo0 = 0
    if ts[0] == 0.0:
        if gv[0] >= -tol and gr[0] > 0:
            return 0.0  # on the boundary and entering: fire immediately
        if gv[0] >= -tol:
            # on the boundary and leaving (or numerically just past it): skip to where
            # g is safely negative before bracketing
            if gv[1] >= 0.0:
                lo = ts[0]
                if gr[1] > 0:
                    lo = brentq(grt, ts[0], ts[1], xtol=1e-15)
                if gt(lo) < 0.0:
                    return float(brentq(gt, lo, ts[1], xtol=1e-15, rtol=_RTOL, maxiter=200))
            lo0 = 1
    a, b = gv[lo0:-1], gv[lo0 + 1:]
    ra, rb = gr[lo0:-1], gr[lo0 + 1:]
    cross = (b >= 0.0) & (a < 0.0)
    graze = (b < 0.0) & (a < 0.0) & (ra > 0.0) & (rb < 0.0)
    for k in np.flatnonzero(cross | graze):
        ta, tb = float(ts[lo0 + k]), float(ts[lo0 + k + 1])
        if cross[k]:
            return float(brentq(gt, ta, tb, xtol=1e-15, rtol=_RTOL, maxiter=200))
        tm = brentq(grt, ta, tb, xtol=1e-15)
        if gt(tm) >= 0.0:
            return float(brentq(gt, ta, tm, xtol=1e-15, rtol=_RTOL, maxiter=200))
    return None
