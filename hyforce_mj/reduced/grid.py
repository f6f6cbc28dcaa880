"""The output grid of the exact simulation: ``GridSampler``, the ``events.Sink`` of
``simulate_exact``, writes each flow segment at the grid times ``k*dt`` [s] strictly inside it,
in blocks (the closed form at each block's first sample, then one matrix product with the
cell's transfer over the block's offsets; all closed forms from ``flows.Flow``), and the
event rows between them, into one ``Trace`` (rows ``(t, j, x1, x2, fc, fm, q, u)``).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from ..sim.trajectory import Trace
from .cells import _Cell

_BLOCK = 128  # output-grid samples per group (see _Transfer.write)
_ANCHOR = 8  # groups per closed-form evaluation of a group start (between: the exact map)
_NOOP = contextlib.nullcontext()


class _Transfer:
    """One cell's flow on the output grid: the trace row (t, j, x1, x2, fc, fm, q, u) at
    offset ``r*dt`` (``r < _BLOCK``) from a state ``(x1, x2)`` is ``[x1, x2, 1] @
    w[:, 8r:8r+8]`` (t and j excepted: 0, filled by the writer). ``w`` composes the flow's
    closed form (``Flow.grid_basis``) with the cell's force and law; ``advance`` is the flow
    map over ``_BLOCK*dt`` (``Flow.affine``), None if it overflows."""

    __slots__ = ("flow", "unstable", "w", "advance")

    def __init__(self, cell: _Cell, dt: float) -> None:
        fl, law, f1, f2 = cell.flow, cell.law, cell.f1, cell.f2
        self.flow = fl
        self.unstable = not (fl.a0 > 0.0 and fl.a1 >= 0.0)  # else bounded
        basis, mix = fl.grid_basis(dt, _BLOCK)
        # trace columns (t, j, x1, x2, fc, fm, q, u) from (x1, x2); u0 from the input 1
        kx1, kx2, kfc = law.kx1, law.kx2, law.kfc
        cols = np.array((0.0, 0.0, 1.0, 0.0, f1, f1, 0.0, kx1 + kfc * f1,
                         0.0, 0.0, 0.0, 1.0, f2, f2, 0.0, kx2 + kfc * f2)).reshape(2, 8)
        ab = (mix @ cols).reshape(3, 4, 8)  # per input: basis -> columns
        ab[2, 3, 7] += law.u0
        ab[2, 3, 6] = cell.q  # the mode column, from the input 1
        self.w = np.matmul(basis, ab).reshape(3, 8 * _BLOCK)
        adv = fl.affine(_BLOCK * dt)
        self.advance = adv if all(map(math.isfinite, adv)) else None

    def write(self, out: _Out, x1: float, x2: float, t: float, k0: int, n: int, dt: float,
              j: int, expect: int) -> None:
        """Append to ``out`` the flow from ``(x1, x2)`` at ``t`` sampled at the ``n`` grid
        times ``(k0 + i)*dt`` (all > t); ``expect`` rows are likely to follow in the run.

        The samples come in groups of ``_BLOCK``: each group's first state (the closed form
        every ``_ANCHOR`` groups, the exact map over ``_BLOCK*dt`` between), then one small
        matrix product with the transfer ``w`` (no transcendental function per sample),
        written in place."""
        fl, w = self.flow, self.w
        fj = float(j)
        c0 = 0
        while c0 < n:  # in chunks that fit one output buffer
            nc = min(n - c0, _CAP - _BLOCK)
            m = -(-nc // _BLOCK)
            buf, i0 = out.room(m * _BLOCK, expect - c0)
            kc = k0 + c0
            if m <= 64:
                # group starts: the closed form every _ANCHOR groups, between them the exact
                # map over _BLOCK*dt (Flow.affine, cached)
                at = fl.at
                adv = self.advance
                p11, p12, c1, p21, p22, c2 = adv or (0.0,) * 6
                rows = []
                y1 = y2 = 0.0
                for i in range(m):
                    if i % _ANCHOR and adv is not None:
                        y1, y2 = p11 * y1 + p12 * y2 + c1, p21 * y1 + p22 * y2 + c2
                    else:
                        y1, y2 = at(x1, x2, (kc + i * _BLOCK) * dt - t)
                    rows.append((y1, y2, 1.0))
                a = np.array(rows)
            else:
                starts = np.arange(kc, kc + nc, _BLOCK, dtype=float)
                starts *= dt
                starts -= t
                a = np.empty((m, 3))
                a[:, 0], a[:, 1] = fl.state(x1, x2, starts)
                a[:, 2] = 1.0
            with np.errstate(over="ignore", invalid="ignore") if self.unstable else _NOOP:
                # (an unstable flow may overflow in the padding rows past the grid)
                if m == 1:
                    np.matmul(a, w[:, :8 * nc], out=buf[i0:i0 + nc].reshape(1, 8 * nc))
                else:
                    np.matmul(a, w, out=buf[i0:i0 + m * _BLOCK].reshape(m, 8 * _BLOCK))
            np.multiply(np.arange(kc, kc + nc, dtype=float), dt, out=buf[i0:i0 + nc, 0])
            buf[i0:i0 + nc, 1] = fj
            out.fill = i0 + nc
            c0 += nc


_CAP = 32_768  # rows per output buffer (a multiple of _BLOCK)
_EMPTY = np.empty((0, 8))


class _Out:
    """The trace rows of one run, written in place into buffers (one per run unless it is
    long) that go to the Trace when full: one Trace block per buffer, not per segment."""

    __slots__ = ("trace", "buf", "fill", "events")

    def __init__(self, trace: Trace) -> None:
        self.trace = trace
        self.buf = _EMPTY
        self.fill = 0
        self.events: list[tuple[float, ...]] = []  # event rows not yet in a buffer

    def room(self, k: int, expect: int) -> tuple[np.ndarray, int]:
        """The buffer and the row from which ``k`` rows are free, after the pending event
        rows (written there first); the caller sets ``fill`` past what it keeps."""
        p = len(self.events)
        if self.fill + p + k > len(self.buf):
            self._hand()
            self.buf = np.empty((max(p + k, min(p + expect + 2 * _BLOCK, _CAP)), 8))
        if p:
            self.buf[self.fill:self.fill + p] = self.events
            self.fill += p
            self.events.clear()
        return self.buf, self.fill

    def _hand(self) -> None:
        if self.fill:  # a mostly empty buffer is copied, not kept alive by its view
            blk = self.buf[:self.fill]
            self.trace.extend(blk if 2 * self.fill >= len(self.buf) else blk.copy())
        self.buf, self.fill = _EMPTY, 0

    def close(self) -> None:
        """Hand everything (pending event rows included) to the Trace."""
        if self.events:
            self.room(0, 0)
        self._hand()


def _grid(t: float, tau: float, dt: float) -> tuple[int, int]:
    """``(k0, n)``: the output times ``(k0 + i)*dt``, ``i < n``, strictly inside ``(t, t + tau)``."""
    k0, k1 = math.floor(t / dt) + 1, math.floor((t + tau) / dt)
    while k0 <= k1 and not k0 * dt > t:
        k0 += 1
    while k1 >= k0 and not k1 * dt < t + tau:
        k1 -= 1
    return k0, k1 - k0 + 1

class GridSampler:
    """The ``Sink`` of ``simulate_exact``: event rows as they come, each flow segment at the
    grid times ``k*dt`` strictly inside it, all into one ``Trace``."""

    __slots__ = ("out", "dt", "k_end", "_transfers", "point")

    def __init__(self, trace: Trace, dt: float, duration: float) -> None:
        self.out = _Out(trace)
        self.dt = dt
        self.k_end = math.floor(duration / dt)  # last grid index
        self._transfers: dict[_Cell, _Transfer] = {}
        #: Sink.point: the event row joins the pending rows (written before the next samples)
        self.point = self.out.events.append

    def flow(self, cell: _Cell, x1: float, x2: float, t: float, tau: float, j: int) -> None:
        dt = self.dt
        k0, n = _grid(t, tau, dt)
        if n > 0:
            tr = self._transfers.get(cell)
            if tr is None:
                tr = self._transfers[cell] = _Transfer(cell, dt)
            tr.write(self.out, x1, x2, t, k0, n, dt, j, self.k_end - k0 + 1)

    def close(self) -> None:
        self.out.close()
