"""Force-noise Monte Carlo (paper Fig. 9): N seeded runs per (law, sigma).

Each run is the scenario with ``noise.force_std = sigma`` [N] on the measured force, sampled
every ``noise.sample_time`` s (1 ms if the scenario's is 0), seed
``SeedSequence(base, spawn_key=(sigma index, run index))`` (the same seed for every law:
common random numbers). Per run (units N, mm, s):

* ``switches``: controller jumps; ``bounced``: >= 1 bounce (trajectory.BOUNCE_DEFINITION);
* ``false_detections``: switches q 0 -> 1 taken while the true x1 < 0 (free flight);
* ``rms_error``: RMS of the *true* fc - fd over the last half of the run (t >= T/2);
* final x1, x2, fc, q.

Per (law, sigma) the table gives bounce rate, switch mean/max, false detections (mean, rate of
runs with any), RMS error mean/max, final-state mean/std. Journaled and resumable like the sweep.
"""

from __future__ import annotations

import argparse
import copy
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .executor import Journal, fingerprint, run_journaled
from .results import atomic_write_text, dumps
from .scenario import Scenario, from_dict, load
from .sweep import add_common, floats, laws_arg
from .trajectory import BOUNCE_DEFINITION, COLUMNS

AGG_COLUMNS = ("law", "sigma", "runs", "bounce_rate", "switches_mean", "switches_max",
               "false_detections_mean", "false_detection_rate", "rms_error_mean",
               "rms_error_max", "final_x1_mean", "final_x1_std", "final_fc_mean",
               "final_fc_std", "final_q1_rate", "failed")


@dataclass(frozen=True)
class MCParams:
    """Result-affecting parameters (journaled)."""

    sigma: tuple[float, ...]  #: force noise std [N]
    runs: int
    laws: tuple[str, ...] = ("hybrid", "threshold")
    seed: int = 0  #: base seed
    sample_time: float = 1e-3  #: sensor period [s]
    plant: str | None = None


@dataclass(frozen=True)
class MCTask:
    raw: dict[str, Any]
    law: str
    sigma_index: int
    run_index: int
    params: MCParams

    @property
    def sigma(self) -> float:
        return self.params.sigma[self.sigma_index]

    @property
    def key(self) -> str:
        return f"law={self.law}|sigma={self.sigma!r}|run={self.run_index}"


def run_seed(base: int, sigma_index: int, run_index: int) -> int:
    """Deterministic 63-bit seed of one run."""
    ss = np.random.SeedSequence(entropy=base, spawn_key=(sigma_index, run_index))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def task_scenario(t: MCTask) -> Scenario:
    r = copy.deepcopy(t.raw)
    r.setdefault("controller", {})["law"] = t.law
    r.setdefault("noise", {}).update(
        force_std=float(t.sigma), sample_time=t.params.sample_time,
        seed=run_seed(t.params.seed, t.sigma_index, t.run_index))
    return from_dict(r, name=f"mc_{t.law}_{t.sigma_index}_{t.run_index}")


def one_run(t: MCTask) -> dict[str, Any]:
    """Metrics of one noisy run (see module docstring)."""
    from .run import run

    sc = task_scenario(t)
    res = run(sc, plant_kind=t.params.plant)
    m, sol = res.summary(), res.solution
    data = sol.data
    tcol, x1 = data[:, COLUMNS.index("t")], data[:, COLUMNS.index("x1")]
    false = 0
    for jp in sol.jumps:
        if jp.q_from == 0 and jp.q_to == 1:
            i = min(int(np.searchsorted(tcol, jp.t)), len(tcol) - 1)
            false += bool(x1[i] < 0.0)
    late = tcol >= 0.5 * tcol[-1]
    err = data[late, COLUMNS.index("fc")] - float(sc.controller.fd)  # type: ignore[arg-type]
    return {"law": t.law, "sigma": t.sigma, "run": t.run_index, "seed": sc.noise.seed,
            "switches": m["switches"], "bounces": m["bounces"], "false_detections": false,
            "rms_error": float(np.sqrt(np.mean(err**2))), "final_x1": m["final_position"],
            "final_x2": m["final_velocity"], "final_fc": m["final_force"],
            "final_q": m["final_mode"], "termination": m["termination"]}


def aggregate(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Statistics of the runs of one (law, sigma), in run order (deterministic)."""
    recs = sorted(recs, key=lambda r: r["run"])

    def arr(k: str) -> np.ndarray:
        return np.array([float(r[k]) for r in recs])

    sw, fd = arr("switches"), arr("false_detections")
    return {"law": recs[0]["law"], "sigma": recs[0]["sigma"], "runs": len(recs),
            "bounce_rate": float(np.mean(arr("bounces") > 0)),
            "switches_mean": float(np.mean(sw)), "switches_max": int(np.max(sw)),
            "false_detections_mean": float(np.mean(fd)),
            "false_detection_rate": float(np.mean(fd > 0)),
            "rms_error_mean": float(np.mean(arr("rms_error"))),
            "rms_error_max": float(np.max(arr("rms_error"))),
            "final_x1_mean": float(np.mean(arr("final_x1"))),
            "final_x1_std": float(np.std(arr("final_x1"))),
            "final_fc_mean": float(np.mean(arr("final_fc"))),
            "final_fc_std": float(np.std(arr("final_fc"))),
            "final_q1_rate": float(np.mean([r["final_q"] == 1 for r in recs])),
            "failed": sum(r["termination"] != "time" for r in recs)}


def tables(params: MCParams, records: dict[str, Any]) -> tuple[str, str, dict[str, Any]]:
    rows = []
    for law in params.laws:
        for si in range(len(params.sigma)):
            keys = [MCTask({}, law, si, i, params).key for i in range(params.runs)]
            rows.append(aggregate([records[k] for k in keys]))
    csv = [",".join(AGG_COLUMNS)] + [",".join(repr(r[c]) if not isinstance(r[c], str) else r[c]
                                              for c in AGG_COLUMNS) for r in rows]
    md = ["| law | sigma [N] | runs | bounce rate | switches mean | max | false det. mean | "
          "rms(fc-fd) [N] | final x1 [mm] | final fc [N] | in force mode |", "|---" * 11 + "|"]
    for r in rows:
        md.append(f"| {r['law']} | {r['sigma']:g} | {r['runs']} | {r['bounce_rate']:.3g} | "
                  f"{r['switches_mean']:.4g} | {r['switches_max']} | "
                  f"{r['false_detections_mean']:.3g} | {r['rms_error_mean']:.4g} | "
                  f"{r['final_x1_mean']:.4g} ± {r['final_x1_std']:.2g} | "
                  f"{r['final_fc_mean']:.4g} ± {r['final_fc_std']:.2g} | "
                  f"{r['final_q1_rate']:.3g} |")
    meta = {"params": asdict(params), "bounce_definition": BOUNCE_DEFINITION,
            "definitions": __doc__, "rows": rows}
    md += ["", f"Bounce: {BOUNCE_DEFINITION}. False detection: a switch q 0 -> 1 while the "
           "true x1 < 0. rms(fc - fd): true force over the last half of each run."]
    return "\n".join(csv) + "\n", "\n".join(md) + "\n", meta


def montecarlo(scenario: Scenario, params: MCParams, out: str | Path,
               workers: int | None = None, scheduler: str | None = None,
               progress: bool = True) -> dict[str, Any]:
    """Run (or resume) the Monte Carlo into ``out``; returns the montecarlo.json content."""
    raw = copy.deepcopy(scenario.raw)
    tasks = [MCTask(raw, law, si, i, params) for law in params.laws
             for si in range(len(params.sigma)) for i in range(params.runs)]
    with Journal(out, "montecarlo", {"scenario_hash": fingerprint(raw), **asdict(params)}) as jr:
        todo = [t for t in tasks if t.key not in jr]
        elapsed = run_journaled(one_run, todo, [t.key for t in todo], jr, workers, scheduler,
                                "montecarlo", "run", len(tasks), progress)
        csv, md, meta = tables(params, jr.records)
    out = Path(out)
    atomic_write_text(out / "montecarlo.csv", csv)
    atomic_write_text(out / "montecarlo.md", md)
    atomic_write_text(out / "montecarlo.json", dumps(meta) + "\n")
    meta["elapsed_s"], meta["computed_runs"] = elapsed, len(todo)
    return meta


def cmd_montecarlo(a: argparse.Namespace) -> int:
    sc = load(a.scenario)
    if a.runs < 1:
        raise InputError("--runs", f"must be >= 1, got {a.runs}")
    seed = sc.noise.seed if a.seed is None else a.seed
    if seed < 0:
        raise InputError("--seed", f"must be >= 0, got {seed}")
    st = sc.noise.sample_time if sc.noise.sample_time > 0 else 1e-3
    params = MCParams(sigma=a.sigma, runs=a.runs, laws=a.laws, seed=seed, sample_time=st,
                      plant=a.plant)
    meta = montecarlo(sc, params, a.out, a.workers, a.scheduler, not a.no_progress)
    print(f"montecarlo: {len(meta['rows'])} (law, sigma) rows, computed {meta['computed_runs']}"
          f" runs in {meta['elapsed_s']:.1f} s; tables in {a.out}/montecarlo.csv, .md, .json")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``montecarlo`` verb to an argparse subparsers object."""
    p = subparsers.add_parser("montecarlo", help="force-noise Monte Carlo per law and sigma")
    add_common(p)
    p.add_argument("--sigma", type=floats("sigma"), required=True,
                   help="comma list of force noise std [N], e.g. 0.01,0.5,1,2")
    p.add_argument("--runs", type=int, required=True, help="runs per (law, sigma)")
    p.add_argument("--laws", type=laws_arg, default=("hybrid", "threshold"),
                   help="comma list of laws (default hybrid,threshold)")
    p.add_argument("--seed", type=int, default=None, help="base seed (default noise.seed)")
    p.set_defaults(func=cmd_montecarlo)
    return p


if __name__ == "__main__":
    from .sweep import main

    sys.exit(main(["montecarlo", *sys.argv[1:]], add=add_parser))
