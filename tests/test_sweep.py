"""Stiffness sweep (Table I): design columns, verified boundaries, resume after SIGKILL,
worker/Dask parity. Units: N, mm, s."""

from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hyforce_mj.errors import InputError
from hyforce_mj.run import run
from hyforce_mj.scenario import from_dict, load
from hyforce_mj.sweep import LAWS3, PAPER, SweepParams, add_parser, case_scenario, sweep

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
KE_ALL = (1.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)
KE_SMALL = (10.0, 50.0, 200.0)
KF_PAPER = {1: 432.9, 5: 80, 10: 40.04, 20: 20, 50: 8, 100: 4, 200: 2, 500: 0.8}


@pytest.fixture(scope="module")
def sc():
    return load(NOMINAL)


@pytest.fixture(scope="module")
def full(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    meta = sweep(sc, SweepParams(ke=KE_ALL), out, workers=2, progress=False)
    return out, {(c["ke"], c["law"]): c for c in meta["cases"]}


@pytest.fixture(scope="module")
def reference(sc, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    sweep(sc, SweepParams(ke=KE_SMALL), out, workers=1, progress=False)
    return out


def test_design_columns_match_table1(full):
    out, cases = full
    lines = (out / "table.csv").read_text().splitlines()
    assert lines[0].startswith("ke,x1d,v_max,kf,")
    assert [float(r.split(",")[0]) for r in lines[1:]] == list(KE_ALL)
    for ke in KE_ALL:
        c = cases[(ke, "hybrid")]
        x1d, v, _, _, _ = PAPER[int(ke)]
        assert round(c["x1d"], 4) == x1d
        assert round(c["v_max"], 4) == v
        assert c["kf"] == pytest.approx(KF_PAPER[int(ke)], rel=0.01)


def _bounced(sc, ke: float, law: str, x1: float) -> bool:
    """Independent check with a long run (60 s), straight through run()."""
    s = case_scenario(sc.raw, ke, law).with_values(
        initial={"x1": x1, "x2": 0.0, "q": 0}, run={"duration": 60.0, "output_dt": 0.05})
    m = run(s).summary()
    return m["bounces"] > 0 or m["termination"] != "time"


def test_boundaries_verified_by_run(sc, full):
    _, cases = full
    for (ke, law), c in cases.items():
        assert c["monotone_violations"] == []
        if c["status"] == "bisected":
            x0 = c["x0"]
            assert c["width"] <= min(1e-3, 1e-4 * abs(x0)) + 1e-15
            assert not _bounced(sc, ke, law, 0.99 * x0), (ke, law, x0)
            assert _bounced(sc, ke, law, 1.01 * x0), (ke, law, x0)
        elif c["status"] == "beyond_cap":
            assert c["x0"] == -1000.0 and not _bounced(sc, ke, law, -1000.0)
        else:  # threshold at ke = 1: gamma = gamma2 > fd, chatters (Zeno) from any start
            assert (ke, law) == (1.0, "threshold") and c["status"].startswith("fails_at_start")
            assert _bounced(sc, ke, law, -0.01)
    # what we measured: ke = 1 needs no bracket up to the cap for Hc and discontinuous
    assert cases[(1.0, "hybrid")]["status"] == "beyond_cap"
    assert cases[(10.0, "hybrid")]["x0"] == pytest.approx(-31.83, abs=0.01)
    assert cases[(10.0, "discontinuous")]["x0"] == pytest.approx(-41.16, abs=0.01)


def test_ours_farther_than_paper(full):
    """The spec: simulated boundaries are farther out than the paper's for both laws."""
    _, cases = full
    for ke in KE_ALL:
        _, _, _, hc, disc = PAPER[int(ke)]
        assert cases[(ke, "hybrid")]["x0"] < hc
        assert cases[(ke, "discontinuous")]["x0"] < disc
    md = (full[0] / "table.md").read_text()
    assert "| 10 | 1.5843 | 1.5843 | 4.4007 | 4.4007 | 40.04 | 16 | -31.83 | -2.44 |" in md


def _cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "hyforce_mj.sweep", str(NOMINAL), "--ke", "10,50,200",
            "--out", str(out), "--workers", "1", "--no-progress"]


def _records(out: Path) -> list[str]:
    p = out / "journal.jsonl"
    return p.read_text().splitlines()[1:] if p.exists() else []


def test_sigkill_and_restart_gives_identical_table(reference, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(_cmd(out), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while len(_records(out)) < 2 and proc.poll() is None and time.monotonic() - t0 < 60:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(_records(out))
    assert 2 <= done < 9 and not (out / "table.csv").exists()
    with open(out / "journal.jsonl", "a") as f:  # as if killed mid-write
        f.write('{"type": "record", "key": "ke=200.0|law=hyb')
    r = subprocess.run(_cmd(out), cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"computed {9 - done} cases" in r.stdout
    assert (out / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()
    assert (out / "table.json").read_bytes() == (reference / "table.json").read_bytes()
    keys = [json.loads(line)["key"] for line in _records(out)]
    assert len(keys) == 9 == len(set(keys))


def test_two_workers_equal_one(sc, reference, tmp_path):
    sweep(sc, SweepParams(ke=KE_SMALL), tmp_path, workers=2, progress=False)
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()
    assert (tmp_path / "table.md").read_bytes() == (reference / "table.md").read_bytes()


def test_dask_local_cluster_equals_local(sc, reference, tmp_path):
    sweep(sc, SweepParams(ke=KE_SMALL), tmp_path, workers=2, scheduler="local", progress=False)
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()


def test_dask_scheduler_address_equals_local(sc, reference, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                      silence_logs=40) as cluster:
        sweep(sc, SweepParams(ke=KE_SMALL), tmp_path, scheduler=cluster.scheduler_address,
              progress=False)
    assert (tmp_path / "table.csv").read_bytes() == (reference / "table.csv").read_bytes()


def test_different_command_in_same_dir_is_refused(sc, reference):
    before = (reference / "journal.jsonl").read_bytes()
    with pytest.raises(InputError) as e:
        sweep(sc, SweepParams(ke=(10.0, 50.0)), reference, workers=1, progress=False)
    assert e.value.field == "--out"
    assert (reference / "journal.jsonl").read_bytes() == before


def test_manual_design_is_refused(sc, tmp_path):
    raw = copy.deepcopy(sc.raw)
    raw["controller"].update(design="manual", kf=40.0, x1d=1.6, gamma2=2.0)
    with pytest.raises(InputError) as e:
        sweep(from_dict(raw), SweepParams(ke=(10.0,)), tmp_path, progress=False)
    assert e.value.field == "controller.design"


def test_cli_parser():
    class P(argparse.ArgumentParser):
        def error(self, message):
            raise InputError("usage", message)

    top = P()
    add_parser(top.add_subparsers(dest="verb", parser_class=P))
    a = top.parse_args(["sweep", "x.toml", "--ke", "1,5", "--out", "d", "--workers", "2"])
    assert a.ke == (1.0, 5.0) and a.laws == LAWS3 and a.tol == 1e-3 and callable(a.func)
    a = top.parse_args(["sweep", "x.toml", "--noise", "0.5,1", "--runs", "3", "--out", "d"])
    assert a.noise == (0.5, 1.0) and a.runs == 3 and a.ke is None
    for bad in (["--ke", "1,-5"], ["--ke", "a"], ["--ke", "1", "--laws", "pid"]):
        with pytest.raises(InputError):
            top.parse_args(["sweep", "x.toml", "--out", "d", *bad])
