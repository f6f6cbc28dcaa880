"""The reduced closed loop H_cl, simulated exactly as a hybrid system (paper eqs. 4-7).

Plant ``m*x2' = u - fc``, ``x1' = x2`` (N, mm, s). The state space is split in cells:
``FREE`` (x1 < 0, fc = 0), ``CONTACT`` (fc = ke*x1 + be*x2), and for the unilateral
contact ``RELEASED`` (x1 >= 0 but ke*x1 + be*x2 < 0, so fc = 0). In each (q, cell) the
closed loop is affine in companion form and flows exactly (``flows.Flow``); every guard
(x1 = 0, fc = 0, fc = gamma1, fc = gamma2) is located to machine precision, and jumps
are applied there (``flows.first_crossing``: closed-form critical points, then a
bracketed Newton/Halley refinement).

The solver is two parts: ``event_loop`` walks the hybrid time domain (jumps, flows to the
next guard crossing, contact changes) and hands each event row and each flow segment to a
``Sink``; ``GridSampler`` writes the segments on the output grid in blocks (the closed form
at each block's first sample, then one matrix product with the cell's transfer over the
block's offsets). All closed forms come from ``flows.Flow``. Two drivers:

* ``simulate_exact``: continuous, noise-free measurement (the paper's H_cl);
* ``ReducedPlant``: a ``StepPlant`` flowing exactly under a zero-order-held ``u``, used by
  the sampled/noisy loop in ``run.py`` exactly like the MuJoCo arm.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..core.contact import KelvinVoigt
from ..core.control import Affine, Controller, JumpGuard
from ..sim.plant import Capabilities, PlantState
from ..sim.trajectory import ContactEvent, Jump, Solution, Trace
from .flows import Flow, LinearGuard, first_crossing

FREE, CONTACT, RELEASED = 0, 1, 2
_ZENO_JUMPS = 16  # jumps at one instant before the Zeno guard stops the run
_BOUND = 1e9  # |x1| [mm] or |x2| [mm/s] beyond this is divergence


def _cell_of(env: KelvinVoigt, x1: float, x2: float) -> int:
    if x1 < 0.0:
        return FREE
    if env.kind == "unilateral" and env.ke * x1 + env.be * x2 < 0.0:
        return RELEASED
    return CONTACT


def _fc_coeffs(env: KelvinVoigt, cell: int) -> tuple[float, float]:
    return (env.ke, env.be) if cell == CONTACT else (0.0, 0.0)


def _flow(law: Affine, env: KelvinVoigt, cell: int, mass: float) -> Flow:
    f1, f2 = _fc_coeffs(env, cell)
    k = law.kfc - 1.0
    return Flow(-(law.kx1 + k * f1) / mass, -(law.kx2 + k * f2) / mass, law.u0 / mass)


def _cell_guards(env: KelvinVoigt, cell: int) -> list[tuple[LinearGuard, int]]:
    """Cell boundaries as (guard, target cell)."""
    if cell == FREE:
        return [(LinearGuard(1.0, 0.0, 0.0), CONTACT)]
    out = [(LinearGuard(-1.0, 0.0, 0.0), FREE)]
    if env.kind == "unilateral":
        if cell == CONTACT:
            out.append((LinearGuard(-env.ke, -env.be, 0.0), RELEASED))
        else:
            out.append((LinearGuard(env.ke, env.be, 0.0), CONTACT))
    return out


def _linear(g: JumpGuard, env: KelvinVoigt, cell: int) -> LinearGuard:
    """Controller guard ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``g.coefficients``) as an affine
    function of the state in ``cell``, where ``fc = f1*x1 + f2*x2``: every guard (the built-in
    laws' thresholds and ``affine.AffineGuard``) goes through this one line."""
    w1, w2, w3, w0 = g.coefficients
    if w3 == 0.0:
        return LinearGuard(w1, w2, w0)
    f1, f2 = _fc_coeffs(env, cell)
    # (w3*f1, not 0.0 + w3*f1, when w1 = 0: the same bits, signed zeros included)
    return LinearGuard(w3 * f1 if w1 == 0.0 else w1 + w3 * f1,
                       w3 * f2 if w2 == 0.0 else w2 + w3 * f2, w0)


def _fires(g: JumpGuard, lg: LinearGuard, flow: Flow, x1: float, x2: float) -> bool:
    """Jump-set membership with a tie-break on the boundary: there, a closed guard fires
    unless the flow leaves it (g' < 0) and a strict one fires only if the flow enters."""
    v = float(lg.value(x1, x2))
    tol = 1e-12 * max(1.0, abs(g.threshold))
    if v > tol:
        return True
    if v < -tol:
        return False
    r = float(lg.rate(flow, x1, x2))
    return r > 0.0 if g.strict else r >= 0.0


@dataclass
class _Run:
    """Mutable state of one exact simulation."""

    t: float
    j: int
    x1: float
    x2: float
    q: int
    cell: int


class _Cell:
    """Constants of one (mode q, contact cell) of a run: law, flow and guards."""

    __slots__ = ("q", "law", "flow", "f1", "f2", "cell_g", "ctrl", "guards")

    def __init__(self, controller: Controller, env: KelvinVoigt, q: int, cell: int,
                 mass: float) -> None:
        self.q = q
        self.law = controller.law(q)
        self.flow = _flow(self.law, env, cell, mass)
        self.f1, self.f2 = _fc_coeffs(env, cell)
        self.cell_g = _cell_guards(env, cell)
        self.ctrl = [(g, _linear(g, env, cell)) for g in controller.guards(q)]
        self.guards = [lg for lg, _ in self.cell_g] + [lg for _, lg in self.ctrl]


class Sink(Protocol):
    """Where the event loop puts the solution: rows at events, flows between them."""

    def point(self, row: tuple[float, ...]) -> None:
        """A trace row ``(t, j, x1, x2, fc, fm, q, u)`` at an event (jump or contact change)."""
        ...

    def flow(self, cell: _Cell, x1: float, x2: float, t: float, tau: float, j: int) -> None:
        """The cell's flow from ``(x1, x2)`` at time ``t`` for ``tau`` s (open interval)."""
        ...


@dataclass
class Outcome:
    """What the event loop found besides the rows: jumps, contact changes, termination."""

    jumps: list[Jump]
    contacts: list[ContactEvent]
    termination: str
    message: str


def event_loop(controller: Controller, env: KelvinVoigt, mass: float, x1: float, x2: float,
               q: int, duration: float, sink: Sink, max_jumps: int = 10_000,
               chatter_dwell: float = 0.0,
               stop: Callable[[float, int, float, float], bool] | None = None,
               surface_step: tuple[float, KelvinVoigt] | None = None) -> Outcome:
    """Solve H_cl from ``(x1, x2, q)`` over ``[0, duration]`` on its hybrid time domain.

    Applies the jumps at the current instant (jump priority, tie-break on boundaries: see
    ``_fires``), then flows in closed form to the first guard crossing (``first_crossing``),
    and so on. Hands ``sink`` a row at every event (both sides of each jump and each contact
    change, the start and the end) and each flow segment between events; the sink decides
    what to sample (``simulate_exact``: the output grid). ``stop(t, q, x1, x2)``, checked at
    every event instant after its jumps, ends the run there as "stopped". ``surface_step =
    (t_s, env2)``: the surface becomes ``env2`` at ``t_s`` (a time event: the flow stops
    there, the cells are rebuilt for the new surface, one row at t_s carries the new force,
    jumps it enables are applied at t_s)."""
    s = _Run(0.0, 0, float(x1), float(x2), int(q), _cell_of(env, x1, x2))
    jumps: list[Jump] = []
    contacts: list[ContactEvent] = []
    termination, message = "time", ""
    cells: dict[tuple[int, int], _Cell] = {}
    point, flow_to = sink.point, sink.flow
    t_step, env_after = surface_step if surface_step is not None else (math.inf, None)

    def cell_data() -> _Cell:
        c = cells.get((s.q, s.cell))
        if c is None:
            c = cells[(s.q, s.cell)] = _Cell(controller, env, s.q, s.cell, mass)
        return c

    def row() -> None:
        c = cell_data()
        x1, x2 = s.x1, s.x2
        f = c.f1 * x1 + c.f2 * x2
        law = c.law  # u = law(Measurement(x1, x2, f)), inlined
        u = law.kx1 * x1 + law.kx2 * x2 + law.kfc * f + law.u0
        point((s.t, float(s.j), x1, x2, f, f, float(s.q), u))

    row()
    while True:
        # jumps at the current instant (jump priority, tie-break on boundaries)
        n_here = 0
        while True:
            c = cell_data()
            fired = next((g for g, lg in c.ctrl if _fires(g, lg, c.flow, s.x1, s.x2)), None)
            if fired is None:
                break
            if s.j >= max_jumps:
                termination = "jumps"
                break
            if chatter_dwell > 0 and jumps and 0 < s.t - jumps[-1].t < chatter_dwell:
                termination = "zeno"
                message = (f"mode chatters: jumps {s.t - jumps[-1].t:.3g} s apart (< chatter_dwell"
                           f" = {chatter_dwell:g} s) at t = {s.t:.9g} s (j = {s.j})")
                break
            value = fired.measured(s.x1, s.x2, c.f1 * s.x1 + c.f2 * s.x2)
            jumps.append(Jump(s.t, s.j, s.q, fired.target, fired.signal, value))
            s.q, s.j = fired.target, s.j + 1
            row()
            n_here += 1
            if n_here > _ZENO_JUMPS:
                termination = "zeno"
                message = f"more than {_ZENO_JUMPS} jumps at t = {s.t:.9g} s (j = {s.j})"
                break
        if termination != "time":
            break
        if stop is not None and stop(s.t, s.q, s.x1, s.x2):
            termination, message = "stopped", f"stop condition held at t = {s.t:.9g} s"
            break
        remaining = duration - s.t
        if remaining <= 0.0:
            break
        c = cell_data()
        flow, cell_g = c.flow, c.cell_g
        if t_step < duration:
            remaining = t_step - s.t
        tau, idx = first_crossing(flow, s.x1, s.x2, c.guards, remaining)
        if idx == -2:
            termination = "diverged"
            message = f"state overflowed near t = {s.t + tau:.9g} s (j = {s.j})"
            break
        flow_to(c, s.x1, s.x2, s.t, tau, s.j)
        s.x1, s.x2 = flow.at(s.x1, s.x2, tau)
        s.t = s.t + tau if idx >= 0 else min(t_step, duration)
        if not (abs(s.x1) < _BOUND and abs(s.x2) < _BOUND):
            termination = "diverged"
            message = f"|x| exceeded {_BOUND:g} at t = {s.t:.9g} s (j = {s.j})"
            row()
            break
        if 0 <= idx < len(cell_g):
            target = cell_g[idx][1]
            if target == CONTACT and s.cell == FREE or target == FREE:
                s.x1 = 0.0  # the crossing coordinate, exactly
            row()
            if s.cell == FREE and target != FREE:
                contacts.append(ContactEvent(s.t, "impact", s.x2))
            elif target == FREE:
                contacts.append(ContactEvent(s.t, "release", s.x2))
            s.cell = target
        elif idx == -1 and t_step < duration and env_after is not None:
            # the time event: the new surface from t_step on (its force in the row)
            env, env_after, t_step = env_after, None, math.inf
            cells.clear()
            was_free = s.cell == FREE
            s.cell = _cell_of(env, s.x1, s.x2)
            if was_free != (s.cell == FREE):  # pragma: no cover - x1 is continuous
                raise AssertionError("a surface step cannot move x1")
            row()
            continue
        row()
        if idx == -1:
            break
    return Outcome(jumps, contacts, termination, message)


# ----------------------------------------------------------------------------- output grid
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


def simulate_exact(
    controller: Controller,
    env: KelvinVoigt,
    mass: float,
    x1: float,
    x2: float,
    q: int,
    duration: float,
    output_dt: float = 1e-3,
    max_jumps: int = 10_000,
    chatter_dwell: float = 0.0,
    stop: Callable[[float, int, float, float], bool] | None = None,
    surface_step: tuple[float, KelvinVoigt] | None = None,
) -> Solution:
    """Solve H_cl from ``(x1, x2, q)`` over ``[0, duration]`` with continuous measurement
    (``surface_step = (t_s, env2)``: the surface becomes env2 at t_s, see ``event_loop``).

    Rows are written on the grid ``k*output_dt`` and at every event (both sides of each
    jump and each contact change). Termination: "time", "jumps" (``max_jumps`` reached),
    "zeno" (more than 16 jumps at one instant, or two jumps closer than ``chatter_dwell`` s
    when that is > 0), "diverged" (state beyond 1e9), "stopped" (``stop`` held at an event).
    """
    trace = Trace()
    sampler = GridSampler(trace, output_dt, duration)
    o = event_loop(controller, env, mass, x1, x2, q, duration, sampler, max_jumps, chatter_dwell,
                   stop, surface_step)
    sampler.close()
    return Solution(trace, o.jumps, o.contacts, o.termination, o.message)


class ReducedPlant:
    """The paper's 1-D plant as a ``StepPlant``: exact flow under a held input ``u`` [N]."""

    def __init__(self, env: KelvinVoigt, mass: float, x1: float, x2: float,
                 surface_step: tuple[float, KelvinVoigt] | None = None) -> None:
        self.env, self.mass = env, float(mass)
        #: (t_s, env2): the surface becomes env2 at t_s (inside a step: the step is split)
        self.surface_step = surface_step
        self.t, self.x1, self.x2 = 0.0, float(x1), float(x2)
        self.cell = _cell_of(env, x1, x2)
        self.events: list[ContactEvent] = []
        #: the exact contact changes of each step (sim.plant.Capabilities)
        self.capabilities = Capabilities(contact_events=self.drain_events)

    def state(self) -> PlantState:
        f1, f2 = _fc_coeffs(self.env, self.cell)
        return PlantState(self.t, self.x1, self.x2, f1 * self.x1 + f2 * self.x2)

    def drain_events(self) -> list[ContactEvent]:
        out, self.events = self.events, []
        return out

    def step(self, u: float, dt: float) -> None:
        t_end = self.t + dt
        st = self.surface_step
        if st is not None and st[0] <= t_end + 1e-9 * dt:  # (sample times accumulate rounding)
            if st[0] > self.t:
                self._flow(u, st[0])
            self.t = max(self.t, st[0])
            self.env, self.surface_step = st[1], None
            self.cell = _cell_of(self.env, self.x1, self.x2)
        self._flow(u, t_end)

    def _flow(self, u: float, t_end: float) -> None:
        """Exact flow under the held ``u`` [N] until ``t_end`` [s]."""
        law = Affine(0.0, 0.0, 0.0, float(u))
        for _ in range(1000):
            remaining = t_end - self.t
            if remaining <= 0.0:
                break
            flow = _flow(law, self.env, self.cell, self.mass)
            cell_g = _cell_guards(self.env, self.cell)
            tau, idx = first_crossing(flow, self.x1, self.x2, [g for g, _ in cell_g], remaining)
            self.x1, self.x2 = flow.at(self.x1, self.x2, tau)
            if idx < 0:
                self.t = t_end
                break
            self.t += tau
            target = cell_g[idx][1]
            if self.cell == FREE or target == FREE:
                self.x1 = 0.0
                kind = "impact" if self.cell == FREE else "release"
                self.events.append(ContactEvent(self.t, kind, self.x2))
            self.cell = target
