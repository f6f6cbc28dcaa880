"""``ReducedPlant``: the paper's 1-D plant as a ``StepPlant`` flowing exactly under a
zero-order-held ``u`` [N] (the cells' flows and boundaries, ``cells``), used by the
sampled/noisy loop (``loop.sampled``) exactly like the MuJoCo arm.
"""

from __future__ import annotations

from ..core.contact import KelvinVoigt
from ..core.control import Affine
from ..sim.plant import Capabilities, PlantState
from ..sim.trajectory import ContactEvent
from .cells import FREE, _cell_guards, _cell_of, _fc_coeffs, _flow
from .crossing import first_crossing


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
