"""Measurement model shared by both plants: sampling (zero-order hold) and seeded noise.

At each sampling instant ``t_k = k*sample_time`` the controller sees::

    x1m = x1 + N(0, position_std^2)     [mm]
    x2m = x2 + N(0, velocity_std^2)     [mm/s]
    fm  = fc + N(0, force_std^2)        [N]

and its output ``u`` is held until ``t_{k+1}``. Noise is drawn from one
``numpy.random.Generator(PCG64(seed))`` in the fixed order (x1, x2, fc) per sample, so a
seed reproduces a run bit for bit on either plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control import Measurement
from .plant import PlantState


@dataclass(frozen=True, slots=True)
class NoiseConfig:
    """The ``[noise]`` section. Standard deviations in mm, mm/s, N; sample_time in s
    (0 = continuous, noise-free measurement: the exact hybrid simulation)."""

    force_std: float = 0.0
    position_std: float = 0.0
    velocity_std: float = 0.0
    seed: int = 0
    sample_time: float = 0.0

    @property
    def noisy(self) -> bool:
        return self.force_std > 0 or self.position_std > 0 or self.velocity_std > 0


class Sensor:
    """Seeded noisy sampler of a ``PlantState``."""

    def __init__(self, cfg: NoiseConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.Generator(np.random.PCG64(cfg.seed))
        self._std = np.array([cfg.position_std, cfg.velocity_std, cfg.force_std])
        self._noisy = cfg.noisy

    def measure(self, s: PlantState) -> Measurement:
        if not self._noisy:
            return Measurement(s.x1, s.x2, s.fc)
        n = self.rng.standard_normal(3) * self._std
        return Measurement(s.x1 + float(n[0]), s.x2 + float(n[1]), s.fc + float(n[2]))
