"""The robust design search: one kf, x1d, gamma1, gamma2 for every plant of a (ke, be) box.

Rule: kf the middle of the intersected Q_f > 0 interval ("fixed") or the centre plant's
midpoint ("per-plant"), x1d = 2 x1d_min, gamma1 and gamma2 the middles of the intersected
ranges: a degenerate box ``[ke, ke] x [be, be]`` reproduces ``design()``. A refusal names the
condition and ends with the widest sub-interval that works (bisection in log scale).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

from ...errors import DesignError, InputError
from ..design import MAX_P_RATIO, _positive, computed
from .bounds import RTOL, Box, Extreme, box_is_point, extreme
from .conditions import CERTIFICATES, _k_minus_sup, _Plants
from .result import Condition, RobustDesign

SEARCH_RTOL = 1e-6  #: bounds.RTOL for the designs tried by the widest-interval bisection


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
