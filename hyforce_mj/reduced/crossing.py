"""Exact location of linear guards along the closed-form flows (``flows.Flow``).

Guards are affine, ``g(x) = c1*x1 + c2*x2 + d`` (``flows.LinearGuard``); the first crossing
to ``g >= 0`` is located semi-analytically. Along the flow, ``g' = c.(A x + b)`` solves the
same homogeneous equation ``u'' + a1*u' + a0*u = 0``, so the critical points of ``g`` (zeros
of ``g'``) are known in closed form: every ``pi/w`` after a first one for an oscillatory cell,
at most one otherwise. Between consecutive critical points ``g`` is monotone, so the first
crossing is in the first such interval where ``g`` rises from below 0 to >= 0 (grazing
maxima included), and a bracketed Newton iteration on the closed-form ``g, g'`` refines it
to machine precision. For a decaying oscillation the maxima of ``g`` only decrease, so a
first maximum below 0 proves there is no crossing at all.
"""

from __future__ import annotations

import math

import numpy as np

from .flows import Flow, LinearGuard

_EPS = float(np.finfo(float).eps)
_MAX_ITER = 200  # refinement iterations (bracketed: bisection guarantees ~60 at worst)


def critical_times(flow: Flow, r0: float, v0: float) -> tuple[float, float]:
    """Zeros in ``t > 0`` of ``u'' + a1*u' + a0*u = 0`` with ``u(0) = r0``, ``u'(0) = v0``.

    Returns ``(t1, period)``: the first positive zero and the spacing of the next ones
    (``pi/w``) for an oscillatory flow, ``(t1, inf)`` otherwise (at most one zero);
    ``t1 = inf`` when there is none (``u`` identically 0 included). With ``C, S`` =
    ``cos(wt), sin(wt)/w`` (``cosh, sinh/s``; ``1, t``), ``u e^{-sigma t} = r0*C + q*S``,
    ``q = v0 - sigma*r0``.
    """
    sig, s = flow._sig, flow._s
    q = v0 - sig * r0
    if flow._d < 0.0:
        if r0 == 0.0 and q == 0.0:
            return math.inf, math.inf
        half = math.pi / s
        # r0*cos(wt) + (q/w)*sin(wt) = R*cos(wt - phase): zeros at wt = phase + pi/2 + k*pi
        t1 = ((math.atan2(q / s, r0) + 0.5 * math.pi) % math.pi) / s
        return (t1 if t1 > 0.0 else half), half
    if q == 0.0:
        return math.inf, math.inf
    rho = -r0 / q  # zero where tanh(s t)/s = rho (t = rho when s = 0)
    if not rho > 0.0:
        return math.inf, math.inf
    if s == 0.0:
        return rho, math.inf
    x = rho * s
    return (math.atanh(x) / s if x < 1.0 else math.inf), math.inf


def _refine(flow: Flow, x1: float, x2: float, g: LinearGuard, lo: float, hi: float,
            glo: float, ghi: float, mlo: float, mhi: float) -> float:
    """Root of ``g`` on ``[lo, hi]`` where ``g`` increases from ``glo < 0`` to ``ghi >= 0``
    (slopes ``mlo``, ``mhi`` at the ends).

    Start: the root of the cubic Hermite interpolant of the ends. Then Halley (Newton) on
    the closed-form ``g, g', g''`` inside the shrinking bracket, with a bisection step
    whenever a step would leave it or does not halve (as ``rtsafe``), until a step of a
    few ulps. The time returned is one where the computed ``g`` is ``>= 0`` (so the state
    there is in the guard's closed set): at most a few ulps past the root."""
    c1, c2, d = g.c1, g.c2, g.d
    a0, a1, b0 = flow.a0, flow.a1, flow.b0
    span = hi - lo
    dg = ghi - glo
    u = -glo / dg  # false position, then Newton on the Hermite cubic in u = (t - lo)/span
    ml, mh = mlo * span, mhi * span
    for _ in range(4):
        u2 = u * u
        hv = glo + dg * u2 * (3.0 - 2.0 * u) + u * (1.0 - u) * (ml * (1.0 - u) - mh * u)
        hd = 6.0 * dg * u * (1.0 - u) + ml * (1.0 - u) * (1.0 - 3.0 * u) + mh * u * (3.0 * u - 2.0)
        if not hd > 0.0:
            break
        un = u - hv / hd
        if not 0.0 < un < 1.0:
            break
        u = un
    t = lo + u * span
    if not lo < t < hi:
        t = 0.5 * (lo + hi)
    dx = dxold = span
    for _ in range(_MAX_ITER):
        y1, y2 = flow.at(x1, x2, t)
        gt = c1 * y1 + c2 * y2 + d
        if gt < 0.0:
            lo = t
        else:
            hi = t
            if gt == 0.0:
                return t
        acc = -a0 * y1 - a1 * y2 + b0
        gp = c1 * y2 + c2 * acc
        if gp > 0.0:  # Halley's step (g'' in closed form too), Newton's if it disagrees much
            newton = gt / gp
            den = 1.0 - 0.5 * newton * (c1 * acc + c2 * (-a0 * y2 - a1 * acc)) / gp
            step = newton / den if den > 0.5 else newton
            tn = t - step
        else:
            step = tn = math.nan
        if lo <= tn <= hi and abs(2.0 * step) <= abs(dxold):
            dxold, dx = dx, step
        else:
            dxold, dx = dx, 0.5 * (hi - lo)
            tn = lo + dx
        if hi - lo <= 2.0 * _EPS * hi:
            return hi
        if abs(tn - t) <= 2.0 * _EPS * abs(t):
            break
        t = tn
    # converged to within ulps of the root: the first of a few points >= t (ulp steps,
    # doubling) where g >= 0, else the bracket's upper end
    if gt >= 0.0:
        return t
    step = max(tn - t, math.ulp(t))
    for _ in range(8):
        t = t + step
        if t >= hi:
            break
        y1, y2 = flow.at(x1, x2, t)
        if c1 * y1 + c2 * y2 + d >= 0.0:
            return t
        step *= 2.0
    return hi


def _refine_osc(flow: Flow, x1: float, x2: float, g: LinearGuard, lo: float, hi: float,
                glo: float, ghi: float) -> float:
    """:func:`_refine` for an oscillatory flow, on its modal form: ``g - g_eq`` is
    ``e^{sigma t} (P cos wt + Q sin wt)``, so Newton's iterations cost one exp, cos and sin
    each; the result is then checked (and if need be moved up by a few ulps) on the
    closed-form state itself, so that the computed ``g`` there is ``>= 0`` as in
    :func:`_refine` (which it falls back to if that fails)."""
    a0, a1, b0, sig, w = flow.a0, flow.a1, flow.b0, flow._sig, flow._s
    c1, c2, d = g.c1, g.c2, g.d
    ge = c1 * (b0 / a0) + d
    p = c1 * x1 + c2 * x2 + d - ge
    q = (c1 * x2 + c2 * (-a0 * x1 - a1 * x2 + b0) - sig * p) / w
    dp, dq = sig * p + w * q, sig * q - w * p  # g' = e^{sigma t} (dp cos wt + dq sin wt)
    blo, bhi = lo, hi
    t = lo - glo * (hi - lo) / (ghi - glo)  # false position start
    if not lo < t < hi:
        t = 0.5 * (lo + hi)
    dxold = hi - lo
    exp, cos, sin = math.exp, math.cos, math.sin
    for _ in range(_MAX_ITER):
        e, c, sn = exp(sig * t), cos(w * t), sin(w * t)
        gt = ge + e * (p * c + q * sn)
        if gt < 0.0:
            lo = t
        elif gt > 0.0:
            hi = t
        else:
            break
        gp = e * (dp * c + dq * sn)
        step = gt / gp if gp > 0.0 else math.nan
        tn = t - step
        if lo <= tn <= hi and abs(2.0 * step) <= abs(dxold):
            dxold = step
        else:
            dxold = 0.5 * (hi - lo)
            tn = lo + dxold
        if abs(tn - t) <= 2.0 * _EPS * abs(t) or hi - lo <= 2.0 * _EPS * hi:
            t = tn
            break
        t = tn
    # on the closed form: the first of t and a few points above it (ulp steps, doubling)
    # where g >= 0
    step = math.ulp(t)
    for _ in range(10):
        if not blo < t < bhi:
            break
        y1, y2 = flow.at(x1, x2, t)
        if c1 * y1 + c2 * y2 + d >= 0.0:
            return t
        t += step
        step *= 2.0
    return _refine(flow, x1, x2, g, blo, bhi, glo, ghi, 0.0, 0.0)


_Bracket = tuple[float, float, float, float, float, float]  # lo, hi, g(lo), g(hi), g'(lo), g'(hi)


def _bracket(flow: Flow, x1: float, x2: float, g: LinearGuard,
             horizon: float) -> _Bracket | float | None:
    """Where ``g`` first reaches ``>= 0`` from below in ``[0, horizon]``: ``0.0`` (at once),
    a monotone rising piece ``(lo, hi, g(lo), g(hi), g'(lo), g'(hi))`` with ``g(lo) < 0 <=
    g(hi)`` that holds the crossing, or None (no crossing)."""
    a0, a1, b0 = flow.a0, flow.a1, flow.b0
    c1, c2, d = g.c1, g.c2, g.d
    acc = -a0 * x1 - a1 * x2 + b0
    g0 = c1 * x1 + c2 * x2 + d
    r0 = c1 * x2 + c2 * acc  # g'(0)
    if g0 >= 0.0 and r0 > 0.0:
        return 0.0
    v0 = c1 * acc + c2 * (-a0 * x2 - a1 * acc)  # g''(0)
    t1, period = critical_times(flow, r0, v0)
    rising = r0 > 0.0 or (r0 == 0.0 and v0 > 0.0)  # g on the current monotone piece
    lo, glo, mlo, k = 0.0, g0, r0, 0
    while True:
        hi = t1 + k * period if k else t1
        last = hi >= horizon
        if last:
            hi = horizon
        y1, y2 = flow.at(x1, x2, hi)
        ghi = c1 * y1 + c2 * y2 + d
        if rising and glo < 0.0 <= ghi:
            mhi = c1 * y2 + c2 * (-a0 * y1 - a1 * y2 + b0) if last else 0.0
            return lo, hi, glo, ghi, mlo, mhi
        if last:
            return None
        if rising and ghi < 0.0 and period < math.inf:
            # hi is a maximum of an oscillation below the level: with sigma <= 0 the later
            # maxima are not higher (g - g_eq = R e^{sigma t} cos(w t - p), maxima > 0)
            if flow._sig <= 0.0:
                return None
            # growing oscillation: maxima grow by e^{2 pi sigma/w}; skip those still below 0
            ge = c1 * (b0 / a0) + d
            hm = ghi - ge
            if hm > 0.0 and ge < 0.0:
                jumps = math.floor(math.log(-ge / hm) / (2.0 * flow._sig * period)) - 2
                if jumps > 0:
                    k += 2 * jumps
                    hi = t1 + k * period
                    if hi >= horizon:
                        return None
                    y1, y2 = flow.at(x1, x2, hi)
                    ghi = c1 * y1 + c2 * y2 + d
        lo, glo, mlo, rising, k = hi, ghi, 0.0, not rising, k + 1


def guard_crossing(flow: Flow, x1: float, x2: float, g: LinearGuard,
                   horizon: float) -> float | None:
    """First ``t`` in ``[0, horizon]`` where ``g`` reaches ``>= 0`` from below (None if none).

    ``t = 0`` if ``g`` starts at or above 0 and enters (``g' > 0``, the jump-set tie-break
    of ``events._fires``); a ``g`` that starts at or above 0 and leaves does not fire until
    it has been below 0; one just below 0 fires where it reaches 0. The time is one where
    the computed ``g`` is ``>= 0``, within a few ulps of the root. The flow must be finite
    on ``[0, horizon]``.
    """
    br = _bracket(flow, x1, x2, g, horizon)
    if br is None or isinstance(br, float):
        return br
    if flow._d < 0.0:
        return _refine_osc(flow, x1, x2, g, *br[:4])
    return _refine(flow, x1, x2, g, *br)


def _finite_until(flow: Flow, x1: float, x2: float, horizon: float) -> float:
    """A time before which the flow from ``(x1, x2)`` is finite, close below the first
    overflow in ``(0, horizon]`` (bisection; the state at ``horizon`` is not finite)."""
    lo, hi = 0.0, horizon
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        y1, y2 = flow.at(x1, x2, mid)
        if math.isfinite(y1) and math.isfinite(y2):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-9 * hi:
            break
    return lo


def first_crossing(
    flow: Flow, x1: float, x2: float, guards: list[LinearGuard], horizon: float
) -> tuple[float, int]:
    """Earliest ``t`` in ``(0, horizon]`` at which some guard reaches ``g >= 0`` from below.

    Returns ``(t, index)`` (the lowest index on ties); ``(horizon, -1)`` when no guard
    fires; ``(t, -2)`` when the state overflows at ``t`` before any guard fires. A guard
    that starts on its boundary and moves away (``g = 0``, ``g' < 0``) does not fire at
    ``t = 0``.
    """
    if not guards or horizon <= 0.0:
        return horizon, -1
    end, overflow = horizon, False
    if not (flow.a0 > 0.0 and flow.a1 >= 0.0):  # else bounded (see never_reaches)
        y1, y2 = flow.at(x1, x2, horizon)
        if not (math.isfinite(y1) and math.isfinite(y2)):
            end, overflow = _finite_until(flow, x1, x2, horizon), True
    # the pieces that hold each guard's first crossing; refine the likeliest first, then
    # the others only where they can still come first (ties: the lowest index)
    cands: list[tuple[float, int, _Bracket]] = []
    for i, g in enumerate(guards):
        if g in guards[:i] or flow.never_reaches(g, x1, x2):
            continue  # a repeated guard (same function) loses the tie to its first copy
        br = _bracket(flow, x1, x2, g, end)
        if br is None:
            continue
        if isinstance(br, float):
            return 0.0, i  # fires at once; earlier indices did not
        lo, hi, glo, ghi = br[0], br[1], br[2], br[3]
        cands.append((lo - glo * (hi - lo) / (ghi - glo), i, br))
    if not cands:
        return (end, -2) if overflow else (end, -1)
    cands.sort()
    best_t, best_i = math.inf, -1
    for _, i, br in cands:
        g = guards[i]
        lo, hi, glo, ghi, mlo, mhi = br
        if lo >= best_t:
            continue  # its crossing is after lo
        if hi > best_t:  # rising on [lo, best_t]: crossing before best_t iff g(best_t) >= 0
            y1, y2 = flow.at(x1, x2, best_t)
            gb = g.c1 * y1 + g.c2 * y2 + g.d
            if gb < 0.0:
                continue
            hi, ghi = best_t, gb
            mhi = g.c2 * (-flow.a0 * y1 - flow.a1 * y2 + flow.b0) + g.c1 * y2
        if flow._d < 0.0:
            tc = _refine_osc(flow, x1, x2, g, lo, hi, glo, ghi)
        else:
            tc = _refine(flow, x1, x2, g, lo, hi, glo, ghi, mlo, mhi)
        if tc < best_t or (tc == best_t and i < best_i):
            best_t, best_i = tc, i
    return best_t, best_i
