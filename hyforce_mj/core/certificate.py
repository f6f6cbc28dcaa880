"""The certificate that a state stays in force mode and in contact (Lemma 5.1, Sec. V).

In contact under the force law ``u = fc + kf*(fd - fc)`` the error ``z = (x1 - x1F, x2)``,
``x1F = fd/ke``, obeys ``z' = A z`` and ``V_F = z^T P_f z`` strictly decreases when ``kf``
lies in Lemma 5.1's interval ``(k-, k+)``. All per unit mass, for the **true** surface
(``environment.ke, be``; the controller may be designed for another one) and the gain
``kf`` the controller really uses. The sublevel set ``L(r) = {V_F <= r}`` with
``r < r_cert = min(r_max, (fd - g)^2 / (n^T P_f^-1 n))``, ``n = (ke, be)``, lies

* in ``x1 > 0``: ``r_max = x1F^2 (ab - c^2)/b`` is the largest level inside ``x1 >= 0``
  (it touches ``x1 = 0`` at ``(0, v*)`` only), so no release, and ``fc > 0`` too;
* in ``fc > g``: the line ``ke*x1 + be*x2 = g`` touches ``L(r)`` at
  ``r = (fd - g)^2 / n^T P_f^-1 n``, where ``g`` is the force at or below which the law
  leaves force mode (``gamma1`` hybrid, ``gamma`` threshold; none for the discontinuous law,
  which leaves on ``x1 < 0`` only).

A force-loop trajectory in ``L(r)`` stays in it (V_F decreases), so it never leaves contact
and never switches back. A state is **certified** when ``q = 1`` and
``V_F(z) < MARGIN * r_cert``; ``MARGIN = 1/2`` leaves room for a sampled controller (zero-order
hold) and the arm's integration error, for which the argument is not exact (the basin map
tests it against full-length runs). It is exact for the reduced plant with continuous,
noise-free measurement; measurement noise can cross any threshold, so it certifies nothing
there (``certificate`` returns None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DesignError
from .design import kf_interval, level_set

if TYPE_CHECKING:
    pass

MARGIN = 0.5  #: certified below this fraction of r_cert


@dataclass(frozen=True)
class Certificate:
    """``holds(x1, x2, q)``: the state is in the certified set (module docstring).
    ``P`` per unit mass, ``x1F`` [mm], ``level = MARGIN * r_cert``."""

    P: tuple[tuple[float, float], tuple[float, float]]
    x1F: float  #: force-loop equilibrium fd/ke of the true surface [mm]
    r_max: float  #: largest level of V_F inside x1 >= 0
    r_cert: float  #: min(r_max, the level touching fc = g)
    level: float  #: MARGIN * r_cert: certified below it

    def value(self, x1: float, x2: float) -> float:
        """``V_F(x1 - x1F, x2)``."""
        (a, c), (_, b) = self.P
        z1 = x1 - self.x1F
        return a * z1 * z1 + 2.0 * c * z1 * x2 + b * x2 * x2

    def holds(self, x1: float, x2: float, q: int) -> bool:
        return q == 1 and self.value(x1, x2) < self.level

    def stop(self, t: float, q: int, x1: float, x2: float) -> bool:
        """``holds`` as ``run(stop=...)`` calls it (time [s] unused)."""
        return self.holds(x1, x2, q)

    def stop_in(self, mode: int) -> QuadraticStop:
        """:meth:`value` ``< level`` in mode ``mode`` as a :class:`QuadraticStop`."""
        (a, c), (_, b) = self.P
        return QuadraticStop(int(mode), self.x1F, a, c, b, self.level)

    def to_dict(self) -> dict[str, object]:
        return {"P": [list(r) for r in self.P], "x1F": self.x1F, "r_max": self.r_max,
                "r_cert": self.r_cert, "level": self.level, "margin": MARGIN}


@dataclass(frozen=True)
class QuadraticStop:
    """A stop condition as data (``run(stop=...)``; the arm's compiled closed loop runs it
    too): stop at the first sample where ``q == mode`` and ``V < level``,
    ``V = a z1^2 + 2 c z1 x2 + b x2^2``, ``z1 = x1 - x1F`` (x1 [mm], x2 [mm/s], the true
    state), :meth:`Certificate.value`'s arithmetic in its order."""

    mode: int
    x1F: float
    a: float
    c: float
    b: float
    level: float

    def __call__(self, t: float, q: int, x1: float, x2: float) -> bool:
        if q != self.mode:
            return False
        a, c, b = self.a, self.c, self.b
        z1 = x1 - self.x1F
        return a * z1 * z1 + 2.0 * c * z1 * x2 + b * x2 * x2 < self.level


def make(ke: float, be: float, fd: float, kf: float, mass: float, p1: float, p2: float,
         leave: float | None) -> Certificate | None:
    """The certificate for the true ``ke, be`` [N/mm, N*s/mm], desired force ``fd`` [N], force
    gain ``kf``, plant mass [N*s^2/mm] and ``P_f = R diag(p1, p2) R^T``; ``leave`` [N] the
    force at or below which the law leaves force mode (None: it does not on force). None when
    ``kf`` is outside ``(k-, k+)`` for this surface or ``leave >= fd`` (no certified set)."""
    k, b, f = ke / mass, be / mass, fd / mass
    P, x1F, r_max, _ = level_set(k, b, f, p1, p2)
    try:
        lo, hi = kf_interval(P, k, b)
    except DesignError:
        return None
    if not lo < kf < hi:
        return None
    r = r_max
    if leave is not None:
        g = leave / mass
        if not g < f:
            return None
        n = np.array([k, b])
        r = min(r, (f - g) ** 2 / float(n @ np.linalg.solve(P, n)))
    if not (math.isfinite(r) and r > 0):
        return None
    Pt = ((float(P[0, 0]), float(P[0, 1])), (float(P[1, 0]), float(P[1, 1])))
    return Certificate(Pt, x1F, r_max, r, MARGIN * r)
