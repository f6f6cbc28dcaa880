"""Regenerate every table and figure of README.md and docs/ from the current code (each
table's block lives in one page: README.md or docs/*.md).

    python -m benchmarks.readme [--out results/regen] [--only table1,mc,...] [--img docs/img]
                                [--readme README.md --write] [--workers N] [--quiet]

Each part runs the study the README quotes (the same command line, through the same domain
functions) and writes its markdown to ``OUT/<part>.md``; figure parts write PNGs into
``--img``. With ``--write`` the README's block of each part, the text between
``<!-- regen:PART -->`` and ``<!-- /regen:PART -->``, is replaced by the fresh markdown (the
text around the markers is left as it is). Parts (``--only``; default: all, in this order):

    table1         Table I on the reduced model (hyforce sweep paper_nominal --ke 1,...,500)
    table1_arm     Table I on the arm beside the reduced model (ke 5, 10, 25, 50; tol 0.01 mm)
    mc             noise Monte Carlo, reduced (sigma 0.01, 0.5, 1, 2 N; 20 runs)
    mc_arm         noise Monte Carlo on the arm (sigma 0.5, 2 N; 4 runs)
    calibration    press-test identification, Panda and UR5, ke 1 ... 500 N/mm
    compare        arm against the reduced model, the shipped arm-comparable scenarios
    robots         one row per robot that runs (hyforce robots --table) and the refused loaders
    engines        the reduced model, the MuJoCo arm and the Drake arm side by side
                   (hyforce engines arm_nominal arm_tilted arm_ke200 discontinuous_bounce arm_noisy)
    scenarios      the shipped scenarios' headline numbers (every scenarios/*.toml)
    figures        docs/img: fig7, fig8, fig9, timeseries (+ sweep.png from table1's table.csv)
    video_frame    docs/img/video_frame.png: a frame of the arm_nominal film (pretty preset)
    bench          the benchmark table (python -m benchmarks.run)
    laws           laws compared, reduced (hyforce laws paper_nominal --laws hybrid,...,spott)
                   + docs/img/laws.png
    laws_noise     the same with --noise 0.5 --runs 20
    laws_arm       the same with --plant arm (Panda; minutes)
    basin          no-bounce maps, reduced (hyforce basin paper_nominal --x1 -40:0:100
                   --x2 0:100:100) + docs/img/basin_<law>.png
    basin_arm      the 6 x 6 map on the arm and its agreement with the reduced model
                   (--plant arm --x1 -40:0:6 --x2 0:100:6) + docs/img/basin_arm_<law>.png (minutes)
    slide          sliding on the arm (hyforce slide arm_slide_v20_mu0p5 --speeds 20,50 --mu
                   0.2,0.5 --default-rows) + docs/img/slide_<figure>.png (minutes)
    sensor_limits  the [sensor] stages' detection thresholds (python -m benchmarks.sensor_limits)
    box_mc         interval Monte Carlo (python -m benchmarks.box_montecarlo) +
                   docs/img/bounce_rate_vs_ke.png (the longest part)
    robust         the robust design for ke 5:20, be 0.2:0.4, fd 5 (hyforce design --ke 5:20 ...)

Progress goes to stderr (off with ``--quiet`` or when stderr is not a terminal).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TABLE1_KE = (1.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)
ARM_KE = (5.0, 10.0, 25.0, 50.0)
MC_SIGMA = (0.01, 0.5, 1.0, 2.0)
MC_RUNS = 20
MC_ARM_SIGMA = (0.5, 2.0)
MC_ARM_RUNS = 4
CAL_KE = (1.0, 5.0, 10.0, 25.0, 50.0, 100.0, 200.0, 500.0)
CAL_BE = 0.3
#: (scenario, duration [s]) of the compare table: 3 s, the bounce case 4.5 s
COMPARE = (("arm_nominal", 3.0), ("arm_soft", 3.0), ("fig8_ke25", 3.0), ("arm_stiff", 3.0),
           ("arm_very_stiff", 3.0), ("arm_tilted", 3.0), ("arm_ur5", 3.0),
           ("discontinuous_bounce", 4.5), ("arm_natural_mass", 3.0))
#: (scenario, duration [s]) of the engines page (hyforce engines ... --duration D)
ENGINES = (("arm_nominal", 3.0), ("arm_tilted", 3.0), ("arm_ke200", 3.0),
           ("discontinuous_bounce", 4.5), ("arm_noisy", 3.0))
#: the shipped scenarios of the headline table and what each one is
SCENARIOS = (
    ("paper_nominal", "the paper's nominal case (Fig. 7), reduced"),
    ("fig8_ke5", "Fig. 8 stiffness set, designed per ke"),
    ("fig8_ke10", "Fig. 8 stiffness set, designed per ke"),
    ("fig8_ke25", "Fig. 8 stiffness set, designed per ke"),
    ("fig8_ke50", "Fig. 8 stiffness set, designed per ke"),
    ("fig9_sigma0p01", "Fig. 9 noise set, 1 ms sensor"),
    ("fig9_sigma0p5", "Fig. 9 noise set, 1 ms sensor"),
    ("fig9_sigma1p0", "Fig. 9 noise set, 1 ms sensor"),
    ("fig9_sigma2p0", "Fig. 9 noise set, 1 ms sensor"),
    ("discontinuous_bounce", "Sec. III law on ke = 50 N/mm from 5 mm"),
    ("arm_nominal", "the nominal case on the Panda (shaped unit mass)"),
    ("arm_soft", "ke = 5 N/mm on the Panda"),
    ("arm_stiff", "ke = 50 N/mm on the Panda"),
    ("arm_very_stiff", "ke = 500 N/mm on the Panda"),
    ("arm_ke200", "ke = 200 N/mm on the Panda (the engines page's stiff case)"),
    ("arm_tilted", "plate tilted 30 degrees"),
    ("arm_noisy", "sigma = 0.5 N force noise on the arm"),
    ("arm_ur5", "the UR5 through the same code path"),
    ("arm_ur10", "the UR10 (example-robot-data), plate point and home derived"),
    ("arm_kinova", "the Kinova Jaco 2 (6 DoF; .dae meshes replaced), plate point derived"),
    ("arm_xarm7", "the xArm7 (7 DoF, redundant), plate point and home derived"),
    ("arm_natural_mass", "no inertia shaping: the arm's own mass along the normal, design redone"),
    ("mismatch_ke25", "designed for ke = 10 N/mm, presses on ke = 25 N/mm"),
    ("robust_box", "robust design over ke in [5, 20], be in [0.2, 0.4], run on the corner "
                   "ke = 20, be = 0.2"),
    ("surface_step", "the nominal case; at t = 3 s the surface stiffens from ke = 10 to 25 N/mm"),
    ("affine_hybrid", "the paper's Hc on the nominal case written as an affine law (data)"),
    ("law_impedance", "baseline: pure position (impedance) control, no switch"),
    ("law_guarded", "guarded move: approach at 2 mm/s, stop and hold at fc >= fd"),
    ("law_spott", "the Spott-De Priester-Sanfelice law (position-error detection, 3-state "
                  "force hysteresis)"),
    ("arm_wrist_sensor", "the nominal case on the Panda through a tared wrist F/T sensor "
                         "(bias, low-pass, quantisation, delay)"),
    ("arm_slide_static", "static press on the 30-degree plate, mu = 0.5 (creep reference)"),
    ("arm_slide_v20_mu0p2", "slides 100 mm down the 30-degree plate at 20 mm/s, mu = 0.2"),
    ("arm_slide_v20_mu0p5", "slides 100 mm down the 30-degree plate at 20 mm/s, mu = 0.5"),
    ("arm_slide_v50_mu0p2", "slides 100 mm down the 30-degree plate at 50 mm/s, mu = 0.2"),
    ("arm_slide_v50_mu0p5", "slides 100 mm down the 30-degree plate at 50 mm/s, mu = 0.5"),
    ("arm_slide_circle", "draws a 40 mm-radius circle on the 30-degree plate at 30 mm/s, "
                         "mu = 0.5"),
    ("arm_flat_tool", "the nominal case with a flat tool (10 mm-radius disc, 4 contact points)"),
    ("arm_sphere_surface", "the nominal case on a 100 mm-radius sphere, 30 degrees off its pole"),
    ("arm_cylinder_surface", "the nominal case on a 60 mm-radius cylinder"),
    ("arm_cylinder_slide", "slides 40 mm across the 60 mm-radius cylinder at 20 mm/s: the "
                           "normal turns 28 degrees"),
)
#: hyforce laws --laws ...: the six laws of the comparison
LAWS6 = ("hybrid", "discontinuous", "threshold", "impedance", "guarded", "spott")
LAWS_SIGMA, LAWS_RUNS = 0.5, 20
BASIN_GRID = ((-40.0, 0.0, 100), (0.0, 100.0, 100))  #: --x1, --x2 (reduced)
BASIN_ARM_GRID = ((-40.0, 0.0, 6), (0.0, 100.0, 6))  #: --x1, --x2 (arm)
BASIN_LABEL = {"hybrid": "hybrid (Hc)"}
SLIDE = ("arm_slide_v20_mu0p5", (20.0, 50.0), (0.2, 0.5))  #: scenario, --speeds, --mu
ROBUST = ((5.0, 20.0), (0.2, 0.4), 5.0)  #: hyforce design --ke 5:20 --be 0.2:0.4 --fd 5
VIDEO_FRAME_T = 2.0  #: s, the gallery frame's time in the arm_nominal film (force regulated)


@dataclass
class Context:
    out: Path
    img: Path
    workers: int | None
    progress: bool


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 'es' if word.endswith('h') else 's'}"


# ------------------------------------------------------------------------------- parts
def part_table1(ctx: Context) -> str:
    """Table I: ``hyforce sweep scenarios/paper_nominal.toml --ke 1,...,500``."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.sweep import sweep
    from hyforce_mj.studies.sweep_case import SweepParams

    res = sweep(load(SHIPPED / "paper_nominal.toml"), SweepParams(ke=TABLE1_KE),
                ctx.out / "table1", ctx.workers, None, ctx.progress)
    return res.markdown


def arm_table1_rows(arm: list[dict[str, Any]], red: list[dict[str, Any]]) -> list[str]:
    """Rows ``| ke | x0 Hc arm / reduced | ... |`` from two sweeps' table rows."""
    def num(v: Any) -> str:
        return "-" if v is None else f"{float(v):.4g}"

    rows = []
    for a, r in zip(arm, red, strict=True):
        cells = [f"{num(a[f'x0_{law}'])} / {num(r[f'x0_{law}'])}"
                 for law in ("hybrid", "discontinuous", "threshold")]
        rows.append(f"| {float(a['ke']):g} | " + " | ".join(cells) + " |")
    return rows


def part_table1_arm(ctx: Context) -> str:
    """Table I on the arm (``hyforce sweep scenarios/arm_nominal.toml --ke 5,10,25,50 --tol
    0.01``) beside the reduced model with the same unilateral contact and tolerance."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.sweep import sweep
    from hyforce_mj.studies.sweep_case import SweepParams

    sc = load(SHIPPED / "arm_nominal.toml")
    t0 = time.perf_counter()
    arm = sweep(sc, SweepParams(ke=ARM_KE, tol=0.01), ctx.out / "table1_arm", ctx.workers, None,
                ctx.progress)
    wall = time.perf_counter() - t0
    red = sweep(sc, SweepParams(ke=ARM_KE, tol=0.01, plant="reduced"), ctx.out / "table1_arm_red",
                ctx.workers, None, ctx.progress)
    md = ["| ke [N/mm] | x0 Hc arm / reduced | x0 disc arm / reduced | x0 threshold arm / reduced |",
          "|---|---|---|---|", *arm_table1_rows(list(arm.table), list(red.table))]
    n = ctx.workers or os.cpu_count() or 1
    print(f"regen: table1_arm: {len(arm.cases)} arm cases in {wall:.1f} s with {n} "
          f"worker{'s' if n > 1 else ''}", file=sys.stderr)
    return "\n".join(md) + "\n"


def mc_markdown(scenario: str, sigma: tuple[float, ...], runs: int, ctx: Context | None,
                folder: str) -> str:
    """``hyforce montecarlo SCENARIO --sigma ... --runs N`` (the CLI's parameters)."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.montecarlo import MCParams, montecarlo

    sc = load(SHIPPED / f"{scenario}.toml")
    period = {"sample_time": sc.noise.sample_time} if sc.noise.sample_time > 0 else {}
    params = MCParams(sigma=sigma, runs=runs, laws=("hybrid", "threshold"), seed=sc.noise.seed,
                      **period)
    out = ctx.out / folder if ctx is not None else None
    res = montecarlo(sc, params, out, ctx.workers if ctx else 1, None,
                     bool(ctx and ctx.progress))
    return res.markdown


def part_mc(ctx: Context) -> str:
    return mc_markdown("paper_nominal", MC_SIGMA, MC_RUNS, ctx, "mc")


def part_mc_arm(ctx: Context) -> str:
    """The arm's Monte Carlo table (its definitions are the reduced table's, printed once)."""
    md = mc_markdown("arm_nominal", MC_ARM_SIGMA, MC_ARM_RUNS, ctx, "mc_arm")
    return md.split("\n\n")[0] + "\n"


def calibration_row(ke: float) -> str:
    """``| ke | Panda ke error | Panda be error | UR5 ke error | UR5 be error | omega dt |``."""
    from hyforce_mj.arm.calibration import calibrate

    p, u = calibrate("panda", ke, CAL_BE), calibrate("ur5", ke, CAL_BE)
    return (f"| {ke:g} | {p.ke_error:+.1e} | {p.be_error:+.1e} | {u.ke_error:+.1e} | "
            f"{u.be_error:+.1e} | {p.omega_dt:.3f} |")


def part_calibration(ctx: Context) -> str:
    md = ["| ke [N/mm] | Panda ke error | Panda be error | UR5 ke error | UR5 be error | "
          "sqrt(ke/m_true)*dt (Panda) |", "|---|---|---|---|---|---|"]
    for ke in _bar(CAL_KE, "calibration", ctx.progress):
        md.append(calibration_row(ke))
    return "\n".join(md) + "\n"


def compare_row(name: str, duration: float) -> str:
    """One row of the compare table (``hyforce compare scenarios/NAME.toml --duration D``)."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.compare import compare

    r = compare(load(SHIPPED / f"{name}.toml"), duration=duration)
    d = r["switch_time_diff_max"]
    arm = r["arm"]
    torque = max(arm.get("peak_torque_ratio") or [float("nan")])
    return (f"| `{name}` | {r['ke']:g} | {100 * r['max_dx_rel']:.3f} % | "
            f"{100 * r['force_err_rel']:.3f} % | {r['switches']['reduced']} / "
            f"{r['switches']['arm']} | {r['bounces']['reduced']} / {r['bounces']['arm']} | "
            f"{'-' if d is None else f'{1e3 * d:.3g} ms'} | "
            f"{arm.get('max_tangential_drift_mm', float('nan')):.2g} mm | {torque:.2f} |")


def part_compare(ctx: Context) -> str:
    md = ["| scenario | ke [N/mm] | max abs dx1 / (fd/ke) | max abs dfc / fd | switches red./arm |"
          " bounces red./arm | switch time diff | tangential drift | peak torque/limit |",
          "|---" * 9 + "|"]
    for name, dur in _bar(COMPARE, "compare", ctx.progress):
        md.append(compare_row(name, dur))
    return "\n".join(md) + "\n"


def part_robots(ctx: Context) -> str:
    """``hyforce robots --table``: every example-robot-data arm that runs, measured on the
    nominal scenario; then the loaders refused, with their one-line reason."""
    from hyforce_mj.studies.robots import robot_row, robots, table

    infos = robots()
    runs = [i for i in infos if i.runs]
    rows = [robot_row(i.name) for i in _bar(runs, "robots", ctx.progress)]
    md = [table(rows), "", "| refused loader | why |", "|---|---|"]
    md += [f"| {i.name} | {i.reason} |" for i in infos if not i.runs]
    return "\n".join(md) + "\n"


def part_engines(ctx: Context) -> str:
    """``hyforce engines scenarios/NAME.toml --duration D`` for each case of ENGINES, on every
    installed engine."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.engines import engines, markdown

    engines(load(SHIPPED / "arm_nominal.toml"), duration=0.05)  # imports, the compiled step
    return "\n".join(markdown(engines(load(SHIPPED / f"{name}.toml"), duration=dur))
                     for name, dur in _bar(ENGINES, "engines", ctx.progress))


def headline(name: str) -> str:
    """One shipped scenario's headline numbers (``hyforce run scenarios/NAME.toml``)."""
    from hyforce_mj.loop.run import run
    from hyforce_mj.scenario import SHIPPED, load

    s = run(load(SHIPPED / f"{name}.toml")).summary.to_dict()
    parts = [_plural(s["switches"], "switch"), _plural(s["bounces"], "bounce")]
    if s.get("impact_velocity") is not None:
        parts.append(f"impact {s['impact_velocity']:.4g} mm/s")
        vmax = (s.get("design") or {}).get("v_max")
        if vmax is not None and s["impact_velocity"] > vmax:
            parts.append(f"above v* = {vmax:.3g} mm/s (outside the guarantee)")
    if s["switch_times"]:
        parts.append(f"first switch t = {s['switch_times'][0]:.3f} s")
    parts.append(f"final x1 = {s['final_position']:.4g} mm, fc = {s['final_force']:.4g} N")
    return ", ".join(parts)


def part_scenarios(ctx: Context) -> str:
    md = ["| scenario | what | headline (measured, `hyforce run`) |", "|---|---|---|"]
    for name, what in _bar(SCENARIOS, "scenarios", ctx.progress):
        md.append(f"| `{name}` | {what} | {headline(name)} |")
    return "\n".join(md) + "\n"


def part_figures(ctx: Context) -> str:
    from hyforce_mj.viz import figures

    table = ctx.out / "table1" / "table.csv"
    made = figures.gallery(ctx.out / "figures", figures.NOMINAL,
                           table if table.is_file() else None)
    paths = [_copy(p, ctx.img / p.name) for p in made]  # docs/img: the repository's figures
    return "\n".join(f"- `{p}`" for p in paths) + "\n"


def part_video_frame(ctx: Context) -> str:
    """docs/img/video_frame.png: the frame at VIDEO_FRAME_T of the arm_nominal film."""
    import imageio.v2 as iio
    from PIL import Image

    from hyforce_mj.scenario import SHIPPED
    from hyforce_mj.viz.video import VideoOptions, export

    mp4 = ctx.out / "arm_nominal.mp4"  # hyforce video scenarios/arm_nominal.toml --preset pretty
    r = export(SHIPPED / "arm_nominal.toml", mp4, VideoOptions("pretty"), progress=ctx.progress)
    with iio.get_reader(mp4) as reader:
        frame = reader.get_data(round(VIDEO_FRAME_T * r.fps))
    ctx.img.mkdir(parents=True, exist_ok=True)
    png = ctx.img / "video_frame.png"
    Image.fromarray(frame).save(png)
    return f"- `{png}` (arm_nominal, t = {VIDEO_FRAME_T:g} s, pretty preset)\n"


def part_bench(ctx: Context) -> str:
    res = subprocess.run([sys.executable, "-m", "benchmarks.run"], cwd=ROOT, check=True,
                         stdout=subprocess.PIPE, text=True)
    return res.stdout


# ------------------------------------------------------------------- later studies' parts
def _copy(src: Path, dst: Path) -> Path:
    """``src`` copied to ``dst`` and recorded as hyforce's in its folder (docs/img: so that
    ``hyforce figures --out docs/img`` may replace it, hyforce_mj.io.outfolder)."""
    import shutil

    from hyforce_mj.io.outfolder import record

    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    record(dst.parent, [dst.name], "readme")
    return dst


def laws_markdown(ctx: Context, folder: str, plant: str | None = None, sigma: float = 0.0,
                  runs: int = 1) -> str:
    """``hyforce laws scenarios/paper_nominal.toml --laws LAWS6 [--plant P] [--noise S
    --runs N] --out OUT/folder``: the table (its definitions are the README's prose)."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.laws import LawsParams, study, write

    sc = load(SHIPPED / "paper_nominal.toml")
    res = study(sc, LawsParams(laws=LAWS6, plant=plant, sigma=sigma, runs=runs,
                               seed=sc.noise.seed))
    write(res, ctx.out / folder)
    return res.markdown.split("\n\n")[0] + "\n"


def part_laws(ctx: Context) -> str:
    """The laws compared, reduced, noise-free; docs/img/laws.png is its figure."""
    md = laws_markdown(ctx, "laws")
    _copy(ctx.out / "laws" / "laws.png", ctx.img / "laws.png")
    return md


def part_laws_noise(ctx: Context) -> str:
    return laws_markdown(ctx, "laws_noise", sigma=LAWS_SIGMA, runs=LAWS_RUNS)


def part_laws_arm(ctx: Context) -> str:
    return laws_markdown(ctx, "laws_arm", plant="arm")


def _basin(ctx: Context, folder: str, grid: tuple[Any, Any], plant: str | None) -> Any:
    """``hyforce basin scenarios/paper_nominal.toml --x1 .. --x2 .. [--plant arm] --out``."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.basin import basin
    from hyforce_mj.studies.basin_start import BasinParams

    params = BasinParams(x1=grid[0], x2=grid[1], plant=plant)
    return basin(load(SHIPPED / "paper_nominal.toml"), params, ctx.out / folder, ctx.workers,
                 None, ctx.progress)


def _others(c: dict[str, int]) -> str:
    return f"{c['zeno']} / {c['false_detection']} / {c['failed']}"


def part_basin(ctx: Context) -> str:
    """Per law: status counts, clean fraction and area, the largest clean impact velocity;
    docs/img/basin_<law>.png."""
    res = _basin(ctx, "basin", BASIN_GRID, None)
    md = ["| law | clean | bounce | zeno / false det. / failed | clean fraction | clean area "
          "[mm*mm/s] | largest clean impact velocity [mm/s] |", "|---" * 7 + "|"]
    for law, s in res.summary.items():
        c = s["counts"]
        v = [r["impact_velocity"] for r in res.table
             if r["law"] == law and r["status"] == "clean" and r["impact_velocity"] is not None]
        top = f"{max(v):.4g}" if v else "-"
        md.append(f"| {BASIN_LABEL.get(law, law)} | {c['clean']} | {c['bounce']} | "
                  f"{_others(c)} | {s['clean_fraction']:.3g} | {s['clean_area']:.4g} | "
                  f"{top} |")
        _copy(ctx.out / "basin" / f"basin_{law}.png", ctx.img / f"basin_{law}.png")
    return "\n".join(md) + "\n"


def part_basin_arm(ctx: Context) -> str:
    """The arm's map, its counts and the agreement of each law's statuses with the reduced
    model on the same grid (unilateral contact); docs/img/basin_arm_<law>.png."""
    res = _basin(ctx, "basin_arm", BASIN_ARM_GRID, "arm")
    agree = res.meta["agreement"]
    n = BASIN_ARM_GRID[0][2] * BASIN_ARM_GRID[1][2]
    md = ["| law | clean | bounce | zeno / false det. / failed | clean fraction | agreement "
          "with the reduced model |", "|---" * 6 + "|"]
    for law, s in res.summary.items():
        c = s["counts"]
        same = round(agree[law] * n)
        md.append(f"| {BASIN_LABEL.get(law, law)} | {c['clean']} | {c['bounce']} | "
                  f"{_others(c)} | {s['clean_fraction']:.3g} | {same}/{n} = "
                  f"{agree[law]:.3g} |")
        _copy(ctx.out / "basin_arm" / f"basin_{law}.png", ctx.img / f"basin_arm_{law}.png")
    laws = list(res.summary)
    md += ["", f"On the arm (Panda, {BASIN_ARM_GRID[0][2]} x {BASIN_ARM_GRID[1][2]} starts): "
           "clean " + ", ".join(str(res.summary[k]["counts"]["clean"]) for k in laws)
           + f" of {n} starts ({', '.join(laws)}); agreement with the reduced model on the "
           "same grid (unilateral contact, as the arm's): "
           + ", ".join(f"{round(agree[k] * n)}/{n} = {agree[k]:.3g} ({k})" for k in laws) + "."]
    return "\n".join(md) + "\n"


def _small(v: Any) -> str:
    """Band numbers [N]: 2.9e-05 below 1 mN, else two significant digits (5.0, 4.5)."""
    if v is None:
        return "-"
    return f"{v:.1e}" if 0 < abs(v) < 1e-3 else f"{v:#.2g}"


def _track(v: Any) -> str:
    return "-" if v is None else f"{v:#.2g}"


def _ratio(r: dict[str, Any]) -> str:
    if r["mu"] == 0 or r["friction_ratio_min"] is None:
        return "-"
    lo, hi = r["friction_ratio_min"], r["friction_ratio_max"]
    return f"{lo:.3f}" if f"{lo:.3f}" == f"{hi:.3f}" else f"{lo:.3f}-{hi:.3f}"


def slide_rows(rows: list[dict[str, Any]]) -> list[str]:
    """The README rows of a slide study's rows: each sliding case, the static presses as one
    row (their worst band and creep), each default-rows ablation."""
    import math

    out = []
    for r in rows:
        if r["kind"] == "static":
            continue
        what = f"{r['speed']:g} mm/s, mu = {r['mu']:g}"
        if r["kind"] == "default_rows":
            what = "MuJoCo's default friction rows, " + what
        out.append(f"| {what} | {_small(r['force_band_max_n'])} | "
                   f"{_small(r['force_band_rms_n'])} | {_small(r['mu0_max_dfc_n'])} | "
                   f"{_track(r['tracking_error_max_mm'])} | {r['false_releases']} | "
                   f"{r['bounces']} | {_ratio(r)} |")
    static = [r for r in rows if r["kind"] == "static"]
    if static:
        def worst(k: str) -> Any:
            v = [r[k] for r in static if r[k] is not None]
            return max(v) if v else None

        creep = worst("creep_max_mm")
        note = "-" if creep is None else (
            f"creep < {10.0 ** math.ceil(math.log10(creep)):.0e} mm" if creep > 0 else "no creep")
        row = (f"| static press (any mu) | {_small(worst('force_band_max_n'))} | "
               f"{_small(worst('force_band_rms_n'))} | - | - | "
               f"{sum(r['false_releases'] for r in static)} | "
               f"{sum(r['bounces'] for r in static)} | {note} |")
        n_slide = sum(r["kind"] == "slide" for r in rows)
        out.insert(n_slide, row)
    return out


def part_slide(ctx: Context) -> str:
    """``hyforce slide scenarios/arm_slide_v20_mu0p5.toml --speeds 20,50 --mu 0.2,0.5
    --default-rows``; docs/img/slide_<figure>.png."""
    from hyforce_mj.scenario import SHIPPED, load
    from hyforce_mj.studies.slide import study
    from hyforce_mj.studies.slide_report import write

    name, speeds, mus = SLIDE

    def progress(case: str) -> None:
        print(f"regen: slide: {case}", file=sys.stderr, flush=True)

    st = study(load(SHIPPED / f"{name}.toml"), speeds, mus, True,
               progress=progress if ctx.progress else None)
    for f in write(st, ctx.out / "slide"):
        if f.suffix == ".png":
            _copy(f, ctx.img / f"slide_{f.name}")
    md = ["| case | max abs(fc - fd) while moving [N] | rms [N] | max abs(fc - fc(mu = 0)) [N] "
          "| tracking max [mm] | false releases | bounces | abs(f_t)/(mu f_n) |",
          "|---" * 8 + "|", *slide_rows(st.rows)]
    return "\n".join(md) + "\n"


def part_sensor_limits(ctx: Context) -> str:
    """``python -m benchmarks.sensor_limits``: the README's table of its bisections."""
    from benchmarks import sensor_limits

    rows = sensor_limits.rows()
    (ctx.out / "sensor_limits.json").write_text(__import__("json").dumps(rows, indent=1))
    return sensor_limits.readme_table(rows)


def part_box_mc(ctx: Context) -> str:
    """``python -m benchmarks.box_montecarlo OUT/box``: its table and
    docs/img/bounce_rate_vs_ke.png (journaled in OUT/box: an interrupted run resumes)."""
    from benchmarks import box_montecarlo as box

    out = ctx.out / "box"
    out.mkdir(parents=True, exist_ok=True)
    cases = box.run_all(out, *box.RUNS)
    _copy(box.figure(out, cases), ctx.img / "bounce_rate_vs_ke.png")
    return box.markdown(cases)


def part_robust(ctx: Context) -> str:
    """``hyforce design --ke 5:20 --be 0.2:0.4 --fd 5``: the robust design in one row."""
    from hyforce_mj.core.robust import robust_design

    ke, be, fd = ROBUST
    d = robust_design(ke, be, fd)
    md = ["| ke box [N/mm] | be box [N*s/mm] | fd [N] | kf | admissible kf (every plant) | "
          "x1d [mm] | gamma1 [N] (max) | gamma2 [N] (range) | v* [mm/s] (worst plant) |",
          "|---" * 9 + "|",
          f"| [{ke[0]:g}, {ke[1]:g}] | [{be[0]:g}, {be[1]:g}] | {fd:g} | {d.kf:.4g} | "
          f"{d.kf_range[0]:.4g}-{d.kf_range[1]:.4g} | {d.x1d:.4g} | {d.gamma1:.3g} "
          f"({d.gamma1_range[1]:.3g}) | {d.gamma2:.4g} ({d.gamma2_range[0]:.4g}-"
          f"{d.gamma2_range[1]:.4g}) | {d.v_max:.4g} |"]
    return "\n".join(md) + "\n"


PARTS: dict[str, Callable[[Context], str]] = {
    "table1": part_table1, "table1_arm": part_table1_arm, "mc": part_mc, "mc_arm": part_mc_arm,
    "calibration": part_calibration, "compare": part_compare, "robots": part_robots,
    "engines": part_engines,
    "scenarios": part_scenarios,
    "figures": part_figures, "video_frame": part_video_frame, "bench": part_bench,
    "laws": part_laws, "laws_noise": part_laws_noise, "laws_arm": part_laws_arm,
    "basin": part_basin, "basin_arm": part_basin_arm, "slide": part_slide,
    "sensor_limits": part_sensor_limits, "box_mc": part_box_mc, "robust": part_robust,
}
FIGURE_PARTS = ("figures", "video_frame")  #: parts without a README block


def _bar(items: Any, what: str, on: bool) -> Any:
    from tqdm import tqdm

    return tqdm(items, desc=what, file=sys.stderr, disable=not on, leave=False)


# ----------------------------------------------------------------------- README blocks
def marker_re(part: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- regen:{part} -->\n)(.*?)(<!-- /regen:{part} -->)", re.S)


def doc_files() -> list[Path]:
    """The pages that hold regen blocks: README.md and docs/*.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def all_blocks(files: list[Path] | None = None) -> dict[str, tuple[Path, str]]:
    """part -> (the page holding its block, the block's text), over ``files``
    (default :func:`doc_files`); a part whose block appears twice is an error."""
    out: dict[str, tuple[Path, str]] = {}
    for f in files or doc_files():
        for part, body in blocks(f.read_text()).items():
            if part in out:
                raise ValueError(f"regen:{part} in both {out[part][0]} and {f}")
            out[part] = (f, body)
    return out


def blocks(text: str) -> dict[str, str]:
    """part -> the README text between its markers (without the blank line before the end)."""
    return {m.group(1): m.group(2).rstrip("\n") + "\n"
            for m in re.finditer(r"<!-- regen:(\w+) -->\n(.*?)<!-- /regen:\1 -->", text, re.S)}


def replace_block(text: str, part: str, body: str) -> str:
    """``text`` with the block of ``part`` replaced by ``body`` and a blank line (a table
    must end before the closing marker); KeyError if there is no such block."""
    pat = marker_re(part)
    if not pat.search(text):
        raise KeyError(part)
    return pat.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n\n" + m.group(3), text,
                   count=1)


def table_rows(block: str) -> list[list[str]]:
    """The cells of every markdown table row in ``block`` (header and rule excluded)."""
    rows = [ln for ln in block.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows[2:]]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.readme",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/regen", help="folder of the parts' markdown and "
                                                           "studies (default results/regen)")
    ap.add_argument("--only", default=",".join(PARTS), help="comma list of " + ",".join(PARTS))
    ap.add_argument("--img", default=str(ROOT / "docs" / "img"), help="folder of the figures "
                                                                      "(default docs/img)")
    ap.add_argument("--readme", default=None, help="the one page to update (default: README.md "
                                                   "and docs/*.md, wherever each block is)")
    ap.add_argument("--write", action="store_true", help="replace the pages' regen blocks")
    ap.add_argument("--workers", type=int, default=None, help="processes of the studies")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a = ap.parse_args(argv)
    only = [p.strip() for p in a.only.split(",") if p.strip()]
    bad = [p for p in only if p not in PARTS]
    if bad:
        ap.error(f"unknown part(s) {bad}; choose from {', '.join(PARTS)}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("MPLBACKEND", "Agg")
    ctx = Context(Path(a.out), Path(a.img), a.workers, not a.quiet and sys.stderr.isatty())
    ctx.out.mkdir(parents=True, exist_ok=True)
    files = [Path(a.readme)] if a.readme else doc_files()
    texts = {f: f.read_text() for f in files} if a.write else {}
    where = {part: f for part, (f, _) in all_blocks(files).items()} if a.write else {}
    for part in only:
        t0 = time.perf_counter()
        print(f"regen: {part} ...", file=sys.stderr, flush=True)
        md = PARTS[part](ctx)
        (ctx.out / f"{part}.md").write_text(md)
        print(f"regen: {part} done in {time.perf_counter() - t0:.1f} s -> {ctx.out / part}.md",
              file=sys.stderr, flush=True)
        if a.write and part not in FIGURE_PARTS:
            if part in where:
                texts[where[part]] = replace_block(texts[where[part]], part, md)
            else:
                print(f"regen: no page has a <!-- regen:{part} --> block; left as is",
                      file=sys.stderr)
    for f, text in texts.items():
        if text != f.read_text():
            f.write_text(text)
            print(f"regen: updated {f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
