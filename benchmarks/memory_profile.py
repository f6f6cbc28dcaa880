"""Peak RSS of one run against its simulated duration, phase by phase (issue 17).

    python -m benchmarks.memory_profile                       # arm + reduced, 60/300/600 s
    python -m benchmarks.memory_profile --plants arm --durations 60,300,600,1800 --json out.json
    python -m benchmarks.memory_profile --old-decimation      # the pre-fix figure decimation

Every (plant, duration) runs in a fresh child process that does what ``hyforce run`` does
(``run()`` then ``runfolder.write_run``) and marks the phases in-process: before each phase the
kernel's peak-RSS counter is reset to the current RSS (``/proc/self/clear_refs`` = 5), after it
``VmHWM`` is that phase's peak and ``VmRSS`` what it left behind. Phases:

* ``imports``: hyforce_mj, numpy, matplotlib, (arm) MuJoCo + Pinocchio + the compiled step;
* ``build`` (arm): ``run.make_plant``: MuJoCo model compile, Pinocchio model, the compiled
  step's state (a one-time transient to ~230 MB, 57 MB above what the built plant keeps, on
  MuJoCo 4.0.1 and 4.1.0: the whole peak of an arm run up to ~10 simulated minutes, which
  hides anything smaller that grows with the duration);
* ``simulation``: the rest of ``run()`` (the loop, the trace, metrics, summary), and with
  ``--no-trace-runs`` the same with a trace that keeps no rows (the difference is the trace's
  own share);
* ``write``: summary.json, trajectory.csv, jumps.csv (``write_run`` up to the figures);
* ``decimate``: ``output._decimated`` (the rows the figures draw, <= 50 000);
* ``figures``: ``runfolder.draw`` (phase.png, timeseries.png).

``heap_after_simulation_mb``: glibc malloc's bytes in use after the loop (``mallinfo2``), less
the trace's rows held in memory; a leak in the loop shows there byte for byte, whereas RSS
first refills the pages the model build freed but kept.

The parent samples the child's process tree every 20 ms with psutil; ``peak`` is that (the
whole run's peak); ``after_build`` is the largest phase peak after the plant is built (what
``tests/test_long_runs.py`` bounds the slope of). RSS does not depend on
the machine's load (time does). The slope [MB per simulated minute] is the least-squares fit
of peak against duration. This is a script, not a test (minutes of arm simulation).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"arm": "arm_nominal.toml", "reduced": "paper_nominal.toml"}
PHASES = ("imports", "build", "simulation", "write", "decimate", "figures")
AFTER_BUILD = ("simulation", "write", "decimate", "figures")


# ------------------------------------------------------------------------------------ child
def _status() -> tuple[float, float]:
    """(VmRSS, VmHWM) of this process [MB]."""
    vals = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS:", "VmHWM:")):
                k, v = line.split(":")
                vals[k] = int(v.split()[0]) / 1024.0
    return vals["VmRSS"], vals["VmHWM"]


def heap_in_use_mb() -> float | None:
    """Bytes handed out by glibc's malloc (all arenas, mmapped chunks included) [MB], or None
    without glibc's ``mallinfo2``. Unlike RSS, not hidden by freed pages that a leak refills."""
    import ctypes

    class MallInfo2(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks",
                                                    "hblkhd", "usmblks", "fsmblks", "uordblks",
                                                    "fordblks", "keepcost")]

    try:
        f = ctypes.CDLL(None).mallinfo2
    except (OSError, AttributeError):
        return None
    f.restype = MallInfo2
    m = f()
    return (m.uordblks + m.hblkhd) / 2**20


class _Phases:
    """Per phase: the peak RSS while it ran and the RSS it left [MB]."""

    def __init__(self) -> None:
        self.out: dict[str, dict[str, float]] = {}
        self._start()

    def _start(self) -> None:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # peak RSS := current RSS
        self.t0 = time.perf_counter()
        self.rss0 = _status()[0]

    def end(self, name: str) -> None:
        rss, hwm = _status()
        self.out[name] = {"start_mb": self.rss0, "peak_mb": hwm, "after_mb": rss,
                          "wall_s": time.perf_counter() - self.t0}
        self._start()


def _scenario(plant: str, duration: float, folder: Path) -> Path:
    import tomli_w

    doc = tomllib.loads((ROOT / "scenarios" / SOURCES[plant]).read_text())
    doc.setdefault("run", {})["duration"] = float(duration)
    p = folder / f"{plant}_{duration:g}.toml"
    p.write_text(tomli_w.dumps(doc))
    return p


def _old_decimated(trace: Any, max_rows: int = 50_000) -> Any:
    """The figure decimation before issue 17: ``b[::k]`` views keep every read-back block."""
    import numpy as np

    from hyforce_mj.sim.trajectory import COLUMNS

    k = max(1, -(-trace.n // max_rows))
    parts = [b[::k] for b in trace.blocks()] if k > 1 else list(trace.blocks())
    data = np.concatenate(parts) if parts else np.zeros((0, len(COLUMNS)))
    return data[np.all(np.isfinite(data), axis=1)]


def child(plant: str, duration: float, no_trace: bool, old_decimation: bool) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")  # as the hyforce command sets it (EGL: ~6.6 MB)
    ph = _Phases()
    import importlib

    import numpy as np  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401

    from hyforce_mj.io import output  # noqa: F401
    from hyforce_mj.scenario import load
    from hyforce_mj.viz import plots, runfolder  # noqa: F401

    if plant == "arm":
        import hyforce_mj.arm.plant  # noqa: F401
        from hyforce_mj.arm import native

        if native.mode() != "0":
            native.build()
    run_mod = importlib.import_module("hyforce_mj.loop.run")  # the module (the package's run is
    ph.end("imports")                                     # the function)

    tmp = Path(tempfile.mkdtemp(prefix="hyforce-mem-"))
    sc = load(_scenario(plant, duration, tmp))
    if no_trace:
        from hyforce_mj.reduced import events
        from hyforce_mj.sim.trajectory import Trace

        class NoRows(Trace):
            """Counts rows, keeps last and max_x1 (the metrics), stores none."""

            def _push(self, block: Any) -> None:
                if len(block):
                    self.n += len(block)
                    self.max_x1 = max(self.max_x1, float(block[:, 2].max()))
                    self.last = tuple(block[-1])

        run_mod.Trace = NoRows  # type: ignore[misc]
        events.Trace = NoRows  # type: ignore[misc]
    make_plant = run_mod.make_plant

    def marked_make_plant(*a: Any, **k: Any) -> Any:
        ph.end("setup")  # load, design
        out = make_plant(*a, **k)
        ph.end("build")
        return out

    run_mod.make_plant = marked_make_plant
    res = run_mod.run(sc)
    _ = res.summary.to_dict()
    tr = res.solution.trace
    ph.end("simulation")
    heap = heap_in_use_mb()  # after the loop, less the trace's rows not yet spilled (0..keep)
    info: dict[str, Any] = {"plant": plant, "duration": duration, "no_trace": no_trace,
                            "heap_after_simulation_mb": None if heap is None
                            else heap - tr._in_memory * 64 / 2**20,
                            "rows": tr.n, "spilled_rows": tr._spilled,
                            "termination": res.solution.termination}
    if not no_trace:
        decimate, figures = (_old_decimated if old_decimation else output._decimated,
                             runfolder.draw)

        def marked_decimate(trace: Any, *a: Any, **k: Any) -> Any:
            ph.end("write")
            d = decimate(trace, *a, **k)
            ph.end("decimate")
            return d

        def marked_figures(*a: Any, **k: Any) -> Any:
            r = figures(*a, **k)
            ph.end("figures")
            return r

        output._decimated = marked_decimate  # type: ignore[assignment]
        runfolder.draw = marked_figures  # type: ignore[assignment]
        runfolder.write_run(res, tmp / "out")
        with open(tmp / "out" / "trajectory.csv", "rb") as f:  # the last row only
            f.seek(-min(4096, f.seek(0, 2)), 2)
            info["last_t"] = float(f.read().rstrip().rsplit(b"\n", 1)[-1].split(b",")[0])
    shutil.rmtree(tmp, ignore_errors=True)  # (no subprocess: a fork would count twice)
    info["phases"] = ph.out
    info["after_build_mb"] = max(ph.out[k]["peak_mb"] for k in AFTER_BUILD if k in ph.out)
    return info


# ----------------------------------------------------------------------------------- parent
def measure(plant: str, duration: float, no_trace: bool = False,
            old_decimation: bool = False) -> dict[str, Any]:
    """One child: its phases and its process tree's peak RSS [MB] sampled every 20 ms."""
    import psutil

    cmd = [sys.executable, "-m", "benchmarks.memory_profile", "--child", plant, str(duration)]
    cmd += ["--no-trace"] * no_trace + ["--old-decimation"] * old_decimation
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    h = psutil.Process(p.pid)
    peak = 0.0
    while p.poll() is None:
        try:
            peak = max(peak, sum(t.memory_info().rss for t in [h, *h.children(recursive=True)])
                       / 2**20)
        except psutil.Error:
            pass
        time.sleep(0.02)
    out, err = p.communicate()
    if p.returncode != 0:
        raise RuntimeError(f"{plant} {duration} s failed: {err.decode()[-1500:]}")
    info = json.loads(out.decode().strip().splitlines()[-1])
    info["peak_mb"] = peak
    info["wall_s"] = time.perf_counter() - t0
    return info


def slope_mb_per_min(durations: list[float], peaks: list[float]) -> float:
    """Least-squares slope of peak RSS [MB] against duration, per simulated minute."""
    import numpy as np

    if len(durations) < 2:
        return float("nan")
    return float(np.polyfit(np.asarray(durations) / 60.0, np.asarray(peaks), 1)[0])


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| plant | duration [s] | rows | peak (psutil) | after build | imports | build | "
            "simulation | sim., no trace | write | decimate | figures |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        p = r["phases"]
        nt = r.get("no_trace_phases", {}).get("simulation", {}).get("peak_mb")

        def f(x: float | None) -> str:
            return "-" if x is None else f"{x:.1f}"

        lines.append(f"| {r['plant']} | {r['duration']:g} | {r['rows']} | {f(r['peak_mb'])} | "
                     f"{f(r['after_build_mb'])} | "
                     + " | ".join(f(p.get(k, {}).get("peak_mb")) if k != "no_trace" else f(nt)
                                  for k in ("imports", "build", "simulation", "no_trace",
                                            "write", "decimate", "figures")) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.memory_profile", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", default="arm,reduced")
    ap.add_argument("--durations", default="60,300,600", help="simulated seconds, comma-separated")
    ap.add_argument("--no-trace-runs", action="store_true",
                    help="also run each case with a trace that keeps no rows (doubles the time)")
    ap.add_argument("--old-decimation", action="store_true",
                    help="the figure decimation before the issue-17 fix (shows the leak)")
    ap.add_argument("--reps", type=int, default=1, help="repetitions of each case")
    ap.add_argument("--json", default=None, help="write every measurement to this file")
    ap.add_argument("--child", nargs=2, metavar=("PLANT", "DURATION"), help=argparse.SUPPRESS)
    ap.add_argument("--no-trace", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.child[0], float(a.child[1]), a.no_trace, a.old_decimation)))
        return 0
    from hyforce_mj.arm import native
    from hyforce_mj.versions import versions

    if native.mode() != "0":
        native.build()  # a first-use compile is not a run's memory
    v = versions()
    print(f"mujoco {v.get('mujoco')}, numpy {v.get('numpy')}, python {v.get('python')}",
          file=sys.stderr)
    rows: list[dict[str, Any]] = []
    slopes: dict[str, dict[str, float]] = {}
    for plant in a.plants.split(","):
        durs = [float(x) for x in a.durations.split(",")]
        mine = []
        for d in [d for d in durs for _ in range(a.reps)]:
            r = measure(plant, d, old_decimation=a.old_decimation)
            if a.no_trace_runs:
                r["no_trace_phases"] = measure(plant, d, no_trace=True)["phases"]
            print(f"{plant} {d:g} s: peak {r['peak_mb']:.1f} MB, rows {r['rows']}, "
                  f"wall {r['wall_s']:.0f} s; phases "
                  + ", ".join(f"{k} {v['peak_mb']:.1f}" for k, v in r["phases"].items()),
                  file=sys.stderr, flush=True)
            mine.append(r)
            rows.append(r)
            if a.json:
                Path(a.json).write_text(json.dumps({"versions": v, "rows": rows}, indent=1))
        x = [r["duration"] for r in mine]
        slopes[plant] = {
            "peak": slope_mb_per_min(x, [r["peak_mb"] for r in mine]),
            "after_build": slope_mb_per_min(x, [r["after_build_mb"] for r in mine]),
            **{k: slope_mb_per_min(x, [r["phases"][k]["peak_mb"] for r in mine])
               for k in AFTER_BUILD}}
    print(table(rows))
    for plant, s in slopes.items():
        print(f"{plant}: slope [MB per simulated minute, least squares] "
              + ", ".join(f"{k} {v:+.3f}" for k, v in s.items()))
    if a.json:
        Path(a.json).write_text(json.dumps({"versions": v, "rows": rows, "slopes": slopes},
                                           indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
