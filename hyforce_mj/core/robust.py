"""Robust design over a box of surfaces ``ke in [ke_lo, ke_hi]``, ``be in [be_lo, be_hi]``.

One choice of ``kf, x1d, gamma1, gamma2`` that meets the paper's conditions (Lemma 5.1,
Sec. V a-e) at **every** plant of the box, or a ``DesignError`` naming the condition that
cannot hold across it, with the widest sub-interval that works. Units N, mm, s.

Each plant is certified by its **own** Lyapunov function ``V_F = z^T P_f z`` of Lemma 5.1,
``P_f = R(ke, be) diag(p1, p2) R^T`` (the paper's proof needs a V_F per plant; the controller
never uses P_f). ``certificate`` says which eigenvalue ratio a plant's P_f has:

* ``"fixed"``: ``p2/p1`` as given, at every plant (the paper's 400 for all of Table I);
* ``"per-plant"`` (default): the ratio at which the chosen kf is that plant's own Lemma 5.1
  midpoint ``B/A``, ``eps = p2/p1 = (1 + tau)/(kf ke + tau)``, ``tau = be^2/(ke^2 + be^2)``
  (per unit mass); kf is the paper's midpoint at the box's geometric centre with the given
  p1/p2. With a fixed ratio the Q_f > 0 interval of a plant is ``(1 ± sqrt(s))^2/(eps ke)``,
  about ±2 be/ke wide, so a fixed-ratio box can only span ke_hi/ke_lo of about 1 + 4 be/ke.

Per plant, per unit mass, with ``u = (be/ke)^2``, ``s = (1 - eps) u/(1 + u)`` (closed forms of
design.py's matrix expressions, derived from ``P_f/p1 = n n^T + eps t t^T``)::

    Q_f > 0        <=>  k- < kf < k+,   k± = (1 ± sqrt(s))^2 / (eps ke)
    (13)           <=>  eps (2 + u) < 1  <=>  gamma1_max > 0
    gamma1_max     = fd (1 - X),  X = sqrt(eps) (1 + u) / sqrt(u + eps)
    gamma2_min     = be v* = fd (1 - eps) u / (u + eps)
    x1d_min        = gamma2_min (kp + ke) / (kp ke)
    gamma2_max     = min(fP, fL),  fP = ke kp x1d/(kp + ke),
                     fL = fd (1 + sqrt(eps (1 + u)^2 / ((1 + eps u)(u + eps))))

Extremes over the box: branch and bound on (ke, be) sub-boxes with enclosures from the
monotonicity of each closed form in (ke, u, eps) (proved in docs/studies.md, section "Robust
design"); where a quantity is monotone in (ke, be) itself the first enclosure is the exact
corner value. Rule: kf the middle of the intersected interval ("fixed") or the centre plant's
midpoint ("per-plant"), x1d = 2 x1d_min, gamma1 and gamma2 the middles of the intersected
ranges: a degenerate box ``[ke, ke] x [be, be]`` reproduces ``design()``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import DesignError, InputError
from .design import MAX_P_RATIO, _positive, computed

CERTIFICATES = ("per-plant", "fixed")
RTOL = 1e-8  #: relative gap between the certified bound and the best plant found
SEARCH_RTOL = 1e-6  #: the same, for the designs tried by the widest-interval bisection
MAX_BOXES = 20_000  #: sub-boxes per extreme; then the bound is returned as it stands

Box = tuple[float, float, float, float]  #: ke_a, ke_b, be_a, be_b (per unit mass)


@dataclass(frozen=True, slots=True)
class Extreme:
    """Sup or inf of a per-plant quantity over the box (per unit mass)."""

    bound: float  #: certified: no plant of the box is beyond it (up to double rounding)
    best: float  #: the value at ``at``, a plant of the box (``|bound - best| <= rtol |best|``
    #: unless MAX_BOXES was reached)
    at: tuple[float, float]  #: (ke, be) of ``best``
    boxes: int  #: sub-boxes examined (1 = the first enclosure was exact: monotone in ke, be)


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


# ------------------------------------------------------------------ branch and bound
def _corners(b: Box) -> list[tuple[float, float]]:
    return [(b[0], b[2]), (b[0], b[3]), (b[1], b[2]), (b[1], b[3]),
            (math.sqrt(b[0] * b[1]), math.sqrt(b[2] * b[3]))]


def _split(b: Box) -> tuple[Box, Box]:
    """Halve the wider side (in log scale) at its geometric mean."""
    if math.log(b[1] / b[0]) >= math.log(b[3] / b[2]):
        m = math.sqrt(b[0] * b[1])
        return (b[0], m, b[2], b[3]), (m, b[1], b[2], b[3])
    m = math.sqrt(b[2] * b[3])
    return (b[0], b[1], b[2], m), (b[0], b[1], m, b[3])


def extreme(point: Callable[[float, float], float], upper: Callable[[Box], float],
            sense: int, box: Box, rtol: float = RTOL) -> Extreme:
    """Sup (``sense = 1``) or inf (``-1``) of ``point(ke, be)`` over ``box`` by branch and bound.

    ``upper(b)`` must bound ``sense * point`` from above on the sub-box ``b`` and equal it on a
    point box. Boxes whose bound is within ``rtol`` of the best value found are closed; the
    result's bound is the largest bound of a closed box (or of the open ones at MAX_BOXES)."""
    best, at = max((sense * point(k, b), (k, b)) for k, b in _corners(box))
    closed = -math.inf  # largest bound of a closed box
    heap = [(-upper(box), box)]
    n = 1
    while heap:
        U, b = -heap[0][0], heap[0][1]
        if U <= best + rtol * abs(best) or n >= MAX_BOXES:
            closed = max(closed, U)  # every open box is bounded by the top one
            break
        heapq.heappop(heap)
        if box_is_point(b):
            closed = max(closed, U)
            continue
        for c in _split(b):
            n += 1
            for k, e in _corners(c):
                v = sense * point(k, e)
                if v > best:
                    best, at = v, (k, e)
            uc = upper(c)
            if uc > best + rtol * abs(best):
                heapq.heappush(heap, (-uc, c))
            else:
                closed = max(closed, uc)
    return Extreme(sense * max(best, closed), sense * best, at, n)


def box_is_point(b: Box) -> bool:
    return b[0] == b[1] and b[2] == b[3]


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


# ------------------------------------------------------------------ result
@dataclass(frozen=True, slots=True)
class Condition:
    """One of the paper's conditions, made uniform over the box."""

    name: str  #: e.g. "kf < k+ (Q_f > 0)"
    field: str  #: the design field it constrains
    bound: float  #: the worst value over the box (certified; N, mm, mm/s or -)
    ke: float  #: worst-case plant [N/mm]
    be: float  #: worst-case plant [N*s/mm]
    margin: float  #: distance of the chosen value to ``bound`` (> 0: met at every plant)
    gap: float  #: |bound - value at (ke, be)|: how far the certified bound may be from the
    #: true extreme (0: attained, e.g. at a corner where the quantity is monotone in ke, be)
    boxes: int  #: sub-boxes examined by the branch and bound (1: the first enclosure was exact)


@dataclass(frozen=True, slots=True)
class RobustDesign:
    """The robust design. Forces in N, lengths in mm, velocities in mm/s."""

    ke_range: tuple[float, float]  #: [N/mm]
    be_range: tuple[float, float]  #: [N*s/mm]
    fd: float
    kp: float
    kd: float
    mass: float
    p1: float
    p2: float
    certificate: str  #: "per-plant" | "fixed" (the eigenvalue ratio of each plant's P_f)
    reference: tuple[float, float]  #: (ke, be) whose midpoint B/A is kf ("per-plant")
    ratio_range: tuple[float, float]  #: p1/p2 of the plants' P_f over the box (min, max)
    kf_range: tuple[float, float]  #: inside every plant's own Q_f > 0 interval
    kf: float
    v_max: float  #: smallest v* over the box: admissible impact velocity at every plant
    gamma1_range: tuple[float, float]
    gamma2_range: tuple[float, float]
    x1d_min: float
    x1d: float
    gamma1: float
    gamma2: float
    conditions: tuple[Condition, ...]

    def plant_ratio(self, ke: float, be: float) -> float:
        """p1/p2 of the P_f certifying the plant (ke [N/mm], be [N*s/mm])."""
        if self.certificate == "fixed":
            return self.p1 / self.p2
        m = self.mass
        return 1.0 / _witness(self.kf, ke / m, (be / ke) ** 2)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        d["conditions"] = [asdict(c) for c in self.conditions]
        return d


# ------------------------------------------------------------------ the design
def check_range(name: str, value: Any, error: type[InputError] = DesignError
                ) -> tuple[float, float]:
    """``[lo, hi]``: two finite real numbers with ``0 < lo <= hi``, else ``error(name, ...)``."""
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))
    if not ok:
        raise error(name, f"must be two numbers [lo, hi], got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise error(name, f"must be finite with 0 < lo <= hi, got [{lo:g}, {hi:g}]")
    return lo, hi


def _span(name: str, lo: float, hi: float) -> str:
    return f"{name} in [{lo:g}, {hi:g}]" if lo != hi else f"{name} = {lo:g}"


def _where(box: Box, m: float) -> str:
    return f"{_span('ke', box[0] * m, box[1] * m)}, {_span('be', box[2] * m, box[3] * m)}"


def _at(x: Extreme, m: float) -> str:
    return f"ke={x.at[0] * m:.6g}, be={x.at[1] * m:.6g}"


@lru_cache(maxsize=256)
def _robust(box: Box, fd: float, kp: float, kd: float, p1: float, p2: float, mass: float,
            kf: float | None, x1d: float | None, gamma1: float | None, gamma2: float | None,
            certificate: str, rtol: float = RTOL) -> RobustDesign:
    """The design for a validated box (per unit mass inside; user units in the result)."""
    m = mass
    fdm = fd / m
    eps0 = p2 / p1
    where = _where(box, m)
    ke_ref, be_ref = math.sqrt(box[0] * box[1]), math.sqrt(box[2] * box[3])
    u_lo, u_hi = (box[2] / box[1]) ** 2, (box[3] / box[0]) ** 2
    if not (u_lo > 0 and math.isfinite(u_hi) and math.isfinite(fdm) and fdm > 0):
        raise FloatingPointError(f"(be/ke)^2 in [{u_lo:g}, {u_hi:g}], fd/m = {fdm:g}")
    conds: list[Condition] = []

    def ext(q: tuple[Callable[[float, float], float], Callable[[Box], float], int]) -> Extreme:
        return extreme(*q, box, rtol)

    def cond(name: str, field: str, x: Extreme, margin: float, scale: float = 1.0) -> None:
        conds.append(Condition(name, field, x.bound * scale, x.at[0] * m, x.at[1] * m,
                               margin * scale, abs(x.bound - x.best) * scale, x.boxes))

    # -- kf: Q_f > 0 at every plant with its own P_f
    if certificate == "fixed":
        pl = _Plants(fdm, kp, certificate, eps0, 0.0)
        lo, hi = _k_minus_sup(box, eps0), ext(pl.quantities(0.0)["k_plus"])
        if not lo.bound < hi.bound:
            raise DesignError(
                "kf", f"no force gain makes V_F decrease at every plant of {where} with "
                f"p1/p2 = {1 / eps0:.4g}: Q_f > 0 needs kf > {lo.bound:.6g} ({_at(lo, m)}) and "
                f"kf < {hi.bound:.6g} ({_at(hi, m)})")
        kf_v = 0.5 * (lo.bound + hi.bound) if kf is None else kf
        if not lo.bound < kf_v < hi.bound:
            raise DesignError("kf", f"{kf_v:g} is outside ({lo.bound:.6g}, {hi.bound:.6g}) "
                                    f"where Q_f > 0 at every plant of {where}")
        ratio_range = (1 / eps0, 1 / eps0)
    else:
        tau = be_ref**2 / (ke_ref**2 + be_ref**2)
        kf_v = (1 + (1 - eps0) * tau) / (eps0 * ke_ref) if kf is None else kf
        if not (math.isfinite(kf_v) and kf_v > 0):
            raise FloatingPointError(f"kf = {kf_v!r}")
        if not kf_v * box[0] > 1.0:
            raise DesignError("kf", f"{kf_v:g} is too small for ke = {box[0] * m:g}: a plant's "
                                    "P_f needs p1 > p2, i.e. kf ke/m > 1")
        pl = _Plants(fdm, kp, certificate, eps0, kf_v)
        q = pl.quantities(0.0)
        e_hi, e_lo = ext(q["eps_max"]), ext(q["eps_min"])
        ratio_range = (1 / e_hi.bound, 1 / e_lo.bound)
        if ratio_range[1] > MAX_P_RATIO:
            raise DesignError("kf", f"{kf_v:g} needs p1/p2 = {ratio_range[1]:.3g} > "
                                    f"{MAX_P_RATIO:g} at {_at(e_lo, m)} (P_f numerically "
                                    "singular)")
        # kf is each plant's own midpoint (1 + s)/(eps ke): the plant's interval is
        # kf (1 ± sqrt(s))^2/(1 + s), narrowest where s is smallest
        sm = ext(q["s"])

        def ends(s_: float) -> tuple[float, float]:
            return (kf_v * (1 - math.sqrt(s_)) ** 2 / (1 + s_),
                    kf_v * (1 + math.sqrt(s_)) ** 2 / (1 + s_))

        (b_lo, b_hi), (v_lo, v_hi) = ends(sm.bound), ends(sm.best)
        lo = Extreme(b_lo, v_lo, sm.at, sm.boxes)
        hi = Extreme(b_hi, v_hi, sm.at, sm.boxes)
    kf_range = (lo.bound, hi.bound)
    cond("kf > k- (Q_f > 0)", "kf", lo, kf_v - lo.bound)
    cond("kf < k+ (Q_f > 0)", "kf", hi, hi.bound - kf_v)
    q = pl.quantities(0.0)

    # -- gamma1 in [0, inf gamma1_max]; gamma1_max > 0 is condition (13)
    g1 = ext(q["gamma1_max"])
    if not g1.bound > 0:
        raise DesignError(
            "p1" if certificate == "fixed" else "kf",
            f"condition (13) a/c < 2 ke/be fails at {_at(g1, m)} (gamma1 range [0, "
            f"{g1.bound * m:.4g}] N) over {where}; "
            + ("increase p1/p2" if certificate == "fixed" else "increase kf"))
    g1_v = 0.5 * g1.bound if gamma1 is None else gamma1 / m
    tol = 1e-12 * max(1.0, fdm)
    if not -tol <= g1_v <= g1.bound + tol:
        raise DesignError("gamma1", f"{g1_v * m:g} N is outside [0, {g1.bound * m:.6g}] N, the "
                                    f"range at every plant of {where} (binding at {_at(g1, m)})")
    cond("gamma1 <= gamma1_max (L(r_max) stays in force mode)", "gamma1", g1, g1.bound - g1_v, m)

    # -- x1d >= sup x1d_min; gamma2 in [sup be v*, inf min(fP, fL)]
    g2lo, xm = ext(q["gamma2_min"]), ext(q["x1d_min"])
    x1d_v = 2 * xm.bound if x1d is None else x1d
    if x1d_v < xm.bound * (1 - 1e-12):
        raise DesignError("x1d", f"{x1d_v:g} mm is below x1d_min = {xm.bound:.6g} mm at "
                                 f"{_at(xm, m)}: that plant's in-contact position equilibrium "
                                 "would never reach gamma2_min")
    cond("x1d >= x1d_min", "x1d", xm, x1d_v - xm.bound)
    q = pl.quantities(x1d_v)
    fp, fl = ext(q["f_position"]), ext(q["f_level"])
    g2hi = fp if fp.bound <= fl.bound else fl
    if not g2hi.bound > g2lo.bound:
        raise DesignError("gamma2", f"empty range [{g2lo.bound * m:.4g}, {g2hi.bound * m:.4g}] "
                                    f"N over {where}: gamma2 >= be v* needs "
                                    f">= {g2lo.bound * m:.4g} N ({_at(g2lo, m)}), gamma2 <= "
                                    f"{g2hi.bound * m:.4g} N ({_at(g2hi, m)})")
    g2_v = 0.5 * (g2lo.bound + g2hi.bound) if gamma2 is None else gamma2 / m
    if not g2lo.bound - tol <= g2_v <= g2hi.bound + tol:
        raise DesignError("gamma2", f"{g2_v * m:g} N is outside [{g2lo.bound * m:.6g}, "
                                    f"{g2hi.bound * m:.6g}] N, the range at every plant of "
                                    f"{where}")
    if not g1_v < g2_v:
        raise DesignError("gamma1", f"gamma1 = {g1_v * m:g} N must be < gamma2 = {g2_v * m:g} N")
    cond("gamma2 >= be v* (switch after impact)", "gamma2", g2lo, g2_v - g2lo.bound, m)
    cond("gamma2 <= fP (position loop reaches it)", "gamma2", fp, fp.bound - g2_v, m)
    cond("gamma2 <= largest force on L(r_max)", "gamma2", fl, fl.bound - g2_v, m)
    v = ext(q["v_max"])
    return RobustDesign(
        ke_range=(box[0] * m, box[1] * m), be_range=(box[2] * m, box[3] * m), fd=fd, kp=kp,
        kd=kd, mass=m, p1=p1, p2=p2, certificate=certificate,
        reference=(ke_ref * m, be_ref * m), ratio_range=ratio_range, kf_range=kf_range,
        kf=kf_v, v_max=v.bound, gamma1_range=(0.0, g1.bound * m),
        gamma2_range=(g2lo.bound * m, g2hi.bound * m), x1d_min=xm.bound, x1d=x1d_v,
        gamma1=g1_v * m, gamma2=g2_v * m, conditions=tuple(conds))


def robust_design(ke_range: Any, be_range: Any, fd: float, kp: float = 2.0, kd: float = 0.5,
                  p1: float = 2.0, p2: float = 0.005, mass: float = 1.0,
                  kf: float | None = None, x1d: float | None = None,
                  gamma1: float | None = None, gamma2: float | None = None,
                  certificate: str = "per-plant") -> RobustDesign:
    """One design for every (ke, be) of ``ke_range x be_range`` [N/mm] x [N*s/mm], or a
    ``DesignError`` naming the condition and the widest sub-interval that works; given
    ``kf, x1d, gamma1, gamma2`` are checked instead of chosen."""
    ke_lo, ke_hi = check_range("ke_range", ke_range)
    be_lo, be_hi = check_range("be_range", be_range)
    for name, val in (("fd", fd), ("kp", kp), ("kd", kd), ("p1", p1), ("p2", p2),
                      ("mass", mass)):
        _positive(name, val)
    for name, opt in (("kf", kf), ("x1d", x1d)):
        if opt is not None:
            _positive(name, opt)
    for name, opt in (("gamma1", gamma1), ("gamma2", gamma2)):
        if opt is not None and not (math.isfinite(opt) and opt >= 0):
            raise DesignError(name, f"must be a finite number >= 0, got {opt!r}")
    if certificate not in CERTIFICATES:
        raise DesignError("certificate", f"must be one of {', '.join(map(repr, CERTIFICATES))}, "
                                         f"got {certificate!r}")
    if not p1 > p2:
        raise DesignError("p1", f"condition (13) needs p1 > p2, got p1={p1}, p2={p2}")
    if p1 / p2 > MAX_P_RATIO:
        raise DesignError("p1", f"p1/p2 = {p1 / p2:.3g} exceeds {MAX_P_RATIO:g}: P_f is "
                                "numerically singular")
    m = float(mass)
    box = (ke_lo / m, ke_hi / m, be_lo / m, be_hi / m)
    args = (float(fd), float(kp), float(kd), float(p1), float(p2), m,
            None if kf is None else float(kf), None if x1d is None else float(x1d),
            None if gamma1 is None else float(gamma1), None if gamma2 is None else float(gamma2),
            certificate)
    return computed(lambda: _refusing(box, args), f"{_where(box, m)}, fd = {fd:g}, mass = {m:g}")


def _refusing(box: Box, args: tuple[Any, ...]) -> RobustDesign:
    """The design, or its refusal ended by the widest sub-interval that works."""
    try:
        return _robust(box, *args)
    except DesignError as e:
        if box_is_point(box):
            raise
        raise DesignError(e.field, f"{e.message}; {widest(box, args)}") from None


def _feasible(box: Box, args: tuple[Any, ...]) -> bool:
    try:
        _robust(box, *args, SEARCH_RTOL)
    except (DesignError, ArithmeticError, ValueError):
        return False
    return True


def widest_interval(box: Box, args: tuple[Any, ...], side: str
                    ) -> tuple[float, float] | None:
    """Widest feasible sub-interval of one range keeping one end (per unit mass), by bisection
    on the other end in log scale. ``side``: "ke_lo", "ke_hi", "be_lo", "be_hi" = the end kept;
    None if even the degenerate interval at that end fails."""
    ke = side.startswith("ke")
    lo, hi = (box[0], box[1]) if ke else (box[2], box[3])
    keep_lo = side.endswith("lo")

    def sub(x: float) -> Box:
        a, b = (lo, x) if keep_lo else (x, hi)
        return (a, b, box[2], box[3]) if ke else (box[0], box[1], a, b)

    good, bad = (lo, hi) if keep_lo else (hi, lo)
    if not _feasible(sub(good), args):
        return None
    for _ in range(60):
        mid = math.sqrt(good * bad)
        if abs(math.log(bad / good)) < 1e-9:
            break
        if _feasible(sub(mid), args):
            good = mid
        else:
            bad = mid
    b = sub(good)
    return (b[0], b[1]) if ke else (b[2], b[3])


def _round_in(x: float, up: bool) -> float:
    """x to 6 significant digits, rounded towards the inside of a feasible interval."""
    if x == 0:
        return 0.0
    e = math.floor(math.log10(abs(x))) - 5
    f = (math.ceil if up else math.floor)(x / 10.0**e)
    return float(f"{f * 10.0**e:.6g}")


def widest(box: Box, args: tuple[Any, ...]) -> str:
    """The sentence a refusal ends with: the widest sub-interval that works."""
    m = args[5]
    ke_span, be_span = box[0] != box[1], box[2] != box[3]
    sides = ([("ke_lo", "ke", box[0]), ("ke_hi", "ke", box[1])] if ke_span else []) + \
            ([("be_lo", "be", box[2]), ("be_hi", "be", box[3])] if be_span else [])
    for side, name, end in sides:
        r = widest_interval(box, args, side)
        if r is not None:
            keep_lo = side.endswith("lo")
            a = r[0] * m if keep_lo else _round_in(r[0] * m, up=True)
            b = _round_in(r[1] * m, up=False) if keep_lo else r[1] * m
            other = (_span("be", box[2] * m, box[3] * m) if name == "ke"
                     else _span("ke", box[0] * m, box[1] * m))
            return (f"the widest {name} interval containing {end * m:g} that works is "
                    f"[{a:.6g}, {b:.6g}] ({other})")
    return "no sub-interval of the ranges works (each end fails alone)"


def describe(rd: RobustDesign) -> list[str]:
    """What a human-readable ``hyforce design --ke LO:HI --be LO:HI`` prints."""
    ke, be = rd.ke_range, rd.be_range
    lines = [
        f"robust design for ke in [{ke[0]:g}, {ke[1]:g}] N/mm, be in [{be[0]:g}, {be[1]:g}] "
        f"N*s/mm, fd = {rd.fd:g} N, kp = {rd.kp:g}, kd = {rd.kd:g}, mass = {rd.mass:g} N*s^2/mm",
        f"  certificate   {rd.certificate}: each plant's P_f has p1/p2 in "
        f"[{rd.ratio_range[0]:.6g}, {rd.ratio_range[1]:.6g}]"
        + (f" (kf = midpoint at ke = {rd.reference[0]:.6g}, be = {rd.reference[1]:.6g})"
           if rd.certificate == "per-plant" else ""),
        f"  kf            {rd.kf:.6g}   inside every plant's Q_f > 0 interval "
        f"({rd.kf_range[0]:.6g}, {rd.kf_range[1]:.6g})",
        f"  v* (max impact velocity at every plant)  {rd.v_max:.6g} mm/s",
        f"  gamma1        {rd.gamma1:.6g} N   range [{rd.gamma1_range[0]:.6g}, "
        f"{rd.gamma1_range[1]:.6g}]",
        f"  gamma2        {rd.gamma2:.6g} N   range [{rd.gamma2_range[0]:.6g}, "
        f"{rd.gamma2_range[1]:.6g}]",
        f"  x1d           {rd.x1d:.6g} mm   (x1d_min = {rd.x1d_min:.6g} mm)",
        "  conditions (worst plant, margin):",
    ]
    for c in rd.conditions:
        lines.append(f"    {c.name:<52} worst {c.bound:.6g} at ke={c.ke:.6g}, be={c.be:.6g}; "
                     f"margin {c.margin:.4g}")
    return lines
