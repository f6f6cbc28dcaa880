"""What the sensor pipeline's stages do to detection: thresholds found by bisection.

* :func:`bias_threshold`: the smallest constant bias ``sensor.bias`` [N] at which the law
  makes a false detection (a switch q 0 -> 1 while the true x1 < 0), by bisection on
  ``[lo, hi]`` to ``tol`` N. Noise-free, the free-flight reading is the bias itself, so for
  the hybrid law the answer is gamma2 (a hand check of the bisection).
* :func:`delay_threshold`: the smallest ``sensor.delay`` [whole samples] at which the run
  bounces (loss of contact after the first contact), by bisection on the integers of
  ``[0, hi]``; then every delay below it is run to check that the bounce set is
  ``[k*, hi]`` (the bisection's assumption), and the violations are returned.
* :func:`lowpass_threshold`: the lowest first-order low-pass cutoff ``sensor.lowpass_hz``
  [Hz] without a bounce, by bisection in log scale.

Both run the scenario's sampled loop (``noise.sample_time``, 1 ms if it is 0) on its plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..loop.run import run
from ..scenario import Scenario
from .montecarlo import false_detections


def _sampled(sc: Scenario, sensor: dict[str, Any]) -> Scenario:
    st = sc.noise.sample_time if sc.noise.sample_time > 0 else 1e-3
    return sc.with_values(noise={"sample_time": st}, sensor=sensor)


@dataclass(frozen=True)
class BiasThreshold:
    """``lo < threshold <= hi``: ``lo`` clean, ``hi`` a false detection; N."""

    lo: float
    hi: float
    runs: int


def bias_threshold(sc: Scenario, lo: float = 0.0, hi: float = 10.0, tol: float = 1e-6,
                   plant: str | None = None) -> BiasThreshold:
    """Bisection for the bias [N] of the first false detection (module docstring)."""

    def false(b: float) -> bool:
        return false_detections(run(_sampled(sc, {"bias": b}), plant=plant).solution) > 0

    runs = 2
    if false(lo) or not false(hi):
        raise ValueError(f"bias bracket [{lo:g}, {hi:g}] N does not bracket a first false "
                         "detection")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        runs += 1
        if false(mid):
            hi = mid
        else:
            lo = mid
    return BiasThreshold(lo, hi, runs)


@dataclass(frozen=True)
class DelayThreshold:
    """The smallest delay [samples] that bounces, its bounces, and the delays below it that
    bounce anyway (empty: the bisection's assumption held)."""

    delay: int
    sample_time: float  #: s
    bounces: int
    violations: tuple[int, ...]
    runs: int


def delay_threshold(sc: Scenario, hi: int = 200, plant: str | None = None,
                    check: bool = True) -> DelayThreshold:
    """Bisection for the delay [samples] of the first bounce (module docstring)."""
    cache: dict[int, int] = {}

    def bounces(k: int) -> int:
        if k not in cache:
            cache[k] = run(_sampled(sc, {"delay": k}), plant=plant).metrics.bounces
        return cache[k]

    if bounces(0) or not bounces(hi):
        raise ValueError(f"delay bracket [0, {hi}] samples does not bracket a first bounce")
    lo, h = 0, hi
    while h - lo > 1:
        mid = (lo + h) // 2
        if bounces(mid):
            h = mid
        else:
            lo = mid
    bad = tuple(k for k in range(1, h) if bounces(k)) if check else ()
    st = _sampled(sc, {}).noise.sample_time
    return DelayThreshold(h, st, bounces(h), bad, len(cache))


@dataclass(frozen=True)
class CutoffThreshold:
    """``lo < threshold <= hi`` [Hz]: a first-order low-pass at ``lo`` bounces, at ``hi`` not."""

    lo: float
    hi: float
    runs: int


def lowpass_threshold(sc: Scenario, lo: float = 0.1, hi: float = 1000.0, rtol: float = 1e-3,
                      plant: str | None = None) -> CutoffThreshold:
    """Bisection (in log scale, to ``rtol``) for the lowest ``sensor.lowpass_hz`` that does
    not bounce (the filter's lag grows as the cutoff falls)."""

    def bounces(f: float) -> bool:
        return run(_sampled(sc, {"lowpass_hz": f}), plant=plant).metrics.bounces > 0

    runs = 2
    if not bounces(lo) or bounces(hi):
        raise ValueError(f"cutoff bracket [{lo:g}, {hi:g}] Hz does not bracket the bounce")
    while hi / lo - 1.0 > rtol:
        mid = (lo * hi) ** 0.5
        runs += 1
        if bounces(mid):
            lo = mid
        else:
            hi = mid
    return CutoffThreshold(lo, hi, runs)
