"""Exact flows of ``x1'' + a1*x1' + a0*x1 = b0`` and the linear guards ``g(x) = c1*x1 + c2*x2 + d``.

Every cell of the reduced closed loop (mode q x contact state) is of this companion form,
so its flow is propagated in closed form (no integrator). With ``phi`` the impulse
response (``phi(0) = 0``, ``phi'(0) = 1``), ``s^2 = a1^2/4 - a0``, ``sigma = -a1/2``::

    phi  = e^{sigma t} sinh(s t)/s         (sin(w t)/w if s^2 < 0, t if s = 0)
    x1(t) = x10*(phi' + a1*phi) + x20*phi + b0*Int(phi)
    x2(t) = -a0*x10*phi + x20*phi' + b0*phi

The first crossing of a guard along a flow: ``crossing.first_crossing``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np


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


@cache
def _offsets(n: int) -> np.ndarray:
    """``0, 1, ..., n - 1`` as floats (shared between calls: never written to)."""
    return np.arange(n, dtype=float)


@dataclass(frozen=True, slots=True)
class Flow:
    """The affine flow ``x1'' = -a0*x1 - a1*x2 + b0`` (units: 1/s^2, 1/s, mm/s^2)."""

    a0: float
    a1: float
    b0: float
    # derived once (same expressions as in basis): sigma, s^2 and sqrt(|s^2|)
    _sig: float = field(init=False, repr=False, compare=False)
    _d: float = field(init=False, repr=False, compare=False)
    _s: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sig = -0.5 * self.a1
        d = sig * sig - self.a0
        object.__setattr__(self, "_sig", sig)
        object.__setattr__(self, "_d", d)
        object.__setattr__(self, "_s", math.sqrt(abs(d)))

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
        a0, a1, sig, d, s = self.a0, self.a1, self._sig, self._d, self._s
        try:
            if d > 0.0:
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
            elif d < 0.0:
                e = math.exp(sig * t)
                shc = math.sin(s * t) / s
                phi = e * shc
                dphi = e * (math.cos(s * t) + sig * shc)
            else:
                e = math.exp(sig * t)
                phi, dphi = e * t, e * (1.0 + sig * t)
        except OverflowError:
            return math.inf, math.inf, math.inf
        if a0 != 0.0:
            return phi, dphi, (1.0 - dphi - a1 * phi) / a0
        if a1 != 0.0:
            return phi, dphi, (t - phi) / a1
        return phi, dphi, 0.5 * t * t

    def affine(self, t: float) -> tuple[float, float, float, float, float, float]:
        """The flow map at one time ``t`` as ``(p11, p12, c1, p21, p22, c2)``:
        ``x1(t) = p11*x1 + p12*x2 + c1``, ``x2(t) = p21*x1 + p22*x2 + c2`` (from :meth:`basis1`)."""
        phi, dphi, iphi = self.basis1(t)
        return dphi + self.a1 * phi, phi, self.b0 * iphi, -self.a0 * phi, dphi, self.b0 * phi

    def grid_basis(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The closed form at the times ``r*dt``, ``r < n``, factored as ``(basis, mix)``:
        ``basis`` (n x 4) holds four functions of t, ``mix`` (12 x 2) per input
        ``(x1, x2, 1)`` (rows ``4i .. 4i + 3``) their coefficients in ``(x1(t), x2(t))``, so
        that the state from ``(x1, x2)`` is ``x1*basis @ mix[0:4] + x2*basis @ mix[4:8] +
        basis @ mix[8:12]``.

        Non-oscillatory flows: basis ``(phi, phi', Int phi, 1)`` (:meth:`basis`, mix from
        :meth:`state`'s formula). Oscillatory ones (``s^2 < 0``): the modal basis
        ``(Re z, Im z, 0, 1)``, ``z = e^{(sigma + i w) t}``, one complex exponential per
        sample: ``phi = Im z/w``, ``phi' = Re z + (sigma/w) Im z``,
        ``Int phi = (1 - Re z + (sigma/w) Im z)/a0`` (the same closed form; a test holds it to
        :meth:`state`)."""
        a0, b0 = self.a0, self.b0
        offsets = _offsets(n)
        basis = np.empty((n, 4))
        basis[:, 3] = 1.0
        if self._d < 0.0:
            sw, iw = self._sig / self._s, 1.0 / self._s
            basis[:, :2] = np.exp(complex(self._sig * dt, self._s * dt) * offsets).view(
                float).reshape(n, 2)
            basis[:, 2] = 0.0
            mix = (1.0, 0.0, -sw, -a0 * iw, 0.0, 0.0, 0.0, 0.0,
                   0.0, 1.0, iw, sw, 0.0, 0.0, 0.0, 0.0,
                   -b0 / a0, 0.0, b0 * sw / a0, b0 * iw, 0.0, 0.0, b0 / a0, 0.0)
        else:
            basis[:, :3] = np.array(self.basis(offsets * dt)).T
            mix = (self.a1, -a0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                   1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
                   0.0, b0, 0.0, 0.0, b0, 0.0, 0.0, 0.0)
        return basis, np.array(mix).reshape(12, 2)  # (a flat tuple converts faster)

    def at(self, x1: float, x2: float, t: float) -> tuple[float, float]:
        """``(x1(t), x2(t))`` at one time ``t`` >= 0 (scalar path of :meth:`state`;
        :meth:`basis1` inlined: this is the root finders' hot path)."""
        a0, a1, b0, sig, d, s = self.a0, self.a1, self.b0, self._sig, self._d, self._s
        try:
            if d < 0.0:
                e = math.exp(sig * t)
                shc = math.sin(s * t) / s
                phi = e * shc
                dphi = e * (math.cos(s * t) + sig * shc)
            elif d > 0.0:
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
                e = math.exp(sig * t)
                phi, dphi = e * t, e * (1.0 + sig * t)
            if a0 != 0.0:
                iphi = (1.0 - dphi - a1 * phi) / a0
            elif a1 != 0.0:
                iphi = (t - phi) / a1
            else:
                iphi = 0.5 * t * t
        except OverflowError:
            phi = dphi = iphi = math.inf
        y1 = x1 * (dphi + a1 * phi) + x2 * phi + b0 * iphi
        y2 = -a0 * x1 * phi + x2 * dphi + b0 * phi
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
