"""Record the exact simulator's output for a fixed set of runs (tests/data/exact_reference.npz).

Run from the repository root: ``python tests/data/make_exact_reference.py``. The file was
generated from the code *before* the event loop of ``hybrid.simulate_exact`` was separated
from its output sampling (main at c938db6); ``tests/test_exact_reference.py`` holds every
later version to it bit for bit. Per run it stores the sha256 of the whole trajectory (N x 8,
little-endian float64 bytes), every k-th row of it (k = N // 64: a readable diff when the
digest differs), the jumps (t, j, q_from, q_to, value), the contact events (t, +1 impact /
-1 release, x2) and the termination. Only the stable call ``simulate_exact(controller, env,
mass, x1, x2, q, duration, output_dt, max_jumps, chatter_dwell)`` is used, so the script runs
on either version.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

from hyforce_mj.core.contact import KelvinVoigt
from hyforce_mj.core.control import Discontinuous, ForceLaw, HybridHysteresis, PositionPD, Threshold
from hyforce_mj.core.design import DesignRequest, design
from hyforce_mj.reduced.events import simulate_exact

OUT = Path(__file__).with_name("exact_reference.npz")


def _designed(ke: float, law: str = "hybrid", gamma1: float | None = None, mass: float = 1.0,
              be: float = 0.3, fd: float = 5.0):
    d = design(DesignRequest(ke=ke, be=be, fd=fd, gamma1=gamma1, mass=mass))
    pos, force = PositionPD(d.kp, d.kd, d.x1d, mass), ForceLaw(d.kf, fd)
    if law == "hybrid":
        return HybridHysteresis(pos, force, gamma1=d.gamma1, gamma2=d.gamma2)
    if law == "threshold":
        return Threshold(pos, force, gamma=d.gamma2)
    return Discontinuous(pos, force)


def cases() -> dict[str, tuple]:
    """name -> (controller, env, mass, x1, x2, q, duration, output_dt, max_jumps, dwell)."""
    bil = KelvinVoigt(10.0, 0.3)
    free = HybridHysteresis(PositionPD(2.0, 0.5, -50.0), ForceLaw(40.0, 5.0), gamma1=0.6,
                            gamma2=2.0)
    over = HybridHysteresis(PositionPD(0.5, 30.0, -50.0), ForceLaw(40.0, 5.0), gamma1=0.6,
                            gamma2=2.0)
    unstable = HybridHysteresis(PositionPD(-3.0, 0.1, 0.0), ForceLaw(40.0, 5.0), gamma1=0.6,
                                gamma2=2.0)
    return {
        "nominal_10s": (_designed(10.0, gamma1=0.61), bil, 1.0, -1.0, 0.0, 0, 10.0, 1e-3, 10_000, 0.0),
        "soft": (_designed(5.0), KelvinVoigt(5.0, 0.3), 1.0, -2.0, 0.0, 0, 6.0, 1e-3, 10_000, 0.0),
        "stiff": (_designed(50.0), KelvinVoigt(50.0, 0.3), 1.0, -0.2, 0.0, 0, 4.0, 2e-3, 10_000, 0.0),
        "ke500": (_designed(500.0), KelvinVoigt(500.0, 0.3), 1.0, -0.01, 0.0, 0, 3.0, 1e-3, 10_000, 0.0),
        "bounce_hybrid": (_designed(10.0, gamma1=0.61), bil, 1.0, -40.0, 0.0, 0, 8.0, 1e-3, 10_000, 0.0),
        "disc_bounce": (_designed(50.0, "discontinuous"), KelvinVoigt(50.0, 0.3), 1.0, -5.0, 0.0, 0,
                        6.0, 1e-3, 10_000, 0.0),
        "threshold": (_designed(10.0, "threshold"), bil, 1.0, -1.0, 0.0, 0, 6.0, 1e-3, 10_000, 0.0),
        "mass2": (_designed(10.0, gamma1=0.61, mass=2.0), bil, 2.0, -1.0, 0.5, 0, 6.0, 1e-3, 10_000, 0.0),
        "unilateral_disc": (_designed(20.0, "discontinuous"), KelvinVoigt(20.0, 0.3, "unilateral"),
                            1.0, -1.0, 0.0, 0, 6.0, 1e-3, 10_000, 0.0),
        "start_in_force_mode": (_designed(10.0), bil, 1.0, 0.3, -0.2, 1, 3.0, 1e-3, 10_000, 0.0),
        "zeno_threshold_ke1": (_designed(1.0, "threshold"), KelvinVoigt(1.0, 0.3), 1.0, -0.01, 0.0, 0,
                               20.0, 1e-3, 10_000, 0.0),
        "chatter_dwell": (_designed(50.0, "discontinuous"), KelvinVoigt(50.0, 0.3), 1.0, -5.0, 0.0, 0,
                          6.0, 1e-3, 10_000, 0.5),
        "max_jumps": (_designed(50.0, "discontinuous"), KelvinVoigt(50.0, 0.3), 1.0, -5.0, 0.0, 0,
                      6.0, 1e-3, 2, 0.0),
        "free_12s_vectorised": (free, bil, 1.0, -1.0, 0.3, 0, 12.0, 1e-3, 10_000, 0.0),
        "overdamped": (over, bil, 1.0, -1.0, 0.3, 0, 3.0, 1e-3, 10_000, 0.0),
        "odd_dt": (free, bil, 1.0, -1.0, 0.3, 0, 0.02, 3.7e-4, 10_000, 0.0),
        "coarse_dt": (_designed(10.0, gamma1=0.61), bil, 1.0, -1.0, 0.0, 0, 10.0, 0.0137, 10_000, 0.0),
        "unstable_diverges": (unstable, bil, 1.0, -1.0, 0.0, 0, 30.0, 1e-2, 10_000, 0.0),
    }


def record(args: tuple) -> dict[str, np.ndarray]:
    sol = simulate_exact(*args)
    jumps = np.array([(j.t, j.j, j.q_from, j.q_to, j.value) for j in sol.jumps], float).reshape(-1, 5)
    contacts = np.array([(c.t, 1.0 if c.kind == "impact" else -1.0, c.x2) for c in sol.contacts],
                        float).reshape(-1, 3)
    data = np.ascontiguousarray(sol.data, dtype="<f8")
    step = max(1, len(data) // 64)
    return {"data_sha256": np.array(hashlib.sha256(data.tobytes()).hexdigest()),
            "data_rows": np.concatenate([data[::step], data[-1:]]), "data_step": np.array(step),
            "n_rows": np.array(len(data)), "jumps": jumps, "contacts": contacts,
            "termination": np.array(sol.termination)}


def main() -> int:
    arrays: dict[str, np.ndarray] = {}
    for name, args in cases().items():
        for key, arr in record(args).items():
            arrays[f"{name}/{key}"] = arr
        print(f"{name}: {arrays[f'{name}/n_rows']} rows, {arrays[f'{name}/termination']}")
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
