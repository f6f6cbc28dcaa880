"""Run one scenario on both plants and measure their agreement along the normal.

Both plants are driven by the same controller object at the arm's control period with the
same seeded sensor, so the only difference is the plant: the reduced model
``m*x1'' = u - fc`` flowing exactly under the held ``u``, or the MuJoCo arm under the OSC
inner loop. The arm's contact is unilateral (MuJoCo cannot pull), so the reduced side uses
the unilateral law too. Metrics (public JSON keys)::

    max_dx_rel            max_k |x1_arm - x1_red| / (fd/ke)
    force_err_rel         max_k |fc_arm - fc_red| / fd, outside +-window of every contact
                          change and switch of either plant
    switches, bounces     {"reduced": n, "arm": n}
    switch_time_diff_max  max |t_switch_arm - t_switch_red| [s] (pairwise, equal counts)
    sensor                the noise and [sensor] stages both runs had
                          (sensing.describe_pipeline)

:func:`compare` returns a :class:`CompareResult` (these keys as attributes; ``to_dict()`` is
the JSON of ``hyforce compare --json``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..loop.run import LoopOptions, RunResult, run
from ..scenario import Scenario, as_scenario
from ..sim.budget import Limits
from ..sim.budget import limits as make_limits
from ..sim.sensing import describe_pipeline

EVENT_WINDOW = 5e-3  #: s, half-width of the windows excluded from the force error


@dataclass(frozen=True)
class CompareResult:
    """The agreement of one scenario's arm and reduced runs (the module docstring's metrics).
    Pairs are ``{"reduced": ..., "arm": ...}``; lengths in mm, forces in N, times in s.
    ``res["max_dx_rel"]`` (dict-style access) is kept for scripts written when
    :func:`compare` returned a dict; :meth:`to_dict` is that dict, key for key."""

    scenario: str
    ke: float  #: true stiffness [N/mm]
    fd: float  #: desired force [N]
    sample_time: float  #: the arm's control period, both runs' sampling [s]
    samples: int  #: sampling instants compared
    max_dx: float | None  #: max |x1_arm - x1_red| [mm] (None: no common instant)
    max_dx_rel: float | None  #: max_dx / (fd/ke)
    force_err: float  #: max |fc_arm - fc_red| outside the event windows [N]
    force_err_rel: float  #: force_err / fd
    event_window: float  #: half-width of the windows excluded around events [s]
    switches: dict[str, int]
    bounces: dict[str, int]
    contacts: dict[str, int]
    switch_times: dict[str, list[float]]  #: [s]
    switch_time_diff_max: float | None  #: [s] (None: the switch counts differ)
    impact_velocity: dict[str, float | None]  #: [mm/s]
    termination: dict[str, str]
    plant_mass: float  #: the reduced twin's mass, the arm's natural mass [N*s^2/mm]
    arm: dict[str, Any]  #: the arm's own metrics (``ArmMetrics.to_dict()``; {} if none)
    sensor: dict[str, Any]  #: the noise and [sensor] stages both runs had

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``hyforce compare --json`` (the keys in this order)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, key: str) -> Any:
        """``res[key]``: kept for compatibility with the dict ``compare`` returned before."""
        if not isinstance(key, str) or key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and key in self.__dataclass_fields__


def arm_scenario(sc: Scenario) -> Scenario:
    """The scenario as the arm sees it: plant.kind = "arm" (unilateral, MuJoCo's contact)."""
    return sc if sc.plant.kind == "arm" else sc.with_values(plant={"kind": "arm"})


def compare(scenario: Scenario | str | Path, duration: float | None = None,
            window: float = EVENT_WINDOW, progress: Callable[[float], None] | None = None,
            *, limits: Limits | None = None, max_rows: float | None = None,
            max_steps: float | None = None) -> CompareResult:
    """Run the scenario (``duration`` [s]: override ``run.duration``) on the arm and on the
    reduced plant; return the agreement metrics (the JSON keys above). ``progress`` is
    called with the fraction done (the arm run counts 0.8, the reduced one 0.2). Each run
    is refused above ``limits`` (default ``budget.Limits()``; ``max_rows=``, ``max_steps=``
    raise one) before it starts, the arm's first: the reduced twin has the same rows (the
    same period) and no physics steps."""
    limits = make_limits(limits, max_rows=max_rows, max_steps=max_steps)
    sc = arm_scenario(as_scenario(scenario))
    if duration is not None:
        sc = sc.with_values(run={"duration": duration})
    arm = run(sc, plant="arm", loop=LoopOptions(progress=_scaled(progress, 0.0, 0.8), limits=limits))
    m = arm.arm.plant_mass if arm.arm is not None else sc.plant.mass
    red_sc = sc if abs(m - sc.plant.mass) <= 1e-12 * m else sc.with_values(plant={"mass": m})
    red = run(red_sc, plant="reduced", period=arm.sample_time,
              progress=_scaled(progress, 0.8, 0.2), limits=limits)
    if progress is not None:
        progress(1.0)
    return agreement(red, arm, window)


def _scaled(progress: Callable[[float], None] | None, start: float, share: float
            ) -> Callable[[float], None] | None:
    """``progress`` of a part that covers [start, start + share] of the whole."""
    if progress is None:
        return None
    return lambda frac: progress(start + share * frac)


def _on_grid(data: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(k, rows)``: the sample index ``k = round(t/period)`` of each sampling instant and the
    row recorded last at it (a jump writes two rows at one instant, the state unchanged)."""
    k = np.rint(data[:, 0] / period).astype(np.int64)
    last = np.r_[k[1:] != k[:-1], True] if len(k) else np.zeros(0, dtype=bool)
    return k[last], data[last]


def agreement(red: RunResult, arm: RunResult, window: float = EVENT_WINDOW) -> CompareResult:
    """Metrics of two runs sampled at the same period, aligned by sampling instant (the
    jumps of either run add rows at different instants, so rows are not paired by index)."""
    sc = red.scenario
    fd, ke = sc.fd, sc.environment.ke
    period = arm.sample_time
    ka, a = _on_grid(arm.solution.data, period)
    kr, r = _on_grid(red.solution.data, period)
    both, ia, ir = np.intersect1d(ka, kr, assume_unique=True, return_indices=True)
    a, r = a[ia], r[ir]
    n = len(both)
    if n and not np.allclose(a[:, 0], r[:, 0], rtol=0, atol=1e-9):
        raise ValueError("the two runs' sampling instants disagree")
    t = a[:, 0]
    dx = np.abs(a[:, 2] - r[:, 2])
    events = [c.t for s in (arm, red) for c in s.solution.contacts]
    events += [j.t for s in (arm, red) for j in s.solution.jumps]
    keep = np.ones(n, dtype=bool)
    for te in events:
        keep &= np.abs(t - te) > window
    df = np.abs(a[:, 4] - r[:, 4])
    sa, sr = arm.metrics, red.metrics
    ta, tr = list(sa.switch_times), list(sr.switch_times)
    tdiff = max((abs(x - y) for x, y in zip(ta, tr, strict=False)), default=0.0)
    return CompareResult(
        scenario=sc.name,
        ke=ke,
        fd=fd,
        sample_time=arm.sample_time,
        samples=n,
        max_dx=float(dx.max()) if n else None,
        max_dx_rel=float(dx.max() / (fd / ke)) if n else None,
        force_err=float(df[keep].max()) if keep.any() else 0.0,
        force_err_rel=float(df[keep].max() / fd) if keep.any() else 0.0,
        event_window=window,
        switches={"reduced": sr.switches, "arm": sa.switches},
        bounces={"reduced": sr.bounces, "arm": sa.bounces},
        contacts={"reduced": sr.contacts, "arm": sa.contacts},
        switch_times={"reduced": tr, "arm": ta},
        switch_time_diff_max=tdiff if len(ta) == len(tr) else None,
        impact_velocity={"reduced": sr.impact_velocity, "arm": sa.impact_velocity},
        termination={"reduced": sr.termination, "arm": sa.termination},
        plant_mass=red.scenario.plant.mass,
        arm=arm.arm.to_dict() if arm.arm is not None else {},
        sensor=describe_pipeline(sc.noise, sc.sensor, period),
    )
