"""run_tasks: every task exactly once, right results, in any backend; errors propagate."""

from __future__ import annotations

import json
import math
import os
import time

import pytest

from hyforce_mj.errors import InputError
from hyforce_mj.studies.journal import Journal, encoded
from hyforce_mj.studies.pool import SINGLE_TASKS_PER_SLOT, batches, run_tasks


def _square_pid(x: int) -> tuple[int, int]:
    time.sleep(0.002 * (x % 3))  # uneven durations
    return x * x, os.getpid()


def _fails_on_7(x: int) -> int:
    if x == 7:
        raise ValueError("task 7 failed")
    return x


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2, 3])
@pytest.mark.parametrize("n", [1, 2, 5, 40])
def test_every_task_once_with_its_result(workers: int, n: int) -> None:
    out = list(run_tasks(_square_pid, list(range(n)), workers))
    assert sorted(i for i, _ in out) == list(range(n))
    assert all(r[0] == i * i for i, r in out)
    pids = {r[1] for _, r in out}
    if workers > 1 and n >= 40:  # this process computes too, and so does the pool
        assert os.getpid() in pids and len(pids) >= 2
    if workers == 1:
        assert pids == {os.getpid()}


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_task_raises_and_stops(workers: int) -> None:
    seen = []
    with pytest.raises(ValueError, match="task 7 failed"):
        for i, r in run_tasks(_fails_on_7, list(range(30)), workers):
            seen.append(i)
            assert r == i
    assert 7 not in seen


def test_bad_worker_count() -> None:
    with pytest.raises(InputError, match="executor.workers"):
        list(run_tasks(_fails_on_7, [1, 2], 0))


def test_dask_missing_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    """Dask is an optional part: without it --scheduler says which extra to install."""
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(InputError, match=r"executor.scheduler: needs Dask.*hyforce-mj\[dask\]"):
        list(run_tasks(_square_pid, [1, 2], workers=2, scheduler="local"))


@pytest.mark.slow
def test_workers_die_with_a_killed_parent(tmp_path) -> None:
    """kill -9 of a running `hyforce sweep --workers 2`: its forked worker ends too (it used to
    run on at 100 % CPU), and resuming gives the table of an uninterrupted run."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    import psutil

    root = Path(__file__).resolve().parents[1]
    base = [sys.executable, "-m", "hyforce_mj.cli", "sweep", str(root / "scenarios" /
            "paper_nominal.toml"), "--ke", "5,10,20,50", "--no-progress"]
    cmd = base + ["--workers", "2"]
    out = tmp_path / "killed"
    proc = subprocess.Popen(cmd + ["--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL,
                            preexec_fn=lambda: os.nice(15))  # the poll keeps the CPU first
    parent = psutil.Process(proc.pid)
    t0 = time.monotonic()
    kids: list[psutil.Process] = []
    while time.monotonic() - t0 < 60 and proc.poll() is None:
        kids = parent.children(recursive=True)
        journal = out / "journal.jsonl"
        if kids and journal.exists() and len(journal.read_text().splitlines()) >= 2:
            break
        time.sleep(0.01)
    assert kids and proc.poll() is None, "the sweep ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(kids, timeout=5.0)
    assert not alive, [p.pid for p in alive]
    r = subprocess.run(cmd + ["--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    r = subprocess.run(base + ["--workers", "1", "--out", str(ref)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / "table.csv").read_bytes() == (ref / "table.csv").read_bytes()


@pytest.mark.parametrize("n", [0, 1, 7, 16, 17, 150, 1001])
@pytest.mark.parametrize("slots", [1, 2, 8])
def test_dask_batches_cover_every_task_once_largest_first(n: int, slots: int) -> None:
    """Every task in exactly one batch; few tasks go singly; many go in batches that never
    grow, end in single tasks, and number O(slots log n), not n."""
    groups = batches(n, slots)
    assert sorted(i for g in groups for i in g) == list(range(n))
    sizes = [len(g) for g in groups]
    if n <= SINGLE_TASKS_PER_SLOT * slots:
        assert sizes == [1] * n
        return
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    assert sizes[0] == -(-n // (2 * slots))  # ceil(left / 2 slots)
    assert len(groups) < 2 * slots * (1 + math.log(n))
    first = groups[0]  # strided: the first batch spans the study, not its first tasks
    assert max(first) - min(first) >= n - 2 * slots * 2


@pytest.mark.slow
def test_dask_batches_give_every_task_once_with_its_result() -> None:
    """A LocalCluster of 2 workers: 40 tasks (batched) each once with its own result."""
    pytest.importorskip("distributed")
    out = list(run_tasks(_square_pid, list(range(40)), workers=2, scheduler="local"))
    assert sorted(i for i, _ in out) == list(range(40))
    assert all(r[0] == i * i for i, r in out)
    assert len({r[1] for _, r in out} - {os.getpid()}) == 2  # both worker processes computed


def _record(x: int) -> dict[str, object]:
    return {"z": [x, -0.0, 1.5e-300, float("nan"), None, "a,\"b\"\u00e9"], "a": (x, {"y": 1, "b": 2})}


def test_a_record_encoded_in_the_worker_is_the_journal_line_of_before(tmp_path) -> None:
    """The journal line of a case encoded where it ran has the bytes json.dumps gave for the
    whole record (old journals resume, new ones read the same), and the kept data is what a
    reader of the file gets back."""
    with Journal(tmp_path, "t", {"p": 1}) as jr:
        for x in (1, 2):
            jr.add_encoded(f"k\"{x}", *encoded(_record, x))
        jr.add("plain", _record(3))
        kept = dict(jr.records)
    lines = (tmp_path / "journal.jsonl").read_text(encoding="utf-8").splitlines()[1:]
    want = [json.dumps({"type": "record", "key": k, "data": _record(x)}, sort_keys=True,
                       separators=(",", ":"), allow_nan=True)
            for k, x in (('k"1', 1), ('k"2', 2), ("plain", 3))]
    assert lines == want
    again = Journal(tmp_path, "t", {"p": 1}).records
    assert json.dumps(again, allow_nan=True) == json.dumps(kept, allow_nan=True)
    assert kept['k"1']["a"] == [1, {"b": 2, "y": 1}]  # tuples read back as lists, keys sorted
