"""The sliding study (issue 15, item 2): does the normal force stay regulated while the tip
slides on the (tilted) plate, with and without Coulomb friction?

:func:`study` runs the arm scenario ``sc`` (a ``[task]`` with a path; units N, mm, s) for

* every ``(speed, mu)`` sliding case ("slide");
* its references: the same path at ``mu = 0`` (friction off), and the static press
  (``path = "none"``) at ``mu = 0`` and at every ``mu`` (the creep) ("static");
* optionally MuJoCo's default friction rows (``arm.friction_damping = be``,
  ``arm.impratio = 1``, what geom contacts do) at every sliding ``(speed, mu)``
  ("default_rows": the soft cone's sliding-speed normal force, see arm.contact);

and the reduced model once, at the arm's control period: the normal trace of every run is held
to it with :func:`hyforce_mj.studies.compare.agreement` (the reduced model has no tangent). Every run
has the same duration: the reduced model's switch time + settle + the longest motion + 0.5 s
(at least the scenario's). Per case (``ROW_KEYS``): the run's ``sliding`` block
(:mod:`hyforce_mj.arm.sliding`), the differences of its normal trace from its mu = 0 twin and
the static press's band over its window, the reduced-model agreement and the inner loop's
force-prediction errors. :func:`hyforce_mj.studies.slide_report.write` puts ``slide.json``,
``slide.csv``, ``slide.md`` and the figures ``force.png``, ``path.png``, ``tracking.png``
(+ ``default_rows.png``; ``slide_report.figures``) in a folder, whole.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arm.sliding import DEFINITIONS, samples
from ..errors import InputError, RunError
from ..io.results import versions
from ..loop.run import LoopOptions, RunResult, run
from ..scenario import Scenario, to_dict
from ..sim.budget import NO_LIMITS, Estimate, Hint, Limits, estimate_run, estimate_study
from ..sim.sensing import describe_pipeline
from ..sim.trajectory import COLUMNS
from .compare import agreement, arm_scenario

TAIL = 0.5  #: s simulated after the longest motion ends
ROW_KEYS: tuple[str, ...] = (
    "case", "kind", "path", "speed", "mu", "window_start", "window_end",
    "force_band_max_n", "force_band_rms_n", "tracking_error_max_mm", "tracking_error_rms_mm",
    "false_releases", "switches", "bounces", "creep_max_mm", "creep_final_mm",
    "friction_ratio_min", "friction_ratio_max", "mu0_max_dfc_n", "mu0_max_dx1_mm",
    "static_band_max_n", "static_band_rms_n", "reduced_max_dx_rel", "reduced_force_err_rel",
    "reduced_window_dx_rel", "reduced_window_dfc_rel",
    "max_force_prediction_error_n", "max_friction_prediction_error_n", "peak_torque_ratio",
    "saturated_steps", "termination")
ROW_DEFINITIONS = DEFINITIONS | {
    "mu0_max_dfc_n": "max |fc - fc(mu = 0, same path)| over the window [N]",
    "mu0_max_dx1_mm": "max |x1 - x1(mu = 0, same path)| over the window [mm]",
    "static_band": "the static press (path 'none', same mu) over this case's window [N]",
    "reduced": "compare.agreement with the reduced model at the arm's control period: "
               "max |dx1| / (fd/ke), max |dfc| / fd outside +-5 ms of events (whole run)",
    "reduced_window": "max |x1 - x1_reduced| / (fd/ke) and max |fc - fc_reduced| / fd over "
                      "the window",
    "default_rows": "MuJoCo's default friction rows (arm.friction_damping = be, "
                    "arm.impratio = 1): the sliding normal force carries mu*be*|v|",
}


@dataclass(frozen=True)
class Case:
    """One run of the study: ``kind`` "slide", "static" or "default_rows"."""

    kind: str
    speed: float  #: mm/s (0 for the static press)
    mu: float

    @property
    def label(self) -> str:
        mu = f"mu{self.mu:g}"
        if self.kind == "static":
            return f"static_{mu}"
        return f"{'default_rows_' if self.kind == 'default_rows' else ''}v{self.speed:g}_{mu}"


def cases(speeds: tuple[float, ...], mus: tuple[float, ...],
          default_rows: bool = False) -> list[Case]:
    """The runs of a study: slides at mu = 0 and every mu, static presses, ablations."""
    all_mu = tuple(dict.fromkeys((0.0, *mus)))
    out = [Case("slide", v, mu) for v in speeds for mu in all_mu]
    out += [Case("static", 0.0, mu) for mu in all_mu]
    if default_rows:
        out += [Case("default_rows", v, mu) for v in speeds for mu in mus if mu > 0]
    return out


def case_scenario(sc: Scenario, case: Case, duration: float) -> Scenario:
    """``sc`` with the case's speed, mu, path (the static press: "none") and duration."""
    task = {"path": "none"} if case.kind == "static" else {"speed": case.speed}
    arm: dict[str, Any] = {}
    if case.kind == "default_rows":
        arm = {"friction_damping": sc.environment.be, "impratio": 1.0}
    return sc.with_values(environment={"mu": case.mu}, task=task, arm=arm,
                          run={"duration": duration})


def _check(sc: Scenario, speeds: tuple[float, ...], mus: tuple[float, ...]) -> Scenario:
    if sc.task is None or not sc.task.moving:
        raise InputError("task.path", "the sliding study needs a [task] with path = 'line' or "
                                      "'circle' in the scenario")
    if not speeds or any(not (math.isfinite(v) and v > 0) for v in speeds):
        raise InputError("slide.speeds", f"must be positive speeds [mm/s], got {speeds}")
    if not mus or any(not (math.isfinite(m) and m >= 0) for m in mus):
        raise InputError("slide.mu", f"must be friction coefficients >= 0, got {mus}")
    sc = arm_scenario(sc)
    for v in speeds:  # validated like a scenario: ScenarioError names task.length etc.
        sc.with_values(task={"speed": v})
    for m in mus:
        sc.with_values(environment={"mu": m})
    return sc


def duration_for(sc: Scenario, speeds: tuple[float, ...]) -> float:
    """Run duration [s] covering every motion: the start (the reduced model's first switch
    + settle, or the given time) + the longest motion + TAIL, at least the scenario's."""
    task = sc.task
    assert task is not None
    if task.start == "switch":
        red = run(sc, plant="reduced", period=sc.arm.control_period)
        times = red.summary()["switch_times"]
        if not times:
            raise InputError("task.start", "the reduced model never switches to force mode: "
                                           "the motion would never start")
        t0 = times[0] + task.settle
    else:
        t0 = float(task.start)
    longest = max(task.ramp + float(task.length) / v for v in speeds)
    need = math.ceil((t0 + longest + TAIL) / 0.25) * 0.25
    return max(sc.run.duration, need)


def _window(data: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return data[(data[:, 0] >= t0 - 1e-9) & (data[:, 0] <= t1 + 1e-9)]


def _band(data: np.ndarray, fd: float, t0: float, t1: float) -> tuple[float, float]:
    e = _window(data, t0, t1)[:, COLUMNS.index("fc")] - fd
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e)))


def row(case: Case, res: RunResult, red: RunResult, twin: RunResult | None,
        static: RunResult | None) -> dict[str, Any]:
    """One line of the study table (``ROW_KEYS``)."""
    s = res.summary()
    sl = s["sliding"]
    fd = res.scenario.fd
    win = sl.get("window") or [math.nan, math.nan]
    data = samples(res.solution.data)
    out: dict[str, Any] = dict.fromkeys(ROW_KEYS)
    ratio = sl.get("friction_ratio") or {}
    out.update(
        case=case.label, kind=case.kind, path=sl["path"], speed=case.speed, mu=case.mu,
        window_start=win[0], window_end=win[1],
        force_band_max_n=sl.get("force_band_max_n"), force_band_rms_n=sl.get("force_band_rms_n"),
        tracking_error_max_mm=sl.get("tracking_error_max_mm"),
        tracking_error_rms_mm=sl.get("tracking_error_rms_mm"),
        false_releases=sl["false_releases"], switches=s["switches"], bounces=s["bounces"],
        creep_max_mm=sl.get("creep_max_mm"), creep_final_mm=sl.get("creep_final_mm"),
        friction_ratio_min=ratio.get("min"), friction_ratio_max=ratio.get("max"),
        max_force_prediction_error_n=s["max_force_prediction_error_n"],
        max_friction_prediction_error_n=s.get("max_friction_prediction_error_n"),
        peak_torque_ratio=max(s["peak_torque_ratio"]), saturated_steps=s["saturated_steps"],
        termination=s["termination"])
    if sl.get("started"):
        t0, t1 = win
        if twin is not None and twin is not res:
            a, b = _window(data, t0, t1), _window(samples(twin.solution.data), t0, t1)
            if len(a) == len(b) and np.allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-9):
                out["mu0_max_dfc_n"] = float(np.max(np.abs(a[:, 4] - b[:, 4])))
                out["mu0_max_dx1_mm"] = float(np.max(np.abs(a[:, 2] - b[:, 2])))
        if static is not None:
            out["static_band_max_n"], out["static_band_rms_n"] = _band(
                samples(static.solution.data), fd, t0, t1)
    agr = agreement(red, res)
    out.update(reduced_max_dx_rel=agr["max_dx_rel"], reduced_force_err_rel=agr["force_err_rel"])
    if sl.get("started"):
        a, b = _window(data, *win), _window(samples(red.solution.data), *win)
        if len(a) == len(b) and np.allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-9):
            ke = res.scenario.environment.ke
            out["reduced_window_dx_rel"] = float(np.max(np.abs(a[:, 2] - b[:, 2])) / (fd / ke))
            out["reduced_window_dfc_rel"] = float(np.max(np.abs(a[:, 4] - b[:, 4])) / fd)
    return out


def run_case(sc: Scenario, case: Case, duration: float, limits: Limits | None = None
             ) -> tuple[RunResult, np.ndarray]:
    """One case on the arm: the run and its tangential log ``(n, 5)``: t [s], the tip centre
    (t1, t2) and its reference (t1, t2) [mm] in the plate frame from the held point."""
    box: list[Any] = []  # the run's plant (the observer sees it), for its task log

    def grab(plant: Any, *_: Any) -> None:
        if not box:
            box.append(plant)

    res = run(case_scenario(sc, case, duration), plant="arm",
              loop=LoopOptions(observer=grab, limits=limits))
    if res.solution.failed:
        raise RunError(f"slide case {case.label}: {res.solution.message}")
    lg, mo = box[0].task_log(), box[0].motion
    return res, np.column_stack([lg[:, 0], mo.tangential(lg[:, 1:4]), mo.tangential(lg[:, 4:7])])


@dataclass
class Study:
    """What :func:`study` measured: the table rows, and the runs for the figures."""

    scenario: Scenario
    duration: float
    rows: list[dict[str, Any]]
    runs: dict[str, RunResult]
    reduced: RunResult
    logs: dict[str, np.ndarray]  #: per case: tangential s (2) and reference r (2) [mm] vs t

    def summary(self) -> dict[str, Any]:
        return {"scenario": self.scenario.name, "duration": self.duration, "rows": self.rows,
                "definitions": ROW_DEFINITIONS, "sensor": self.sensor(),
                "scenario_resolved": to_dict(self.scenario), "versions": versions()}

    def sensor(self) -> dict[str, Any]:
        """The noise and [sensor] stages every case ran with (sensing.describe_pipeline)."""
        first = next(iter(self.runs.values()), self.reduced)  # the arm's cases' period
        return describe_pipeline(self.scenario.noise, self.scenario.sensor, first.sample_time)


def estimate(sc: Scenario, todo: list[Case], duration: float) -> Estimate:
    """The study's cost (``budget.estimate_run`` of each arm case at ``duration`` [s] and of
    the reduced twin at the control period): rows (its largest run's bound by ``max_rows``),
    the arm's physics steps, runs; what it writes (tables, figures) is not counted."""
    total = estimate_run(sc.with_values(run={"duration": duration}), "reduced",
                         sc.arm.control_period, written=False)
    for case in todo:
        total = total + estimate_run(case_scenario(sc, case, duration), "arm", written=False)
    return estimate_study(total, Hint("slide.speeds", "give fewer slide.speeds or slide.mu"),
                          "slide")


def study(sc: Scenario, speeds: tuple[float, ...] = (20.0, 50.0),
          mus: tuple[float, ...] = (0.2, 0.5), default_rows: bool = False,
          progress: Callable[[str], None] | None = None, *,
          limits: Limits | None = None) -> Study:
    """Run the study (see the module docstring); ``progress`` gets each case's label. Its
    total (:func:`estimate`) is refused above ``limits`` (default ``budget.Limits()``) before
    the first arm run (``LimitError``, exit 2)."""
    sc = _check(sc, tuple(speeds), tuple(mus))
    duration = duration_for(sc, tuple(speeds))
    todo = cases(tuple(speeds), tuple(mus), default_rows)
    base = sc.with_values(run={"duration": duration})
    estimate(sc, todo, duration).check(limits)
    red = run(base, plant="reduced", period=sc.arm.control_period,
              loop=LoopOptions(limits=NO_LIMITS))
    runs: dict[Case, RunResult] = {}
    logs: dict[str, np.ndarray] = {}
    for case in todo:
        if progress is not None:
            progress(case.label)
        runs[case], logs[case.label] = run_case(sc, case, duration, NO_LIMITS)  # total checked
    rows = []
    for case in todo:
        res = runs[case]
        twin = runs.get(Case("slide", case.speed, 0.0)) if case.kind != "static" else None
        static = runs.get(Case("static", 0.0, case.mu))
        rows.append(row(case, res, red, twin, static))
    return Study(sc, duration, rows, {c.label: r for c, r in runs.items()}, red, logs)
