"""The per-plant closed forms of the paper's conditions and their monotone enclosures.

Per plant, per unit mass, with ``u = (be/ke)^2``, ``s = (1 - eps) u/(1 + u)`` (closed forms of
design.py's matrix expressions, derived from ``P_f/p1 = n n^T + eps t t^T``)::

    Q_f > 0        <=>  k- < kf < k+,   k± = (1 ± sqrt(s))^2 / (eps ke)
    (13)           <=>  eps (2 + u) < 1  <=>  gamma1_max > 0
    gamma1_max     = fd (1 - X),  X = sqrt(eps) (1 + u) / sqrt(u + eps)
    gamma2_min     = be v* = fd (1 - eps) u / (u + eps)
    x1d_min        = gamma2_min (kp + ke) / (kp ke)
    gamma2_max     = min(fP, fL),  fP = ke kp x1d/(kp + ke),
                     fL = fd (1 + sqrt(eps (1 + u)^2 / ((1 + eps u)(u + eps))))

The enclosures on sub-boxes rest on the monotonicity of each closed form in (ke, u, eps)
(proved in docs/studies.md, section "Robust design"); where a quantity is monotone in (ke, be)
itself the first enclosure is the exact corner value. ``eps = p2/p1`` is fixed ("fixed") or
the per-plant witness ``(1 + tau)/(kf ke + tau)``, ``tau = be^2/(ke^2 + be^2)`` ("per-plant").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .bounds import Box, Extreme

CERTIFICATES = ("per-plant", "fixed")


# ------------------------------------------------------------------ per-plant closed forms
def _s(u: float, eps: float) -> float:
    return (1.0 - eps) * u / (1.0 + u)


def _k_minus(ke: float, u: float, eps: float) -> float:
    """Lower end of the Q_f > 0 interval (cancellation-free: 1 - sqrt(s) = (1 - s)/(1 + sqrt(s)))."""
    one_minus_s = (1.0 + eps * u) / (1.0 + u)
    return (one_minus_s / (1.0 + math.sqrt(_s(u, eps)))) ** 2 / (eps * ke)


def _k_plus(ke: float, u: float, eps: float) -> float:
    return (1.0 + math.sqrt(_s(u, eps))) ** 2 / (eps * ke)


def _gamma1_max(fd: float, u: float, eps: float) -> float:
    """``fd (1 - X) = fd u (1 - eps (2 + u)) / ((u + eps)(1 + X))`` (no cancellation)."""
    X = math.sqrt(eps) * (1.0 + u) / math.sqrt(u + eps)
    return fd * u * (1.0 - eps * (2.0 + u)) / ((u + eps) * (1.0 + X))


def _gamma2_min(fd: float, u: float, eps: float) -> float:
    return fd * (1.0 - eps) * u / (u + eps)


def _x1d_min(fd: float, kp: float, ke: float, u: float, eps: float) -> float:
    return _gamma2_min(fd, u, eps) * (kp + ke) / (kp * ke)


def _f_position(kp: float, x1d: float, ke: float) -> float:
    return ke * kp * x1d / (kp + ke)


def _f_level(fd: float, u: float, eps: float) -> float:
    return fd * (1.0 + math.sqrt(eps * (1.0 + u) ** 2 / ((1.0 + eps * u) * (u + eps))))


def _v_star(fd: float, be: float, u: float, eps: float) -> float:
    return _gamma2_min(fd, u, eps) / be


def _witness(kf: float, ke: float, u: float) -> float:
    """``eps`` at which kf is the plant's midpoint B/A: ``kf ke eps = 1 + (1 - eps) tau``."""
    tau = u / (1.0 + u)
    return (1.0 + tau) / (kf * ke + tau)


def _k_minus_sup(box: Box, eps: float) -> Extreme:
    """Exact sup of k- over the box at a fixed eps. At fixed ke, k- decreases with be (s grows
    with u), so the sup lies on be = be_lo; along it d k-/d ke has the sign of
    ``3 sigma y^2 - 2 sigma - y^3``, ``y = sqrt(1 + (ke/be)^2)``, ``sigma = sqrt(1 - eps)``: the
    candidates are the two ends and the roots of that cubic (at most two with y > 1)."""
    be = box[2]
    sigma = math.sqrt(1.0 - eps)
    cands = [box[0], box[1]]
    for y in np.roots([1.0, -3.0 * sigma, 0.0, 2.0 * sigma]):
        if abs(y.imag) <= 1e-12 * abs(y) and y.real > 1.0:
            ke = be * math.sqrt(y.real**2 - 1.0)
            if box[0] < ke < box[1]:
                cands.append(ke)
    ke = max(cands, key=lambda k: _k_minus(k, (be / k) ** 2, eps))
    v = _k_minus(ke, (be / ke) ** 2, eps)
    return Extreme(v, v, (ke, be), 1)


def _clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


# ------------------------------------------------------------------ the plants of a box
@dataclass(frozen=True, slots=True)
class _Plants:
    """Per-plant quantities (per unit mass) and their enclosures on sub-boxes."""

    fd: float
    kp: float
    certificate: str
    eps0: float  #: p2/p1 (the fixed ratio, or the reference plant's)
    kf: float  #: used by the per-plant witness

    def eps(self, ke: float, be: float) -> float:
        if self.certificate == "fixed":
            return self.eps0
        return _witness(self.kf, ke, (be / ke) ** 2)

    def ranges(self, b: Box) -> tuple[float, float, float, float]:
        """(u_lo, u_hi, eps_lo, eps_hi) on the sub-box: u = (be/ke)^2 is increasing in be and
        decreasing in ke; the witness eps is decreasing in ke (kf ke) and increasing in u."""
        u_lo, u_hi = (b[2] / b[1]) ** 2, (b[3] / b[0]) ** 2
        if self.certificate == "fixed":
            return u_lo, u_hi, self.eps0, self.eps0
        return u_lo, u_hi, _witness(self.kf, b[1], u_lo), _witness(self.kf, b[0], u_hi)

    # each quantity: (point(ke, be), upper bound of sense*quantity on a sub-box, sense)
    def quantities(self, x1d: float) -> dict[str, tuple[Callable[[float, float], float],
                                                        Callable[[Box], float], int]]:
        fd, kp = self.fd, self.kp

        def u_of(ke: float, be: float) -> float:
            return (be / ke) ** 2

        def pt(f: Callable[[float, float, float, float], float]) -> Callable[[float, float], float]:
            return lambda ke, be: f(ke, be, u_of(ke, be), self.eps(ke, be))

        def kplus_lo(b: Box) -> float:  # decreasing in ke, increasing in u (fixed eps)
            u_lo, _, e, _ = self.ranges(b)
            return -_k_plus(b[1], u_lo, e)

        def g1_lo(b: Box) -> float:  # decreasing in eps; unimodal (a peak) in u
            u_lo, u_hi, _, e_hi = self.ranges(b)
            return -min(_gamma1_max(fd, u_lo, e_hi), _gamma1_max(fd, u_hi, e_hi))

        def g2_up(b: Box) -> float:  # increasing in u, decreasing in eps
            _, u_hi, e_lo, _ = self.ranges(b)
            return _gamma2_min(fd, u_hi, e_lo)

        def x1d_up(b: Box) -> float:  # decreasing in ke, increasing in u, decreasing in eps
            _, u_hi, e_lo, _ = self.ranges(b)
            return _x1d_min(fd, kp, b[0], u_hi, e_lo)

        def fl_lo(b: Box) -> float:  # increasing in eps; a valley at u = 1
            u_lo, u_hi, e_lo, _ = self.ranges(b)
            return -_f_level(fd, _clamp(1.0, u_lo, u_hi), e_lo)

        def fp_lo(b: Box) -> float:  # increasing in ke
            return -_f_position(kp, x1d, b[0])

        def v_lo(b: Box) -> float:  # decreasing in be, increasing in u, decreasing in eps
            u_lo, _, _, e_hi = self.ranges(b)
            return -_v_star(fd, b[3], u_lo, e_hi)

        def s_lo(b: Box) -> float:  # increasing in u, decreasing in eps
            u_lo, _, _, e_hi = self.ranges(b)
            return -_s(u_lo, e_hi)

        def eps_up(b: Box) -> float:
            return self.ranges(b)[3]

        def eps_lo(b: Box) -> float:
            return -self.ranges(b)[2]

        return {
            "k_plus": (pt(lambda ke, be, u, e: _k_plus(ke, u, e)), kplus_lo, -1),
            "gamma1_max": (pt(lambda ke, be, u, e: _gamma1_max(fd, u, e)), g1_lo, -1),
            "gamma2_min": (pt(lambda ke, be, u, e: _gamma2_min(fd, u, e)), g2_up, 1),
            "x1d_min": (pt(lambda ke, be, u, e: _x1d_min(fd, kp, ke, u, e)), x1d_up, 1),
            "f_level": (pt(lambda ke, be, u, e: _f_level(fd, u, e)), fl_lo, -1),
            "f_position": (lambda ke, be: _f_position(kp, x1d, ke), fp_lo, -1),
            "v_max": (pt(lambda ke, be, u, e: _v_star(fd, be, u, e)), v_lo, -1),
            "s": (pt(lambda ke, be, u, e: _s(u, e)), s_lo, -1),
            "eps_max": (self.eps, eps_up, 1),
            "eps_min": (self.eps, eps_lo, -1),
        }
