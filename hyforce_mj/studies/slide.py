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
force-prediction errors. :func:`write` puts ``slide.json``, ``slide.csv``, ``slide.md`` and the
figures ``force.png``, ``path.png``, ``tracking.png`` (+ ``default_rows.png``; :func:`figures`)
in a folder, whole.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..arm.sliding import DEFINITIONS, samples
from ..errors import InputError, RunError
from ..io.outfolder import writing
from ..io.results import dumps, versions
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


# ---------------------------------------------------------------------------------- output
def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


MD_COLUMNS = (("case", "case"), ("force_band_max_n", "band max [N]"),
              ("force_band_rms_n", "band rms [N]"), ("static_band_max_n", "static band max [N]"),
              ("mu0_max_dfc_n", "max |fc - fc(mu=0)| [N]"),
              ("tracking_error_max_mm", "track max [mm]"),
              ("tracking_error_rms_mm", "track rms [mm]"), ("false_releases", "false rel."),
              ("bounces", "bounces"), ("creep_max_mm", "creep [mm]"),
              ("friction_ratio_min", "|ft|/(mu fn) min"),
              ("reduced_window_dx_rel", "dx1/(fd/ke) vs reduced, moving"),
              ("max_force_prediction_error_n", "f_n pred. err [N]"),
              ("max_friction_prediction_error_n", "f_t pred. err [N]"),
              ("peak_torque_ratio", "peak torque/limit"))


def markdown(st: Study) -> str:
    """The table as Markdown, with the definitions."""
    head = "| " + " | ".join(h for _, h in MD_COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(MD_COLUMNS)]
    for r in st.rows:
        lines.append("| " + " | ".join(f"`{r[k]}`" if k == "case" else _fmt(r[k])
                                       for k, _ in MD_COLUMNS) + " |")
    t = st.scenario.task
    assert t is not None
    lines += ["", f"Scenario `{st.scenario.name}`: {t.path} of {t.length:g} mm at "
                  f"direction {t.direction_deg:g} deg in the plate's tangent frame, ramps "
                  f"{t.ramp:g} s, start {t.start!r} (+{t.settle:g} s), runs of {st.duration:g} s; "
                  f"{st.sensor()['text']}."]
    lines += [f"- {k}: {v}" for k, v in ROW_DEFINITIONS.items()]
    return "\n".join(lines) + "\n"


def csv(st: Study) -> str:
    lines = [",".join(ROW_KEYS)]
    for r in st.rows:
        lines.append(",".join("" if r[k] is None else repr(r[k]) if isinstance(r[k], float)
                              else str(r[k]) for k in ROW_KEYS))
    return "\n".join(lines) + "\n"


def figures(st: Study, folder: str | Path) -> list[Path]:
    """``force.png`` (fc - fd vs t, moving phase shaded, the band of each case),
    ``path.png`` (reference vs actual tangential path, and their difference) and
    ``tracking.png`` (tracking error vs t) of the sliding cases and static presses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    out: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        out.append(folder / name)
        fig.savefig(out[-1])
        plt.close(fig)

    fd = st.scenario.fd
    by = {r["case"]: r for r in st.rows}
    speeds = sorted({r["speed"] for r in st.rows if r["kind"] == "slide"})
    colours = plt.get_cmap("viridis")
    mus = sorted({r["mu"] for r in st.rows})
    col = {m: colours(0.15 + 0.7 * i / max(1, len(mus) - 1)) for i, m in enumerate(mus)}

    fig, axs = plt.subplots(len(speeds), 1, figsize=(8.5, 3.2 * len(speeds)), dpi=130,
                            squeeze=False)
    for ax, v in zip(axs[:, 0], speeds, strict=True):
        rows = [r for r in st.rows if r["speed"] == v and r["kind"] in ("slide",)]
        t0, t1 = rows[0]["window_start"], rows[0]["window_end"]
        ax.axvspan(t0, t1, color="0.92", label="moving phase")
        static = by.get("static_mu0")
        if static is not None:
            d = samples(st.runs["static_mu0"].solution.data)
            ax.plot(d[:, 0], 1e3 * (d[:, 4] - fd), color="0.4", ls=":", lw=1.0,
                    label="static press")
        for r in rows:
            d = samples(st.runs[r["case"]].solution.data)
            ax.plot(d[:, 0], 1e3 * (d[:, 4] - fd), color=col[r["mu"]], lw=1.0,
                    label=f"mu = {r['mu']:g}: band {1e3 * r['force_band_max_n']:.3g} mN")
            b = 1e3 * r["force_band_max_n"]
            ax.axhline(b, color=col[r["mu"]], lw=0.6, ls="--")
            ax.axhline(-b, color=col[r["mu"]], lw=0.6, ls="--")
        lim = 1.6e3 * max(r["force_band_max_n"] for r in rows)
        ax.set_ylim(-lim, lim)
        ax.set_xlim(t0 - 0.5, st.duration)
        ax.set_ylabel(r"$f_c - f_d$ [mN]")
        ax.set_title(f"{v:g} mm/s: normal force while sliding (band = max |fc - fd| while "
                     "moving)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t [s]")
    save(fig, "force.png")

    slides = [r for r in st.rows if r["kind"] == "slide"]
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.2), dpi=130)
    for r in slides:
        lg = st.logs[r["case"]]
        ls = "-" if r["speed"] == speeds[0] else "--"
        if r is slides[0]:
            axs[0].plot(lg[:, 3], lg[:, 4], color="k", lw=3, alpha=0.25, label="reference")
        axs[0].plot(lg[:, 1], lg[:, 2], color=col[r["mu"]], ls=ls, lw=1.0,
                    label=f"{r['speed']:g} mm/s, mu {r['mu']:g}")
        axs[1].plot(1e3 * (lg[:, 1] - lg[:, 3]), 1e3 * (lg[:, 2] - lg[:, 4]),
                    color=col[r["mu"]], ls=ls, lw=0.8)
    axs[0].set_xlabel("t1 [mm]")
    axs[0].set_ylabel("t2 [mm]")
    axs[0].set_title("tangential path of the tip centre (plate frame)", fontsize=9)
    axs[0].axis("equal")
    axs[0].legend(fontsize=7)
    axs[1].set_xlabel(r"actual - reference, t1 [$\mu$m]")
    axs[1].set_ylabel(r"t2 [$\mu$m]")
    axs[1].set_title("tracking error in the tangent plane", fontsize=9)
    axs[1].axis("equal")
    for a in axs:
        a.grid(alpha=0.3)
    save(fig, "path.png")

    fig, ax = plt.subplots(figsize=(8.5, 3.6), dpi=130)
    for r in slides:
        lg = st.logs[r["case"]]
        e = np.hypot(lg[:, 1] - lg[:, 3], lg[:, 2] - lg[:, 4])
        ls = "-" if r["speed"] == speeds[0] else "--"
        ax.plot(lg[:, 0], 1e3 * e, color=col[r["mu"]], ls=ls, lw=0.9,
                label=f"{r['speed']:g} mm/s, mu {r['mu']:g}")
    for v in speeds:
        r0 = next(r for r in slides if r["speed"] == v)
        ax.axvspan(r0["window_start"], r0["window_end"], color="0.85", alpha=0.35)
    ax.set_xlim(min(r["window_start"] for r in slides) - 0.5, st.duration)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"tracking error [$\mu$m]")
    ax.set_title("tangential tracking error |p - p_ref(t)| (moving phases shaded)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    save(fig, "tracking.png")

    ablation = [r for r in st.rows if r["kind"] == "default_rows"]
    if ablation:
        fig, axs = plt.subplots(len(speeds), 1, figsize=(8.5, 3.0 * len(speeds)), dpi=130,
                                squeeze=False)
        for ax, v in zip(axs[:, 0], speeds, strict=True):
            rows = [r for r in ablation if r["speed"] == v]
            if not rows:
                continue
            ax.axvspan(rows[0]["window_start"], rows[0]["window_end"], color="0.92",
                       label="moving phase")
            for r in rows:
                d = samples(st.runs[r["case"]].solution.data)
                ax.plot(d[:, 0], d[:, 4], color=col[r["mu"]], lw=1.0,
                        label=f"default rows, mu = {r['mu']:g}")
                cal = f"v{v:g}_mu{r['mu']:g}"
                if cal in st.runs:
                    d = samples(st.runs[cal].solution.data)
                    ax.plot(d[:, 0], d[:, 4], color=col[r["mu"]], lw=0.8, ls=":",
                            label=f"calibrated rows, mu = {r['mu']:g}")
            ax.axhline(fd, color="tab:green", ls="--", lw=0.8, label="$f_d$")
            ax.set_xlim(rows[0]["window_start"] - 0.5, st.duration)
            ax.set_ylabel("$f_c$ [N]")
            ax.set_title(f"{v:g} mm/s: MuJoCo's default friction rows (b_t = be, impratio 1) "
                         "against the calibrated ones", fontsize=9)
            ax.legend(fontsize=7, loc="lower right")
            ax.grid(alpha=0.3)
        axs[-1, 0].set_xlabel("t [s]")
        save(fig, "default_rows.png")
    return out


#: what ``write`` writes (and ``default_rows.png`` with the ablation's runs)
FILES = ("slide.json", "slide.csv", "slide.md", "force.png", "path.png", "tracking.png")


def write(st: Study, out: str | Path, *, force: bool = False) -> list[Path]:
    """``slide.json``, ``slide.csv``, ``slide.md`` and the figures in ``out``, each whole,
    beside the folder's other files (``outfolder.writing``; others' files: ``force``)."""
    out = Path(out)
    with writing(out, "slide.out", "slide", force=force) as tmp:
        (tmp / "slide.json").write_text(dumps(st.summary()) + "\n")
        (tmp / "slide.csv").write_text(csv(st))
        (tmp / "slide.md").write_text(markdown(st))
        names = [p.name for p in figures(st, tmp)]
    return [out / n for n in ("slide.json", "slide.csv", "slide.md", *names)]
