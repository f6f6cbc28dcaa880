"""The fast lane's promise: a session that collects no arm test never builds or loads the native
arm step, nor imports mujoco or pinocchio (conftest checks the arm lazily)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("mujoco", "pinocchio", "hyforce_mj.arm", "hyforce_mj.arm.native")
# a pytest plugin (passed with -p, independent of conftest) that records, as the session ends,
# which heavy modules were imported and whether a compiled arm step is mapped into the process
PLUGIN = f'''
import json, os, sys

def pytest_unconfigure(config):
    maps = open("/proc/self/maps").read() if os.path.exists("/proc/self/maps") else ""
    record = {{"modules": [m for m in {HEAVY!r} if m in sys.modules],
              "hystep_mapped": "hystep" in maps}}
    with open(os.environ["HY_HEAVY_RECORD"], "w") as f:
        json.dump(record, f)
'''


def _pytest(args: list[str], cwd: Path, tmp_path: Path) -> tuple[subprocess.CompletedProcess[str],
                                                                  dict[str, object]]:
    (tmp_path / "hy_heavy_record.py").write_text(PLUGIN)
    record = tmp_path / "record.json"
    path = os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path, "HY_HEAVY_RECORD": str(record)}
    r = subprocess.run([sys.executable, "-m", "pytest", "-p", "hy_heavy_record",
                        "-p", "no:cacheprovider", *args], capture_output=True, text=True,
                       cwd=cwd, env=env, timeout=300)
    return r, json.loads(record.read_text())


def test_a_file_without_arm_tests_never_touches_the_arm(tmp_path: Path) -> None:
    # not -q: the session header (which used to build the native step) is written then
    r, rec = _pytest(["tests/test_flows.py"], ROOT, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert rec == {"modules": [], "hystep_mapped": False}
    assert "\narm inner loop: not checked (no arm test collected)\n" in r.stdout
    assert "hyforce-mj: arm inner loop: not checked (no arm test collected)" in r.stdout


@pytest.mark.slow
def test_the_record_sees_mujoco_when_a_test_imports_it(tmp_path: Path) -> None:
    """The control: the same plugin, outside this suite, on a test that imports mujoco."""
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_touch.py").write_text("def test_touch():\n    import mujoco\n"
                                            "    assert mujoco.mjVERSION_HEADER > 0\n")
    r, rec = _pytest(["-q", "test_touch.py"], tmp_path, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert rec["modules"] == ["mujoco"]
