"""Branch and bound over (ke, be) boxes: the certified sup or inf of a per-plant quantity.

A box is ``(ke_a, ke_b, be_a, be_b)`` per unit mass (ke/m [1/s^2], be/m [1/s]). Sub-boxes are
halved on their wider side in log scale; each is bounded by an enclosure (``upper``) that equals
the quantity on a point box, and closed once within ``rtol`` of the best plant found.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

RTOL = 1e-8  #: relative gap between the certified bound and the best plant found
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
