"""Write your own controller in Python and run it on both plants.

A hybrid force law whose measurement is low-pass filtered (first order, time constant
``tau`` [s], discretised at the control period): the mode switches with hysteresis on the
*filtered* force, and the force law uses it too. It follows the ``SampledController``
protocol (hyforce_mj.core.control): ``update(t, q, y) -> (q_next, u)`` once per sample, plus
optional ``reset()``, ``name`` and ``modes``. The gains come from the paper's design for the
nominal case. Run: ``python examples/custom_controller.py [SIGMA]`` (force noise [N],
default 1.0); prints ``key = value`` lines for the reduced model and the Panda.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (headless arm runs)

import hyforce_mj as hy  # noqa: E402


class FilteredHybrid:
    """Position PD (eq. 6) / force law (eq. 7) with hysteresis, all on a filtered force.

    ``ff_k = ff_{k-1} + a*(fm_k - ff_{k-1})``, ``a = dt/(tau + dt)``; q 0 -> 1 when
    ``ff >= gamma2``, 1 -> 0 when ``ff <= gamma1``; u [N] = ``m*(-kp*(x1 - x1d) - kd*x2)``
    or ``(1 - kf)*ff + kf*fd``. ``tau = 0`` is the unfiltered built-in law."""

    name = "filtered_hybrid"
    modes = ("position", "force")

    def __init__(self, kp: float, kd: float, x1d: float, kf: float, fd: float, gamma1: float,
                 gamma2: float, tau: float, dt: float, mass: float = 1.0) -> None:
        self.kp, self.kd, self.x1d, self.kf, self.fd = kp, kd, x1d, kf, fd
        self.gamma1, self.gamma2, self.mass = gamma1, gamma2, mass
        self.a = dt / (tau + dt)
        self.ff: float | None = None

    def reset(self) -> None:
        self.ff = None

    def update(self, t: float, q: int, y: hy.Measurement) -> tuple[int, float]:
        self.ff = y.fc if self.ff is None else self.ff + self.a * (y.fc - self.ff)
        if q == 0 and self.ff >= self.gamma2:
            q = 1
        elif q == 1 and self.ff <= self.gamma1:
            q = 0
        if q == 0:
            m = self.mass
            return q, -m * self.kp * y.x1 + -m * self.kd * y.x2 + m * self.kp * self.x1d
        return q, (1.0 - self.kf) * self.ff + self.kf * self.fd


def controller_for(sc: hy.Scenario, tau: float, dt: float) -> FilteredHybrid:
    c = sc.controller
    return FilteredHybrid(c.kp, c.kd, float(c.x1d), float(c.kf), sc.fd, float(c.gamma1),
                          float(c.gamma2), tau, dt, sc.plant.mass)


def main() -> None:
    sigma = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
    dt = 1e-3
    sc = hy.load("paper_nominal").with_values(
        noise={"force_std": sigma, "sample_time": dt, "seed": 3}, run={"duration": 3.0})
    for plant in ("reduced", "arm"):
        for label, tau in (("filtered", 0.01), ("unfiltered", 0.0)):
            res = hy.run(sc, plant=plant, controller=controller_for(sc, tau, dt))
            s = res.summary
            late = res.t >= 2.0
            rms = float(((res.fc[late] - sc.fd) ** 2).mean() ** 0.5)
            print(f"{plant}.{label}.switches = {s.switches}")
            print(f"{plant}.{label}.bounces = {s.bounces}")
            print(f"{plant}.{label}.final_fc_N = {s.final_force!r}")
            print(f"{plant}.{label}.rms_fc_error_N = {rms!r}")
            print(f"{plant}.{label}.law = {s.law}")
        builtin = hy.run(sc, plant=plant)  # the scenario's own (unfiltered) hybrid law
        print(f"{plant}.builtin.switches = {builtin.summary.switches}")


if __name__ == "__main__":
    main()
