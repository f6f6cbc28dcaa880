"""Design procedure: Lemma 5.1 and Section V (a-e) of Carloni et al. (ACC 2007).

All quantities in the paper's units (N, mm, s) **per unit mass**: a plant of apparent
mass ``m`` [N*s^2/mm] is designed with ``ke/m, be/m, fd/m`` and the resulting forces are
multiplied back by ``m`` (the formulas are invariant under that common scaling; gains
kp, kd stay per unit mass, kf is dimensionless).

Force loop in contact, ``z = (x1 - x1F, x2)``, ``x1F = fd/ke``::

    z' = A z,  A = [[0, 1], [-kf*ke, -kf*be]]

Lemma 5.1: ``beta = atan(-ke/be)``, ``R = [[-sin b, -cos b], [cos b, -sin b]]``,
``P_f = R diag(p1, p2) R^T = [[a, c], [c, b]]`` with ``p1 > p2 > 0``; ``V_F = z^T P_f z``
decreases (``Q_f > 0``) exactly for ``kf`` in ``(k-, k+)``,
``k± = (B ± sqrt(B^2 - A a^2)) / A``, ``A = (b ke - c be)^2``,
``B = -2 c^2 ke + a b ke + a c be``; the paper's choice is the midpoint ``B/A``.

Section V: ``r_max = x1F^2 (ab - c^2)/b``, ``v* = c x1F / b`` (max impact velocity),
``gamma1 in [0, fd - sqrt(r_max n^T P_f^-1 n)]``, ``gamma2_min = be v*``,
``x1d_min = (kp + ke) gamma2_min / (kp ke)``,
``gamma2_max = ke min(kp x1d/(kp + ke), x1F + sqrt(r_max/a))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ..errors import DesignError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


@dataclass(frozen=True, slots=True)
class DesignRequest:
    """Inputs of the design [N, mm, s]; ``None`` means "choose by the paper's rule"."""

    ke: float  #: environment stiffness [N/mm]
    be: float  #: environment damping [N*s/mm]
    fd: float  #: desired contact force [N]
    kp: float = 2.0  #: position gain [N/mm per unit mass]
    kd: float = 0.5  #: position damping [N*s/mm per unit mass]
    p1: float = 2.0  #: eigenvalue of P_f along (ke, be)
    p2: float = 0.005  #: eigenvalue of P_f along (1/ke, -1/be); p1/p2 = 400 in the paper
    mass: float = 1.0  #: apparent mass [N*s^2/mm]
    kf: float | None = None  #: force gain (default: midpoint B/A)
    x1d: float | None = None  #: position set-point [mm] (default: 2 x1d_min)
    gamma1: float | None = None  #: lower threshold [N] (default: middle of its range)
    gamma2: float | None = None  #: upper threshold [N] (default: middle of its range)


@dataclass(frozen=True, slots=True)
class Design:
    """Result of the design procedure. Forces in N, lengths in mm, velocities in mm/s."""

    ke: float
    be: float
    fd: float
    kp: float
    kd: float
    mass: float
    P: tuple[tuple[float, float], tuple[float, float]]  #: P_f (per unit mass)
    kf_range: tuple[float, float]  #: open interval where Q_f > 0
    kf: float
    r_max: float  #: largest level of V_F = z^T P_f z inside x1 >= 0
    v_max: float  #: maximum admissible impact velocity v* [mm/s]
    gamma1_range: tuple[float, float]  #: [N]
    gamma2_range: tuple[float, float]  #: [N]
    x1d_min: float  #: [mm]
    x1d: float  #: [mm]
    gamma1: float  #: [N]
    gamma2: float  #: [N]
    x1F: float  #: force-loop equilibrium fd/ke [mm]
    xP: float  #: in-contact position-loop equilibrium kp x1d/(kp + ke) [mm] (unit mass)
    fP: float  #: force at xP [N]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["P"] = [list(row) for row in self.P]
        for k in ("kf_range", "gamma1_range", "gamma2_range"):
            d[k] = list(d[k])
        return d


MAX_P_RATIO = 1e12  #: largest p1/p2 accepted: the condition number of P_f


def lyapunov_matrix(ke: float, be: float, p1: float, p2: float) -> np.ndarray:
    """``P_f = R diag(p1, p2) R^T`` of Lemma 5.1 (per unit mass)."""
    beta = math.atan(-ke / be)
    s, c = math.sin(beta), math.cos(beta)
    R = np.array([[-s, -c], [c, -s]])
    return R @ np.diag([p1, p2]) @ R.T


def q_matrix(P: np.ndarray, ke: float, be: float, kf: float) -> np.ndarray:
    """``Q_f`` with ``V_F' = -z^T Q_f z`` for the force loop (per unit mass)."""
    A = np.array([[0.0, 1.0], [-kf * ke, -kf * be]])
    return -(A.T @ P + P @ A)


def _kf_terms(P: np.ndarray, ke: float, be: float) -> tuple[float, float, float]:
    """``(A, B, disc)``: ``Q_f > 0`` iff ``A kf^2 - 2 B kf + a^2 < 0``, ``disc = B^2 - A a^2``;
    the default gain is the middle ``B/A`` of the interval."""
    a, b, c = float(P[0, 0]), float(P[1, 1]), float(P[0, 1])
    A = (b * ke - c * be) ** 2
    B = -2 * c**2 * ke + a * b * ke + a * c * be
    return A, B, B * B - A * a * a


def kf_interval(P: np.ndarray, ke: float, be: float) -> tuple[float, float]:
    """Open interval ``(k-, k+)`` of force gains with ``Q_f > 0``; raises if empty."""
    A, B, disc = _kf_terms(P, ke, be)
    if A <= 0 or B <= 0 or disc <= 0:
        raise DesignError(
            "kf", f"no force gain makes V_F decrease (Q_f > 0 has no solution; B^2 - A a^2 = "
            f"{disc:.3g}); increase p1/p2"
        )
    r = math.sqrt(disc)
    return ((B - r) / A, (B + r) / A)


def level_set(ke: float, be: float, fd: float, p1: float, p2: float
              ) -> tuple[np.ndarray, float, float, float]:
    """``(P_f, x1F, r_max, v*)`` per unit mass: the largest level set of V_F inside x1 >= 0
    touches x1 = 0 at (0, v*)."""
    P = lyapunov_matrix(ke, be, p1, p2)
    a, b, c = float(P[0, 0]), float(P[1, 1]), float(P[0, 1])
    x1F = fd / ke
    return P, x1F, x1F**2 * (a * b - c * c) / b, c * x1F / b


def portrait(ke: float, be: float, fd: float, kp: float, x1d: float, gamma1: float,
             gamma2: float, p1: float = 2.0, p2: float = 0.005, mass: float = 1.0
             ) -> dict[str, Any]:
    """What a phase portrait draws, for any gains (designed or not)."""
    P, x1F, r_max, _ = level_set(ke / mass, be / mass, fd / mass, p1, p2)
    xP = kp * x1d / (kp + ke / mass)
    return {"ke": ke, "be": be, "fd": fd, "P": P.tolist(), "x1F": x1F, "r_max": r_max,
            "xP": xP, "gamma1": gamma1, "gamma2": gamma2}


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise DesignError(name, f"must be a finite number > 0, got {value!r}")


def design(req: DesignRequest | None = None, /, **fields: float | None) -> Design:
    """Run Lemma 5.1 and Section V a-e: ``design(DesignRequest(...))`` or
    ``design(ke=10, be=0.3, fd=5, ...)`` with the request's fields (N, mm, s). Refuse an
    infeasible request with ``DesignError`` naming the field or condition, and one whose
    numbers overflow or underflow double precision (field ``design``)."""
    if req is None:
        req = DesignRequest(**fields)  # type: ignore[arg-type]
    elif fields:
        raise TypeError("design() takes a DesignRequest or its fields, not both")
    for name in ("ke", "be", "fd", "kp", "kd", "p1", "p2", "mass"):
        _positive(name, getattr(req, name))
    if not req.p1 > req.p2:
        raise DesignError("p1", f"condition (13) needs p1 > p2, got p1={req.p1}, p2={req.p2}")
    if req.p1 / req.p2 > MAX_P_RATIO:
        raise DesignError("p1", f"p1/p2 = {req.p1 / req.p2:.3g} exceeds {MAX_P_RATIO:g}: P_f is "
                                "numerically singular (its inverse and level sets lose all digits)")
    return computed(lambda: _design(req),
                    f"ke={req.ke:g}, be={req.be:g}, fd={req.fd:g}, mass={req.mass:g}, "
                    f"kp={req.kp:g}, p1={req.p1:g}, p2={req.p2:g}")


T = TypeVar("T", bound="DataclassInstance")


def computed(compute: Callable[[], T], where: str) -> T:
    """``compute()`` (a dataclass result), or ``DesignError('design')`` naming ``where`` when it
    overflows or underflows double precision or any of its numbers is not finite."""
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            out = compute()
    except DesignError:
        raise
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as e:
        why = f"{type(e).__name__}: {e}"
    else:
        if all(math.isfinite(v) for v in _floats(asdict(out))):
            return out
        why = "a non-finite result"
    raise DesignError("design", f"not computable in double precision ({why}) for {where}")


def _floats(v: Any) -> list[float]:
    """Every float in a nested dict / list / tuple."""
    if isinstance(v, float):
        return [v]
    if isinstance(v, dict):
        v = list(v.values())
    if isinstance(v, (list, tuple)):
        return [x for item in v for x in _floats(item)]
    return []


def _design(req: DesignRequest) -> Design:
    m = req.mass
    ke, be, fd = req.ke / m, req.be / m, req.fd / m  # per unit mass
    kp, kd = req.kp, req.kd
    # everything but the scale of P_f and of its levels depends on p2/p1 only: compute with
    # P_f/p1 (no overflow or underflow whatever the scale of p1, p2), report P_f and r_max
    P, x1F, r_max, v_max = level_set(ke, be, fd, 1.0, req.p2 / req.p1)
    a, b, c = float(P[0, 0]), float(P[1, 1]), float(P[0, 1])
    if not a / c < 2 * ke / be:
        raise DesignError(
            "p1", f"condition (13) a/c < 2 ke/be fails ({a / c:.4g} >= {2 * ke / be:.4g}); "
            "increase p1/p2"
        )
    k_lo, k_hi = kf_interval(P, ke, be)
    if req.kf is None:
        A, B, _ = _kf_terms(P, ke, be)
        kf = B / A
    else:
        kf = float(req.kf)
        _positive("kf", kf)
        if not k_lo < kf < k_hi:
            raise DesignError(
                "kf", f"{kf:g} is outside the admissible interval ({k_lo:.6g}, {k_hi:.6g}) "
                "where Q_f > 0"
            )
    n = np.array([ke, be])
    g1_max = fd - math.sqrt(r_max * float(n @ np.linalg.solve(P, n)))
    if not g1_max > 0:
        raise DesignError("gamma1", f"empty range [0, {g1_max * m:.4g}] N (condition (13))")
    g2_min = be * v_max
    x1d_min = (kp + ke) * g2_min / (kp * ke)
    if req.x1d is None:
        x1d = 2 * x1d_min
    else:
        x1d = float(req.x1d)
        _positive("x1d", x1d)
        if x1d < x1d_min * (1 - 1e-12):
            raise DesignError(
                "x1d", f"{x1d:g} mm is below x1d_min = {x1d_min:.6g} mm: the in-contact position "
                "equilibrium would never reach gamma2_min"
            )
    s = x1F + math.sqrt(r_max / a)
    g2_max = ke * min(kp * x1d / (kp + ke), s)
    if not g2_max > g2_min:
        raise DesignError("gamma2", f"empty range [{g2_min * m:.4g}, {g2_max * m:.4g}] N")
    g1 = 0.5 * g1_max if req.gamma1 is None else float(req.gamma1) / m
    g2 = 0.5 * (g2_min + g2_max) if req.gamma2 is None else float(req.gamma2) / m
    tol = 1e-12 * max(1.0, fd)
    if not -tol <= g1 <= g1_max + tol:
        raise DesignError(
            "gamma1", f"{g1 * m:g} N is outside its range [0, {g1_max * m:.6g}] N"
        )
    if not g2_min - tol <= g2 <= g2_max + tol:
        raise DesignError(
            "gamma2", f"{g2 * m:g} N is outside its range [{g2_min * m:.6g}, {g2_max * m:.6g}] N"
        )
    if not g1 < g2:
        raise DesignError("gamma1", f"gamma1 = {g1 * m:g} N must be < gamma2 = {g2 * m:g} N")
    xP = kp * x1d / (kp + ke)
    p1 = req.p1
    return Design(
        ke=req.ke, be=req.be, fd=req.fd, kp=kp, kd=kd, mass=m,
        P=((a * p1, c * p1), (c * p1, b * p1)), kf_range=(k_lo, k_hi), kf=kf,
        r_max=r_max * p1, v_max=v_max,
        gamma1_range=(0.0, g1_max * m), gamma2_range=(g2_min * m, g2_max * m),
        x1d_min=x1d_min, x1d=x1d, gamma1=g1 * m, gamma2=g2 * m,
        x1F=x1F, xP=xP, fP=ke * xP * m,
    )
