"""Performance figures of issue 5, each a ratio measured in this run on this machine.

    python -m benchmarks.run [--json] [--quick] [--reps N | --repeat N]
        [--only arm,reduced,sweep,basin,arm_sweep,video,memory,arm_run,arm_table1,arm_basin]
        [--basin-size N] [--arm-ke LIST] [--arm-basin-size N]

Every figure is the median of ``--reps`` (default 5, >= 5 unless --quick) repetitions with min
and max; the two sides of each ratio are measured alternately in the same process (memory: in
child processes). See benchmarks/README.md for the definitions and the results table.

1. ``arm_step_ratio``: wall time per physics step of the full sampled loop
   (``run.run_sampled``: sensor, controller.settle/output, trace, ``ArmPlant.step`` with the OSC,
   force prediction and checks, ``mj_step2``/``mj_step1``; controller and sensing amortised
   over the 4 physics steps of a control period) over the floor at the same state: ``mj_step2``
   + ``mj_step1`` + exactly the Pinocchio calls the loop makes, once per physics step.
2. ``reduced_speedup``: ``scipy.integrate.solve_ivp`` (DOP853, terminal events; the loosest
   rtol in 1e-6..1e-13 whose switch times and final state are within 1e-8 of the exact
   solution) over ``events.simulate_exact``; the smaller of the nominal and ke = 500 cases.
3. ``sweep_scaling``: Table I sweep (``sweep.sweep``, reduced plant) with 1 worker over 2;
   ``machine_scaling``: the same ratio for two pure-Python CPU loops (each as long as half the
   1-worker sweep) run one after the other vs in 2 processes at once: what the machine gives;
   ``ideal_split_scaling``: the sweep's 24 cases run in this process vs as two fixed halves in
   two already-started processes (no pool start, journal or pickling): the sweep's ceiling.
3d. ``basin_scaling``: a ``--basin-size`` squared (default 100 x 100) no-bounce map of the
   nominal scenario, 3 laws, reduced plant (``basin.basin``, fresh journal, no figures) with 1
   worker over 2 (fork pool), and over a Dask cluster of 2 worker processes started as
   separate processes (``dask scheduler`` + 2 x ``dask worker ADDRESS --nworkers 1
   --nthreads 1``, started for its own timing in each repetition and torn down after it:
   idle, its 3 processes take ~5 % of a core from the other timings); rows (basin.csv
   rows) per second; the machine's ceiling (two CPU loops, each as long as half the 1-worker
   map and at most 5 s, serial vs in 2 processes) in the same repetitions.
3e. ``arm_sweep_scaling``: the same three for Table I on the arm (``--arm-ke``, default
   5,10,25,50; ``arm_nominal``, tol 0.01 mm), rows = stiffnesses.
4. ``video_fps_ratio``: ``benchmarks.video_fps.export_fps``: export frames/s over a bare Renderer loop.
5. ``arm_peak_rss_mb``: peak RSS of ``hyforce run`` on the arm for 240 s simulated (child
   process, ``os.wait4``), with a 60 s run for flatness (both draw the figures' 50 000 rows:
   a run shorter than 50 s draws fewer, a step of the figure, not of the duration).
6. The compiled closed loop (issue 24): ``arm_run_ratio``, the whole ``run()`` of arm_nominal
   over the compiled floor of its physics steps; ``arm_table1_speedup`` and
   ``arm_basin_speedup``, Table I on the arm and a 6 x 6 x 3 arm basin map on the path before
   (``HYFORCE_CLOSED_LOOP=python``, ``HYFORCE_REUSE_WORLDS=0``) over today's, alternately.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen, as hyforce_mj does: before mujoco

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "scenarios" / "arm_nominal.toml"
REDUCED = ROOT / "scenarios" / "paper_nominal.toml"
_LWA = pin.LOCAL_WORLD_ALIGNED


def stats(xs: list[float]) -> dict[str, float]:
    """Median, min, max (and n) of a list of measurements."""
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "n": len(xs)}


def _ns() -> int:
    return time.perf_counter_ns()


# ------------------------------------------------------------------------------ 1. arm step
class ArmBench:
    """The nominal Panda in contact (force mode, t = 3 s), restorable to that exact state."""

    def __init__(self, settle_s: float = 3.0) -> None:
        from hyforce_mj.loop.run import make_plant, run_sampled
        from hyforce_mj.scenario import load
        from hyforce_mj.sim.sensing import Sensor

        self.sc = sc = load(ARM)
        self.plant, self.period = make_plant(sc)
        self.ctrl = sc.build_controller()  # shaped inertia: plant.mass is the scenario's
        self.sensor = Sensor(sc.noise)
        self.run_sampled = run_sampled
        sol = run_sampled(self.plant, self.ctrl, self.sensor, sc.initial.q, settle_s, self.period)
        self.q = int(sol.data[-1, 6])
        w = self.plant.world
        self.m, self.d = w.mj_model, w.mj_data
        self.snap = self.plant.snapshot()
        self.u = self.plant.command
        self.substeps = sc.arm.substeps
        self.contact = self.plant.in_contact
        self.native = self.plant.inner_loop == "native"

    def restore(self) -> None:
        self.plant.restore(self.snap)

    def floor(self, n: int) -> float:
        """ns per physics step: mj_step2 + mj_step1 + the loop's Pinocchio calls, once each."""
        self.restore()
        m, d, w = self.m, self.d, self.plant.world
        pm, pd, fid = w.pin_model, w.pin_data, w.tip_frame
        qpos, qvel, zero, y = d.qpos, d.qvel, np.zeros(w.nv), np.full(w.nv, 1e-3)
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        fk, jj, gj, ga = pin.forwardKinematics, pin.computeJointJacobians, pin.getFrameJacobian, \
            pin.getFrameClassicalAcceleration
        up, mi, rnea = pin.updateFramePlacement, pin.computeMinverse, pin.rnea
        t0 = _ns()
        for _ in range(n):
            step2(m, d)
            step1(m, d)
            fk(pm, pd, qpos, qvel, zero)
            jj(pm, pd)
            gj(pm, pd, fid, _LWA)
            _ = ga(pm, pd, fid, _LWA).vector
            up(pm, pd, fid)
            mi(pm, pd, qpos)
            rnea(pm, pd, qpos, qvel, y)
        return (_ns() - t0) / n

    def compiled_floor(self, n: int) -> float:
        """ns per physics step of the same floor run in C++ (no Python call per step)."""
        from hyforce_mj.arm.native import NativeStep, _testing

        self.restore()
        assert isinstance(self.plant.loop, NativeStep)
        run_floor = _testing.floor(self.plant.loop)  # the benchmark hook (HY_TEST_API)
        t0 = _ns()
        run_floor(n)
        return (_ns() - t0) / n

    def loop(self, n: int, python: bool = False) -> float:
        """ns per physics step of the full sampled loop over n physics steps (``python``: the
        reference Python inner loop instead of the compiled step, if the plant has one)."""
        if python:
            self.plant.set_inner_loop("python")
        self.restore()
        k = n // self.substeps
        try:
            t0 = _ns()
            sol = self.run_sampled(self.plant, self.ctrl, self.sensor, self.q, k * self.period,
                                   self.period)
            el = _ns() - t0
        finally:
            if python and self.native:
                self.plant.set_inner_loop("native")
        if sol.termination != "time":
            raise RuntimeError(f"arm benchmark run ended early: {sol.message}")
        return el / (k * self.substeps)

    def profile(self, n: int) -> dict[str, float]:
        """µs per physics step of the loop's parts at this state (each timed alone)."""
        self.restore()
        m, d, w, o = self.m, self.d, self.plant.world, self.plant.osc
        pm, pd, fid = w.pin_model, w.pin_data, w.tip_frame
        q, v, zero, y = o.q, o.v, np.zeros(w.nv), o.y

        def t(f: Callable[[], Any]) -> float:
            for _ in range(50):
                f()
            t0 = _ns()
            for _ in range(n):
                f()
            return (_ns() - t0) / n / 1e3

        def mj_pair() -> None:
            mujoco.mj_step2(m, d)
            mujoco.mj_step1(m, d)

        out = {
            "mj_step2+mj_step1": t(mj_pair),
        }
        self.restore()
        out.update({
            "pin.forwardKinematics(q,v,0)": t(lambda: pin.forwardKinematics(pm, pd, q, v, zero)),
            "pin.computeJointJacobians": t(lambda: pin.computeJointJacobians(pm, pd)),
            "pin.getFrameJacobian": t(lambda: pin.getFrameJacobian(pm, pd, fid, _LWA)),
            "pin.getFrameClassicalAcceleration": t(
                lambda: pin.getFrameClassicalAcceleration(pm, pd, fid, _LWA).vector),
            "pin.updateFramePlacement": t(lambda: pin.updateFramePlacement(pm, pd, fid)),
            "pin.computeMinverse": t(lambda: pin.computeMinverse(pm, pd, q)),
            "pin.rnea(q,v,y)": t(lambda: pin.rnea(pm, pd, q, v, y)),
        })
        pin_total = sum(val for key, val in out.items() if key.startswith("pin."))
        prep = t(o.prepare)
        comp = t(o.compute)
        out["OSC.prepare (all)"] = prep
        out["OSC.compute (all)"] = comp
        out["glue: OSC.prepare minus its Pinocchio calls"] = prep - (pin_total - out["pin.rnea(q,v,y)"])
        out["glue: OSC.compute minus rnea"] = comp - out["pin.rnea(q,v,y)"]
        nat = self.plant.loop if self.native else None
        if nat is not None:
            self.restore()
            u, sub = self.u, self.substeps
            out["native: hy_step per physics step (one call per control period)"] = \
                t(lambda: nat.step(u, sub)) / sub
        self.restore()
        return out


def bench_arm(reps: int, n: int) -> dict[str, Any]:
    b = ArmBench()
    b.floor(400)
    b.loop(400)  # warm-up
    native = b.native
    ratios, floors, loops, py_loops, py_ratios, cfloors, cratios = [], [], [], [], [], [], []
    for _ in range(reps):
        f = b.floor(n)
        lp = b.loop(n)
        floors.append(f / 1e3)
        loops.append(lp / 1e3)
        ratios.append(lp / f)
        if native:  # the reference Python inner loop, same state, same floor; the C++ floor
            pl = b.loop(n, python=True)
            py_loops.append(pl / 1e3)
            py_ratios.append(pl / f)
            cf = b.compiled_floor(n)
            cfloors.append(cf / 1e3)
            cratios.append(lp / cf)
    prof = b.profile(max(200, n // 4))
    loop_med = statistics.median(loops)
    py_med = statistics.median(py_loops) if native else loop_med
    prof["glue: rest of ArmPlant.step + run_sampled, python loop (per physics step)"] = py_med - (
        prof["mj_step2+mj_step1"] + prof["OSC.prepare (all)"] + prof["OSC.compute (all)"])
    key = "native: hy_step per physics step (one call per control period)"
    if key in prof:
        prof["rest of run_sampled + ArmPlant.step, native loop (per physics step)"] = \
            loop_med - prof[key]
    out = {"arm_step_ratio": stats(ratios), "loop_us_per_physics_step": stats(loops),
           "floor_us_per_physics_step": stats(floors),
           "loop_us_per_control_period": stats([x * b.substeps for x in loops]),
           "floor_us_per_control_period": stats([x * b.substeps for x in floors]),
           "inner_loop": b.plant.inner_loop, "closed_loop": b.plant.closed_loop,
           "physics_steps_per_rep": n, "in_contact": b.contact, "profile_us": prof,
           "target": "<= 1.5"}
    if native:
        out["compiled_floor_ratio"] = stats(cratios)
        out["compiled_floor_us_per_physics_step"] = stats(cfloors)
        out["python_loop_ratio"] = stats(py_ratios)
        out["python_loop_us_per_physics_step"] = stats(py_loops)
    return out


# ------------------------------------------------------------------------- 2. reduced model
def _reduced_case(ke: float | None) -> Any:
    from hyforce_mj.scenario import from_dict

    raw = tomllib.loads(REDUCED.read_text())
    if ke is not None:
        raw["environment"]["ke"] = ke
        raw["controller"].pop("gamma1", None)  # the paper's 0.61 N is outside ke=500's range
    return from_dict(raw, "stiff" if ke else "nominal")


def bench_reduced(reps: int) -> dict[str, Any]:
    from benchmarks.ivp import simulate_ivp
    from hyforce_mj.reduced.events import simulate_exact

    out: dict[str, Any] = {}
    worst: list[float] = []
    for name, ke in (("nominal", None), ("stiff_ke500", 500.0)):
        sc = _reduced_case(ke)
        c = sc.build_controller()
        args = (c, sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2, sc.initial.q,
                sc.run.duration, sc.run.output_dt)

        def exact() -> Any:
            return simulate_exact(*args)  # noqa: B023

        ref = exact().metrics()
        rtol, err = None, math.inf
        for r in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13):
            iv = simulate_ivp(*args, rtol=r, atol=r * 1e-2)
            if len(iv.switch_times) != len(ref.switch_times):
                continue
            e = max([abs(a - b) for a, b in zip(iv.switch_times, ref.switch_times, strict=True)]
                    + [abs(iv.x1 - ref.final_position), abs(iv.x2 - ref.final_velocity)])
            if e <= 1e-8:
                rtol, err = r, e
                break
        if rtol is None:
            out[name] = {"error": "solve_ivp did not reach 1e-8"}
            continue
        te, ti = [], []
        for _ in range(reps):
            t0 = _ns()
            exact()
            te.append((_ns() - t0) / 1e6)
            t0 = _ns()
            simulate_ivp(*args, rtol=rtol, atol=rtol * 1e-2)
            ti.append((_ns() - t0) / 1e6)
        sp = [b / a for a, b in zip(te, ti, strict=True)]
        worst.append(statistics.median(sp))
        out[name] = {"speedup": stats(sp), "exact_ms": stats(te), "ivp_ms": stats(ti),
                     "ivp_rtol": rtol, "ivp_atol": rtol * 1e-2, "max_error": err,
                     "switches": len(ref.switch_times), "ke": sc.env.ke,
                     "duration_s": sc.run.duration}
    if worst:
        key = min((k for k in out if "speedup" in out[k]), key=lambda k: out[k]["speedup"]["median"])
        out["reduced_speedup"] = out[key]["speedup"] | {"case": key}
    out["target"] = ">= 20"
    return out


# ---------------------------------------------------------------------------------- 3. sweep
def bench_sweep(reps: int, quick: bool) -> dict[str, Any]:
    try:
        sw = importlib.import_module("hyforce_mj.studies.sweep")
        swc = importlib.import_module("hyforce_mj.studies.sweep_case")
        sweep, params_cls = sw.sweep, swc.SweepParams
        kes = tuple(float(k) for k in sorted(sw.PAPER))
    except (ImportError, AttributeError) as e:
        return {"available": False, "reason": f"hyforce_mj.studies.sweep not available ({e})"}
    from hyforce_mj.scenario import load

    sc = load(REDUCED)
    if quick:
        kes = kes[:4]
    params = params_cls(ke=kes)
    t1, t2, hw, split = [], [], [], []
    spins = _spin_iterations(0.5 * _sweep_seconds(sweep, sc, params))
    cases = [swc.Case(sc.raw, ke, law, params) for ke in sorted(kes) for law in params.laws]
    halves = [cases[0::2], cases[1::2]]
    from multiprocessing import get_context

    with get_context("fork").Pool(2) as pool:
        pool.map(_spin, [1000, 1000])  # started and warm
        pool.map(_cases, halves, chunksize=1)
        for _ in range(reps):
            for w, acc in ((1, t1), (2, t2)):
                acc.append(_sweep_seconds(sweep, sc, params, w))
            hw.append(_ceiling(pool, spins))
            t0 = _ns()
            _cases(cases)
            serial = _ns() - t0
            t0 = _ns()
            pool.map(_cases, halves, chunksize=1)
            split.append(serial / (_ns() - t0))
    rows, cases = len(kes), len(kes) * len(params.laws)
    return {"available": True, "sweep_scaling": stats([a / b for a, b in zip(t1, t2, strict=True)]),
            "seconds_1_worker": stats(t1), "seconds_2_workers": stats(t2),
            "rows_per_s_1_worker": stats([rows / t for t in t1]),
            "rows_per_s_2_workers": stats([rows / t for t in t2]),
            "machine_scaling": stats(hw), "ideal_split_scaling": stats(split),
            "rows": rows, "cases": cases, "target": ">= 1.8"}


def _sweep_seconds(sweep: Callable[..., Any], sc: Any, params: Any, workers: int = 1) -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = _ns()
        sweep(sc, params, d, workers=workers, progress=False)
        return (_ns() - t0) / 1e9


def _cases(cases: list[Any]) -> int:
    """The sweep's cases computed here, without journal, pool or pickling."""
    from hyforce_mj.studies.sweep_case import boundary

    for c in cases:
        boundary(c)
    return len(cases)


def _spin(n: int) -> int:
    """Pure-Python CPU work (no memory traffic): the machine's own 2-process scaling."""
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def _ceiling(pool: Any, spins: int) -> float:
    """The machine's own 2-process scaling: two ``_spin(spins)`` one after the other, against
    the same two in the 2 processes of ``pool`` (the ratio; 2 = perfect)."""
    t0 = _ns()
    _spin(spins)
    _spin(spins)
    serial = _ns() - t0
    t0 = _ns()
    pool.map(_spin, [spins, spins], chunksize=1)
    return serial / (_ns() - t0)


def _spin_iterations(seconds: float) -> int:
    t0 = _ns()
    _spin(200_000)
    return max(10_000, int(200_000 * seconds / ((_ns() - t0) / 1e9)))


# ------------------------------------------------------------------ 3d/3e. scaling on real work
def _scaling(work: Callable[..., float], rows: int, reps: int, dask: bool,
             warm: Callable[[], None]) -> dict[str, Any]:
    """``work(workers=, scheduler=)`` -> seconds, timed with 1 worker, 2 workers and (``dask``)
    a 2-process Dask cluster of separate processes, alternately per repetition, with the
    machine's 2-process ceiling at half the 1-worker time measured in each repetition.
    ``warm()`` runs once in each Dask worker before its timing (imports and a first short
    run, as this process and its forks have had)."""
    from multiprocessing import get_context

    from benchmarks.cluster import Cluster

    t1, t2, td, hw, pids = [], [], [], [], []
    with get_context("fork").Pool(2) as pool:
        pool.map(_spin, [1000, 1000])
        for _ in range(reps):
            t1.append(work(workers=1))
            t2.append(work(workers=2))
            if dask:  # alive only for its own timing: idle, its 3 processes take ~5 % of a core
                cluster = Cluster(2)
                with cluster as address:
                    from distributed import Client

                    with Client(address) as c:  # warm-up: imports and a first short run
                        c.run(warm)
                    td.append(work(scheduler=address))
                pids += cluster.pids
            spins = _spin_iterations(min(0.5 * t1[-1], CEILING_S))
            hw.append(_ceiling(pool, spins))
    out = {"available": True, "scaling": stats([a / b for a, b in zip(t1, t2, strict=True)]),
           "seconds_1_worker": stats(t1), "seconds_2_workers": stats(t2),
           "rows_per_s_1_worker": stats([rows / t for t in t1]),
           "rows_per_s_2_workers": stats([rows / t for t in t2]),
           "machine_scaling": stats(hw), "rows": rows, "target": ">= 1.85"}
    if dask:
        out["dask_pids"] = pids  # all ended by now (the smoke test checks)
    if td:
        out |= {"dask_scaling": stats([a / b for a, b in zip(t1, td, strict=True)]),
                "seconds_dask_2_processes": stats(td),
                "rows_per_s_dask_2_processes": stats([rows / t for t in td])}
    return out


CEILING_S = 5.0  #: longest of each of the two CPU loops of the machine's ceiling [s]


def _warm_basin() -> None:
    """A Dask worker's imports and a first 2 x 2 map (before the timed runs)."""
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.basin import basin
    from hyforce_mj.studies.basin_start import BasinParams

    basin(load(REDUCED), BasinParams(x1=(-40.0, 0.0, 2), x2=(0.0, 100.0, 2)), workers=1,
          figures=False)


def _warm_arm() -> None:
    """A Dask worker's imports and a first 50 ms arm run (model load and compile)."""
    from hyforce_mj.loop.run import run
    from hyforce_mj.scenario import load

    run(load(ARM).with_values(run={"duration": 0.05}))


def _dask_available() -> bool:
    try:
        importlib.import_module("distributed")
    except ImportError:
        return False
    return True


def bench_basin(reps: int, size: int) -> dict[str, Any]:
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.basin import basin
    from hyforce_mj.studies.basin_start import BLOCK as BASIN_BLOCK
    from hyforce_mj.studies.basin_start import BasinParams

    sc = load(REDUCED)
    params = BasinParams(x1=(-40.0, 0.0, size), x2=(0.0, 100.0, size))

    def work(workers: int = 1, scheduler: str | None = None) -> float:
        with tempfile.TemporaryDirectory() as d:
            t0 = _ns()
            basin(sc, params, d, workers=workers, scheduler=scheduler, figures=False)
            return (_ns() - t0) / 1e9

    out = _scaling(work, size * size * len(params.laws), reps, _dask_available(),
                   _warm_basin)
    return out | {"grid": [size, size], "laws": list(params.laws),
                  "tasks": -(-size * size // BASIN_BLOCK) * len(params.laws)}


def bench_arm_sweep(reps: int, kes: tuple[float, ...]) -> dict[str, Any]:
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.sweep import sweep
    from hyforce_mj.studies.sweep_case import SweepParams

    sc = load(ARM)
    params = SweepParams(ke=kes, tol=0.01)

    def work(workers: int = 1, scheduler: str | None = None) -> float:
        with tempfile.TemporaryDirectory() as d:
            t0 = _ns()
            sweep(sc, params, d, workers=workers, scheduler=scheduler)
            return (_ns() - t0) / 1e9

    from hyforce_mj.arm import native

    if native.mode() != "0":
        try:
            native.build()  # a first-use compile must not land in the timings
        except native.NativeUnavailable:
            pass
    out = _scaling(work, len(kes), reps, _dask_available(), _warm_arm)
    return out | {"ke": list(kes), "cases": len(kes) * len(params.laws)}


# ----------------------------------------------------------- 6. the compiled closed loop
#: the code path before issue 24: the Python sampled loop, a new world per case
OLD_PATH = {"HYFORCE_CLOSED_LOOP": "python", "HYFORCE_REUSE_WORLDS": "0"}


class _Env:
    """Set environment variables for a block (restored after)."""

    def __init__(self, values: dict[str, str] | None) -> None:
        self.values, self.saved = values or {}, {}

    def __enter__(self) -> None:
        self.saved = {k: os.environ.get(k) for k in self.values}
        os.environ.update(self.values)

    def __exit__(self, *exc: object) -> None:
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _free_floor() -> Callable[[int], float]:
    """ns per physics step of the compiled floor at the nominal start (free flight, 1 mm
    above the plate), the arm held by ``qfrc_applied = qfrc_bias`` (gravity at rest), restored
    before each call."""
    from hyforce_mj.arm.native import NativeStep, _testing
    from hyforce_mj.loop.run import make_plant
    from hyforce_mj.scenario import load

    plant, _ = make_plant(load(ARM))
    assert isinstance(plant.loop, NativeStep)
    w = plant.world
    w.mj_data.qfrc_applied[:] = w.mj_data.qfrc_bias
    snap = plant.snapshot()
    floor = _testing.floor(plant.loop)

    def timed(n: int) -> float:
        plant.restore(snap)
        w.mj_data.qfrc_applied[:] = w.mj_data.qfrc_bias
        t0 = _ns()
        floor(n)
        return (_ns() - t0) / n

    timed(200)
    return timed


def bench_arm_run(reps: int) -> dict[str, Any]:
    """6a. The whole ``run()`` of ``arm_nominal`` (5 s, 20 000 physics steps: plant build,
    design, the compiled closed loop, the result) over the compiled floor of its physics
    steps: each step at the floor's cost in its own phase (free flight: at the start state;
    in contact: at t = 3 s, ArmBench), weighted by the run's control periods in and out of
    contact. Beside it the same run on the Python closed loop (the path before issue 24)."""
    from hyforce_mj.loop.run import LoopOptions, run
    from hyforce_mj.scenario import load
    from hyforce_mj.sim.reuse import shared_worlds

    sc = load(ARM)
    b = ArmBench()
    free = _free_floor()
    run(sc)  # warm-up: the library, the first build
    ratios, warm_ratios, walls, warm_walls, floors, py_walls, speedups = [], [], [], [], [], [], []
    paths = set()
    for _ in range(reps):
        fc = b.compiled_floor(4000)
        ff = free(4000)
        t0 = _ns()
        r = run(sc)
        wall = _ns() - t0
        with shared_worlds():  # a study's case: the worker's world reused
            run(sc.replace(initial={"x1": -1.5}))
            t0 = _ns()
            run(sc)
            warm = _ns() - t0
        t0 = _ns()
        run(sc, loop=LoopOptions(closed_loop="python"))
        py = _ns() - t0
        assert r.arm is not None
        paths.add(r.arm.closed_loop)
        x1 = r.x1
        contact = float(np.mean(x1 >= 0.0))  # rows in contact (one per period, and the jumps')
        steps = r.arm.physics_steps
        floor = steps * (contact * fc + (1.0 - contact) * ff)
        ratios.append(wall / floor)
        warm_ratios.append(warm / floor)
        walls.append(wall / 1e9)
        warm_walls.append(warm / 1e9)
        floors.append(floor / 1e9)
        py_walls.append(py / 1e9)
        speedups.append(py / wall)
    return {"arm_run_ratio": stats(ratios), "warm_run_ratio": stats(warm_ratios),
            "run_s": stats(walls), "warm_run_s": stats(warm_walls), "floor_s": stats(floors),
            "python_loop_run_s": stats(py_walls), "python_loop_over_run": stats(speedups),
            "closed_loop": sorted(paths), "physics_steps": 20000, "target": "<= 1.1"}


def _old_vs_new(work: Callable[[], Any], reps: int) -> dict[str, Any]:
    """``work()`` on today's path (compiled closed loop, reused worlds) and on the path
    before (OLD_PATH), alternately (today's first), after a warm-up (the library loaded, a
    first arm run); seconds and old/new."""
    _warm_arm()
    new, old = [], []
    for _ in range(reps):
        for env, out in ((None, new), (OLD_PATH, old)):
            with _Env(env):
                t0 = _ns()
                work()
                out.append((_ns() - t0) / 1e9)
    return {"speedup": stats([o / n for o, n in zip(old, new, strict=True)]),
            "new_s": stats(new), "old_s": stats(old), "target": ">= 1.3"}


def bench_arm_table1(reps: int, kes: tuple[float, ...]) -> dict[str, Any]:
    """6b. Table I on the arm (``sweep``, arm_nominal, ``--ke``, tol 0.01 mm, 1 worker, fresh
    journal) on today's path over the path before (OLD_PATH)."""
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.sweep import sweep
    from hyforce_mj.studies.sweep_case import SweepParams

    sc = load(ARM)
    params = SweepParams(ke=kes, tol=0.01)
    tables: list[str] = []

    def work() -> None:
        with tempfile.TemporaryDirectory() as d:
            tables.append(sweep(sc, params, d, workers=1).table.to_csv())

    out = _old_vs_new(work, reps)
    return out | {"ke": list(kes), "cases": len(kes) * len(params.laws),
                  "same_table": len(set(tables)) == 1}


def bench_arm_basin(reps: int, size: int) -> dict[str, Any]:
    """6c. A ``size`` x ``size`` x 3 laws no-bounce map on the arm (arm_nominal, x1_0 in
    [-5, 0] mm, x2_0 in [0, 50] mm/s, early stop, 1 worker, fresh journal, no figures; with
    the reduced map of the same grid that an arm map makes) on today's path over the path
    before (OLD_PATH)."""
    from hyforce_mj.scenario import load
    from hyforce_mj.studies.basin import basin
    from hyforce_mj.studies.basin_start import BasinParams

    sc = load(ARM)
    params = BasinParams(x1=(-5.0, 0.0, size), x2=(0.0, 50.0, size))
    tables: list[str] = []

    def work() -> None:
        with tempfile.TemporaryDirectory() as d:
            tables.append(basin(sc, params, d, workers=1, figures=False).table.to_csv())

    out = _old_vs_new(work, reps)
    return out | {"grid": [size, size], "laws": list(params.laws),
                  "same_table": len(set(tables)) == 1}


# ---------------------------------------------------------------------------------- 4. video
def bench_video(reps: int, quick: bool) -> dict[str, Any]:
    try:
        from benchmarks.video_fps import export_fps
        from hyforce_mj.viz.video import VideoOptions as opts_cls
    except (ImportError, AttributeError) as e:
        return {"available": False, "reason": f"hyforce_mj.viz.video not available ({e})"}
    opts = opts_cls(duration=1.0 if quick else 2.0)
    ratios, exp, bare = [], [], []
    try:
        for _ in range(reps):
            with tempfile.TemporaryDirectory() as d:
                r = export_fps(ARM, Path(d) / "bench.mp4", opts)
            ratios.append(r["ratio"])
            exp.append(r["export_fps"])
            bare.append(r["bare_fps"])
    except Exception as e:  # no GL context, encoder missing, ...
        return {"available": False, "reason": f"video export failed: {type(e).__name__}: {e}"}
    return {"available": True, "video_fps_ratio": stats(ratios), "export_fps": stats(exp),
            "bare_fps": stats(bare), "size": [opts.width, opts.height], "preset": opts.preset,
            "scene": "arm_nominal", "target": ">= 0.8"}


# --------------------------------------------------------------------------------- 5. memory
def _child_rss(duration: float) -> tuple[float, float]:
    """(peak RSS [MB], wall [s]) of ``hyforce run`` on the arm for ``duration`` s simulated."""
    d = tempfile.mkdtemp(prefix="hyforce-bench-")
    text = ARM.read_text().replace("duration = 5.0", f"duration = {duration!r}")
    scen = Path(d) / "arm_bench.toml"
    scen.write_text(text)
    code = ("import sys; from hyforce_mj.cli import main; "
            f"sys.exit(main(['run', {str(scen)!r}, '--out', {str(Path(d) / 'out')!r}, '--json']))")
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, cwd=ROOT)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode() if p.stderr else ""
    if p.returncode != 0:
        raise RuntimeError(f"arm run of {duration} s failed: {err[-500:]}")
    subprocess.run(["rm", "-rf", d], check=False)
    return ru.ru_maxrss / 1024.0, wall


def bench_memory(reps: int, quick: bool) -> dict[str, Any]:
    # both beyond output._decimated's 50 000 rows drawn at most: a shorter run draws fewer
    # points, whose figure memory is a step of the data's shape, not of the duration
    long_s, short_s = (120.0, 60.0) if quick else (240.0, 60.0)
    from hyforce_mj.arm import native

    if native.mode() != "0":
        try:
            native.build()  # a first-use compile must not land in the children's RSS
        except native.NativeUnavailable:
            pass
    longs, shorts, walls = [], [], []
    for _ in range(reps):
        a, w = _child_rss(long_s)
        b, _ = _child_rss(short_s)
        longs.append(a)
        shorts.append(b)
        walls.append(w)
    return {"arm_peak_rss_mb": stats(longs), f"peak_rss_mb_{short_s:g}s": stats(shorts),
            "growth_mb": stats([a - b for a, b in zip(longs, shorts, strict=True)]),
            "long_s": long_s, "short_s": short_s, "wall_s_long": stats(walls),
            "target": "flat in the duration"}


# ------------------------------------------------------------------------------------ main
FIGURES = ("arm", "reduced", "sweep", "basin", "arm_sweep", "video", "memory", "arm_run",
           "arm_table1", "arm_basin")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quick", action="store_true", help="3 repetitions, shorter runs (a smoke test)")
    ap.add_argument("--reps", "--repeat", type=int, default=None,
                    help="repetitions per figure (default 5)")
    ap.add_argument("--basin-size", type=int, default=100,
                    help="basin map: cells per axis (default 100: 100 x 100 x 3 laws)")
    ap.add_argument("--arm-ke", default="5,10,25,50",
                    help="arm Table I: stiffnesses [N/mm] (default 5,10,25,50)")
    ap.add_argument("--arm-basin-size", type=int, default=6,
                    help="arm basin map (6c): cells per axis (default 6: 6 x 6 x 3 laws)")
    ap.add_argument("--only", default=",".join(FIGURES), help="comma list of " + ",".join(FIGURES))
    a = ap.parse_args(argv)
    reps = a.reps or (3 if a.quick else 5)
    only = [f.strip() for f in a.only.split(",") if f.strip()]
    bad = [f for f in only if f not in FIGURES]
    if bad:
        ap.error(f"unknown figure(s) {bad}; choose from {FIGURES}")
    res: dict[str, Any] = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                                       "mujoco": mujoco.__version__, "pinocchio": pin.__version__},
                           "reps": reps, "quick": a.quick}
    log = (lambda s: print(s, file=sys.stderr, flush=True)) if a.json else print
    if "memory" in only:  # first: a child's ru_maxrss counts this process's forked image
        log("memory ...")
        res["memory"] = bench_memory(reps, a.quick)
    if "arm" in only:
        log("arm step ...")
        res["arm"] = bench_arm(reps, 800 if a.quick else 4000)
    if "reduced" in only:
        log("reduced model ...")
        res["reduced"] = bench_reduced(reps)
    if "sweep" in only:
        log("sweep ...")
        res["sweep"] = bench_sweep(reps, a.quick)
    if "basin" in only:
        log("basin map scaling ...")
        res["basin"] = bench_basin(reps, a.basin_size)
    if "arm_sweep" in only:
        log("arm Table I scaling ...")
        res["arm_sweep"] = bench_arm_sweep(reps, tuple(float(k) for k in a.arm_ke.split(",")))
    if "arm_run" in only:
        log("arm run() / compiled floor ...")
        res["arm_run"] = bench_arm_run(reps)
    if "arm_table1" in only:
        log("arm Table I, today / before ...")
        res["arm_table1"] = bench_arm_table1(reps, tuple(float(k) for k in a.arm_ke.split(",")))
    if "arm_basin" in only:
        log("arm basin map, today / before ...")
        res["arm_basin"] = bench_arm_basin(reps, a.arm_basin_size)
    if "video" in only:
        log("video ...")
        res["video"] = bench_video(reps, a.quick)
    headline = {
        "arm_step_ratio": res.get("arm", {}).get("arm_step_ratio", {}).get("median"),
        "reduced_speedup": res.get("reduced", {}).get("reduced_speedup", {}).get("median"),
        "sweep_scaling": res.get("sweep", {}).get("sweep_scaling", {}).get("median"),
        "basin_scaling": res.get("basin", {}).get("scaling", {}).get("median"),
        "arm_sweep_scaling": res.get("arm_sweep", {}).get("scaling", {}).get("median"),
        "video_fps_ratio": res.get("video", {}).get("video_fps_ratio", {}).get("median"),
        "arm_peak_rss_mb": res.get("memory", {}).get("arm_peak_rss_mb", {}).get("median"),
        "arm_run_ratio": res.get("arm_run", {}).get("arm_run_ratio", {}).get("median"),
        "arm_table1_speedup": res.get("arm_table1", {}).get("speedup", {}).get("median"),
        "arm_basin_speedup": res.get("arm_basin", {}).get("speedup", {}).get("median"),
    }
    out = headline | res
    if a.json:
        print(json.dumps(out, indent=1, default=float))
    else:
        print(table(out))
    return 0


def _fmt(s: dict[str, float] | None, digits: int = 3) -> str:
    if not s:
        return "n/a"
    return f"{s['median']:.{digits}g} [{s['min']:.{digits}g}, {s['max']:.{digits}g}]"


def table(r: dict[str, Any]) -> str:
    """Markdown results table: median [min, max] per figure, with the target."""
    lines = ["| figure | median [min, max] | target | detail |", "|---|---|---|---|"]
    if "arm" in r:
        a = r["arm"]
        lines.append(f"| 1. arm step / floor | {_fmt(a['arm_step_ratio'])} | <= 1.5 | loop "
                     f"{_fmt(a['loop_us_per_physics_step'])} µs vs floor "
                     f"{_fmt(a['floor_us_per_physics_step'])} µs per physics step "
                     f"({a['inner_loop']} inner loop) |")
        if "compiled_floor_ratio" in a:
            lines.append(f"| 1b. arm step / compiled floor | {_fmt(a['compiled_floor_ratio'])} | - | "
                         f"floor in C++: {_fmt(a['compiled_floor_us_per_physics_step'])} µs |")
            lines.append(f"| 1c. Python reference loop / floor | {_fmt(a['python_loop_ratio'])} | - |"
                         f" {_fmt(a['python_loop_us_per_physics_step'])} µs per physics step |")
    if "reduced" in r:
        rd = r["reduced"]
        for k in ("nominal", "stiff_ke500"):
            c = rd.get(k, {})
            if "speedup" in c:
                lines.append(f"| 2. reduced: solve_ivp / exact ({k}) | {_fmt(c['speedup'])} | >= 20 "
                             f"| exact {_fmt(c['exact_ms'])} ms, ivp {_fmt(c['ivp_ms'])} ms "
                             f"(rtol {c['ivp_rtol']:g}, err {c['max_error']:.1e}) |")
    if "sweep" in r:
        s = r["sweep"]
        if s.get("available"):
            lines.append(f"| 3. sweep 1 worker / 2 workers | {_fmt(s['sweep_scaling'])} | >= 1.8 | "
                         f"{_fmt(s['rows_per_s_2_workers'])} rows/s with 2 workers, "
                         f"{_fmt(s['rows_per_s_1_worker'])} with 1 ({s['rows']} rows) |")
            lines.append(f"| 3b. machine: 2 CPU loops serial / in 2 processes | "
                         f"{_fmt(s['machine_scaling'])} | - | the hardware's own 2-process "
                         f"scaling at the same duration |")
            lines.append(f"| 3c. the cases serial / two fixed halves in 2 warm processes | "
                         f"{_fmt(s['ideal_split_scaling'])} | - | the sweep's ceiling here: no "
                         f"pool start, journal or pickling |")
        else:
            lines.append(f"| 3. sweep | not available | >= 1.8 | {s['reason']} |")
    for key, name in (("basin", "basin map"), ("arm_sweep", "arm Table I")):
        if key not in r:
            continue
        b = r[key]
        what = (f"{b['grid'][0]}x{b['grid'][1]} x {len(b['laws'])} laws, reduced"
                if key == "basin" else f"ke {','.join(f'{k:g}' for k in b['ke'])}")
        n = "3d" if key == "basin" else "3e"
        lines.append(f"| {n}. {name} 1 worker / 2 workers | {_fmt(b['scaling'])} | >= 1.85 | "
                     f"{_fmt(b['rows_per_s_2_workers'])} rows/s with 2 workers, "
                     f"{_fmt(b['rows_per_s_1_worker'])} with 1 ({b['rows']} rows; {what}) |")
        if "dask_scaling" in b:
            lines.append(f"| {n}. {name} 1 worker / Dask 2 worker processes | "
                         f"{_fmt(b['dask_scaling'])} | >= 1.85 | "
                         f"{_fmt(b['rows_per_s_dask_2_processes'])} rows/s (dask scheduler + 2 "
                         f"dask worker processes) |")
        lines.append(f"| {n}. machine: 2 CPU loops serial / in 2 processes | "
                     f"{_fmt(b['machine_scaling'])} | - | two loops of half the 1-worker time "
                     f"({_fmt(b['seconds_1_worker'])} s), at most {CEILING_S:g} s each, same "
                     "repetitions |")
    if "video" in r:
        v = r["video"]
        if v.get("available"):
            lines.append(f"| 4. video export / bare render | {_fmt(v['video_fps_ratio'])} | >= 0.8 | "
                         f"export {_fmt(v['export_fps'])} fps, bare {_fmt(v['bare_fps'])} fps "
                         f"({v['size'][0]}x{v['size'][1]}) |")
        else:
            lines.append(f"| 4. video | not available | >= 0.8 | {v['reason']} |")
    if "arm_run" in r:
        a = r["arm_run"]
        lines.append(f"| 6a. arm run() / compiled floor | {_fmt(a['arm_run_ratio'])} | <= 1.1 | "
                     f"run() of arm_nominal {_fmt(a['run_s'])} s vs floor {_fmt(a['floor_s'])} s"
                     f" ({a['physics_steps']} physics steps, {'/'.join(a['closed_loop'])} "
                     f"closed loop); a study's case (world reused) "
                     f"{_fmt(a['warm_run_ratio'])}; the Python closed loop "
                     f"{_fmt(a['python_loop_run_s'])} s |")
    for key, name in (("arm_table1", "arm Table I"), ("arm_basin", "arm basin map")):
        if key not in r:
            continue
        b = r[key]
        what = (f"ke {','.join(f'{k:g}' for k in b['ke'])}, 3 laws" if key == "arm_table1"
                else f"{b['grid'][0]}x{b['grid'][1]} x {len(b['laws'])} laws")
        n = "6b" if key == "arm_table1" else "6c"
        lines.append(f"| {n}. {name}: before / today | {_fmt(b['speedup'])} | >= 1.3 | "
                     f"{_fmt(b['old_s'])} s before (Python closed loop, a world per case) vs "
                     f"{_fmt(b['new_s'])} s ({what}, 1 worker; same table: "
                     f"{'yes' if b['same_table'] else 'NO'}) |")
    if "memory" in r:
        m = r["memory"]
        short = m[f"peak_rss_mb_{m['short_s']:g}s"]
        lines.append(f"| 5. arm peak RSS {m['long_s']:g} s [MB] | {_fmt(m['arm_peak_rss_mb'], 4)} | flat | "
                     f"{m['short_s']:g} s run {_fmt(short, 4)} MB, "
                     f"growth {_fmt(m['growth_mb'])} MB |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
