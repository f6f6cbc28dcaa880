"""A Dask cluster of separate processes for the benchmarks: ``dask scheduler`` and N x
``dask worker ADDRESS --nworkers 1 --nthreads 1 --no-nanny``, each its own subprocess (as a
user would start them on a machine), torn down on exit (SIGTERM to the processes started
here, then SIGKILL after a grace period).

``--no-nanny``: the worker computes in the process started here. With a nanny (the default)
each worker is two processes, the nanny's heartbeats take CPU from the two cores, and the
worker runs with the nanny's ``MALLOC_TRIM_THRESHOLD_=65536`` (glibc returns freed memory
at once and faults it back); on this 2-core machine the basin map ran ~5-15 % slower so."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType

ROOT = Path(__file__).resolve().parents[1]


def _dask_command() -> list[str]:
    """The ``dask`` command of this interpreter's environment."""
    exe = Path(sys.executable).with_name("dask")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("dask")
    if found is None:
        raise RuntimeError("the dask command is not installed: pip install 'hyforce-mj[dask]'")
    return [found]


class Cluster:
    """``with Cluster(2) as address:`` a scheduler on 127.0.0.1 and ``workers`` single-thread
    worker processes connected to it (the ``with`` waits until all have joined)."""

    def __init__(self, workers: int = 2, timeout: float = 120.0) -> None:
        self.workers, self.timeout = workers, timeout
        self.procs: list[subprocess.Popen[bytes]] = []
        self.dir = Path(tempfile.mkdtemp(prefix="hyforce-dask-"))
        self.address = ""
        self.pids: list[int] = []  #: every process started here (kept after close)

    def _start(self, args: list[str], log: str) -> subprocess.Popen[bytes]:
        env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        with open(self.dir / log, "wb") as out:
            p = subprocess.Popen(_dask_command() + args, cwd=ROOT, env=env, stdout=out,
                                 stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs.append(p)
        self.pids.append(p.pid)
        return p

    def __enter__(self) -> str:
        try:
            sched_file = self.dir / "scheduler.json"
            self._start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(sched_file)], "scheduler.log")
            t0 = time.monotonic()
            while not sched_file.exists() or not sched_file.read_text().strip():
                self._check(t0, "scheduler")
            self.address = json.loads(sched_file.read_text())["address"]
            for k in range(self.workers):
                self._start(["worker", self.address, "--nworkers", "1", "--nthreads", "1",
                             "--no-dashboard", "--no-nanny", "--memory-limit", "0",
                             "--name", f"w{k}",
                             "--host", "127.0.0.1", "--local-directory", str(self.dir)],
                            f"worker{k}.log")
            from distributed import Client

            with Client(self.address, timeout=self.timeout) as c:
                c.wait_for_workers(self.workers, timeout=self.timeout)
        except BaseException:
            self.close()
            raise
        return self.address

    def _check(self, t0: float, what: str) -> None:
        dead = [p for p in self.procs if p.poll() is not None]
        if dead or time.monotonic() - t0 > self.timeout:
            logs = "; ".join(f.name + ": " + f.read_text()[-400:] for f in self.dir.glob("*.log"))
            raise RuntimeError(f"dask {what} did not start: {logs}")
        time.sleep(0.05)

    def close(self) -> None:
        """End the processes started here (by their own ids), scheduler last."""
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for p in reversed(self.procs):
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.procs.clear()
        shutil.rmtree(self.dir, ignore_errors=True)

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
