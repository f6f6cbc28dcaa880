"""One scenario on every engine: the reduced model, the MuJoCo arm and the Drake arm.

Each engine runs the same scenario (the same controller, the same seeded sensor, the arm's
control period) with ``arm.engine`` set to it; the reduced twin is the unilateral model
``m*x1'' = u - fc`` of :mod:`hyforce_mj.studies.compare` with the first arm's plant mass.
Per engine (public JSON keys of ``runs``)::

    switch_times       [s]            impact_velocity   x2 at the first contact [mm/s]
    peak_force         max fc [N]     final_force       fc at the end [N]
    switches, bounces, contacts       termination
    wall_per_sim_s     wall time of the whole run (model build included) / simulated time

and per pair of engines (``pairs``): ``max_dx`` [mm], ``max_dx_rel`` (of fd/ke),
``force_err`` [N], ``force_err_rel`` (of fd, outside +-``event_window`` of every contact
change and switch of either run) and ``switch_time_diff_max`` [s], aligned by sampling
instant exactly as ``compare`` aligns the arm with the reduced model.

An engine that is not installed, or cannot run the scenario's contact law (MuJoCo: Kelvin-Voigt
only), is left out with its reason (``missing``), unless it was asked for by name (then
:class:`~hyforce_mj.errors.InputError` says why).
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, ScenarioError
from ..loop.run import LoopOptions, RunResult, run
from ..scenario import Scenario, as_scenario
from ..sim.budget import Limits
from ..sim.budget import limits as make_limits
from ..sim.sensing import describe_pipeline
from .compare import EVENT_WINDOW, agreement, arm_scenario

ENGINES: tuple[str, ...] = ("reduced", "mujoco", "drake")
ARM_ENGINES: tuple[str, ...] = ("mujoco", "drake")
#: the Python package each arm engine needs, and the extra that installs it
REQUIRES: dict[str, tuple[str, str]] = {"mujoco": ("mujoco", ""), "drake": ("pydrake", "drake")}


@dataclass(frozen=True)
class EngineRun:
    """One engine's run of the scenario (units: s, mm/s, N)."""

    engine: str
    switches: int
    bounces: int
    contacts: int
    switch_times: list[float]
    impact_velocity: float | None
    peak_force: float
    final_force: float
    termination: str
    wall_per_sim_s: float  #: wall seconds per simulated second (build included)
    plant_mass: float  #: the run's plant mass along the normal [N*s^2/mm]
    inner_loop: str | None  #: the arm's inner loop ("native", "python"); None: reduced

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class EnginesResult:
    """The table of ``hyforce engines`` (see the module docstring); ``to_dict()`` is its JSON."""

    scenario: str
    ke: float  #: [N/mm]
    fd: float  #: [N]
    sample_time: float  #: [s]
    duration: float  #: simulated time [s]
    runs: dict[str, EngineRun]
    pairs: list[dict[str, Any]]
    missing: dict[str, str]  #: engine -> why it did not run
    sensor: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["runs"] = {k: v.to_dict() for k, v in self.runs.items()}
        return d

    def pair(self, a: str, b: str) -> dict[str, Any]:
        """The agreement of engines ``a`` and ``b`` (either order)."""
        for p in self.pairs:
            if {p["a"], p["b"]} == {a, b}:
                return p
        raise KeyError(f"no pair {a}/{b}")


def available(engine: str) -> str | None:
    """None if ``engine`` can run here, else why not (one line naming the extra)."""
    if engine == "reduced":
        return None
    module, extra = REQUIRES[engine]
    if importlib.util.find_spec(module) is None:
        how = f'pip install ".[{extra}]"' if extra else f"pip install {module}"
        return f"{engine} is not installed ({how})"
    return None


def check_engines(names: Sequence[str], field: str = "engines.engines") -> tuple[str, ...]:
    """Validate a list of engine names (unknown, repeated or not installed: InputError)."""
    out: list[str] = []
    for n in names:
        if n not in ENGINES:
            raise InputError(field, f"unknown engine {n!r}; valid: {', '.join(ENGINES)}")
        if n in out:
            raise InputError(field, f"engine {n!r} given twice")
        why = available(n)
        if why is not None:
            raise InputError(field, why)
        out.append(n)
    if len(out) < 2:
        raise InputError(field, f"give at least two engines to compare, got {', '.join(out)}")
    return tuple(out)


def _timed(fn: Callable[[], RunResult]) -> tuple[RunResult, float]:
    t0 = time.perf_counter()
    res = fn()
    return res, time.perf_counter() - t0


def _row(engine: str, res: RunResult, wall: float, duration: float) -> EngineRun:
    m = res.metrics
    fc = res.fc
    return EngineRun(
        engine=engine, switches=m.switches, bounces=m.bounces, contacts=m.contacts,
        switch_times=list(m.switch_times), impact_velocity=m.impact_velocity,
        peak_force=float(np.max(fc)) if len(fc) else 0.0, final_force=m.final_force,
        termination=m.termination, wall_per_sim_s=wall / duration,
        plant_mass=res.arm.plant_mass if res.arm is not None else res.scenario.plant.mass,
        inner_loop=res.arm.inner_loop if res.arm is not None else None)


def engines(scenario: Scenario | str | Path, which: Sequence[str] | None = None,
            duration: float | None = None, window: float = EVENT_WINDOW, *,
            limits: Limits | None = None,
            progress: Callable[[float], None] | None = None) -> EnginesResult:
    """Run ``scenario`` on each engine of ``which`` (default: every installed one of
    :data:`ENGINES`; named ones must be installed) and measure every pair's agreement.
    ``duration`` [s] overrides ``run.duration``; ``limits`` bound each run."""
    limits = make_limits(limits)
    missing: dict[str, str] = {}
    if which is None:
        names = []
        for e in ENGINES:
            why = available(e)
            if why is None:
                names.append(e)
            else:
                missing[e] = why
    else:
        names = list(check_engines(which))
    sc = arm_scenario(as_scenario(scenario))
    if duration is not None:
        sc = sc.with_values(run={"duration": duration})
    if "mujoco" in names and sc.environment.model != "kelvin_voigt":
        from ..scenario.contact_model import refuse_unsupported

        try:
            refuse_unsupported(sc.environment, "mujoco")
        except ScenarioError as err:
            if which is not None:
                raise InputError("engines.engines",
                                 f"mujoco cannot run this scenario: {err.message}") from None
            names.remove("mujoco")
            missing["mujoco"] = str(err.message)
    if len(names) < 2:
        raise InputError("engines.engines", "fewer than two engines can run this scenario here "
                                            f"({'; '.join(missing.values())})")
    T = sc.run.duration
    results: dict[str, RunResult] = {}
    walls: dict[str, float] = {}
    arms = [e for e in names if e in ARM_ENGINES]
    period: float | None = None
    for i, eng in enumerate(arms):
        esc = sc if sc.arm.engine == eng else sc.with_values(arm={"engine": eng})
        results[eng], walls[eng] = _timed(lambda esc=esc: run(  # type: ignore[misc]
            esc, plant="arm", loop=LoopOptions(limits=limits)))
        period = results[eng].sample_time
        if progress is not None:
            progress((i + 1) / (len(names) + 0.2))
    if "reduced" in names:
        if period is None:  # no arm: the reduced model at the arm's control period
            period = sc.arm.control_period
        first = results[arms[0]] if arms else None
        mass = first.arm.plant_mass if first is not None and first.arm is not None \
            else sc.plant.mass
        red_sc = sc if abs(mass - sc.plant.mass) <= 1e-12 * mass \
            else sc.with_values(plant={"mass": mass})
        results["reduced"], walls["reduced"] = _timed(lambda: run(
            red_sc, plant="reduced", period=period, limits=limits))
    if progress is not None:
        progress(1.0)
    assert period is not None
    order = [e for e in ENGINES if e in results]
    pairs = []
    for i, a in enumerate(order):
        for b in order[i + 1:]:
            c = agreement(results[a], results[b], window)
            pairs.append({"a": a, "b": b, "max_dx": c.max_dx, "max_dx_rel": c.max_dx_rel,
                          "force_err": c.force_err, "force_err_rel": c.force_err_rel,
                          "switch_time_diff_max": c.switch_time_diff_max})
    return EnginesResult(
        scenario=sc.name, ke=sc.environment.ke, fd=sc.fd, sample_time=period, duration=T,
        runs={e: _row(e, results[e], walls[e], T) for e in order}, pairs=pairs,
        missing=missing, sensor=describe_pipeline(sc.noise, sc.sensor, period))


def markdown(res: EnginesResult) -> str:
    """The result as two markdown tables (per engine, per pair)."""
    lines = [f"### {res.scenario}: ke {res.ke:g} N/mm, fd {res.fd:g} N, "
             f"{res.duration:g} s at {1e3 * res.sample_time:g} ms", "",
             str(res.sensor["text"]), "",
             "| engine | switches (s) | impact [mm/s] | peak fc [N] | bounces | final fc [N] "
             "| termination | wall / sim s |",
             "|---|---|---|---|---|---|---|---|"]
    for e, r in res.runs.items():
        sw = ", ".join(f"{t:.4f}" for t in r.switch_times) or "-"
        iv = "-" if r.impact_velocity is None else f"{r.impact_velocity:.4g}"
        lines.append(f"| {e} | {r.switches} ({sw}) | {iv} | {r.peak_force:.4g} | {r.bounces} "
                     f"| {r.final_force + 0.0:.4g} | {r.termination} | {r.wall_per_sim_s:.3g} |")
    lines += ["", "| pair | max \\|dx1\\| [mm] | % of fd/ke | max \\|dfc\\| [N] | % of fd "
              "| switch time diff [ms] |", "|---|---|---|---|---|---|"]
    for p in res.pairs:
        dx = "-" if p["max_dx"] is None else f"{p['max_dx']:.3g}"
        rel = "-" if p["max_dx_rel"] is None else f"{100 * p['max_dx_rel']:.3g}"
        st = p["switch_time_diff_max"]
        lines.append(f"| {p['a']} / {p['b']} | {dx} | {rel} | {p['force_err']:.3g} "
                     f"| {100 * p['force_err_rel']:.3g} | {'-' if st is None else f'{1e3 * st:.3g}'} |")
    for e, why in res.missing.items():
        lines.append(f"\n{e}: not run ({why})")
    return "\n".join(lines) + "\n"


FILES: tuple[str, ...] = ("engines.json", "engines.md")


def write(results: Sequence[EnginesResult], out: str | Path, *, force: bool = False
          ) -> list[Path]:
    """``out/engines.json`` (a list, one object per scenario) and ``engines.md`` (the tables),
    written whole beside the folder's other files (``outfolder.writing``)."""
    from ..io.outfolder import writing
    from ..io.results import dumps

    out = Path(out)
    with writing(out, "engines.out", "engines", force=force) as tmp:
        (tmp / "engines.json").write_text(dumps([r.to_dict() for r in results]) + "\n")
        (tmp / "engines.md").write_text("\n".join(markdown(r) for r in results))
    return [out / n for n in FILES]
