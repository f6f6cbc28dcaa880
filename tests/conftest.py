"""Shared fixtures: paths and the nominal design; the arm inner loop the suite tests.

The arm's inner loop is checked lazily: only when an arm test is collected (a module named
``test_arm_*`` or one that imports the arm, mujoco or pinocchio at its top) is the compiled
step built (once per install) and self-checked, after collection and before the first test;
a line after "collected N items" and the terminal summary say which inner loop the arm tests
ran: "native", or "python" with the reason. A session that collects no arm test (e.g.
``pytest tests/test_flows.py``) never builds or loads the native step nor imports mujoco or
pinocchio (``test_fast_lane.py`` checks it); if such a session's tests still used the arm, the
summary checks it then. ``test_arm_native.py::test_native_built_when_expected`` fails when a C++
compiler is present but the native step did not build (unless ``HYFORCE_NATIVE=0``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

# offscreen rendering for the tests that film (a library user sets this; only the hyforce
# command sets it itself)
os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
_STATUS: list[Any] = []
#: module-name prefixes that make a test module an arm test when it imports them at its top
ARM_IMPORTS = ("hyforce_mj.arm", "mujoco", "pinocchio")
NO_ARM = "no arm test collected"
_ARM_COLLECTED: list[bool] = []


def inner_loop_status() -> Any:
    """``hyforce_mj.arm.setup.check()`` of this session (computed once, on first use)."""
    if not _STATUS:
        from hyforce_mj.arm.setup import check

        _STATUS.append(check())
    return _STATUS[0]


def touches_arm(module: ModuleType | None) -> bool:
    """Whether a test module is an arm test: named ``test_arm_*``, or it holds (at its top) a
    module, class or function from the arm, mujoco or pinocchio."""
    if module is None:
        return False
    if Path(getattr(module, "__file__", "") or "").name.startswith("test_arm"):
        return True
    for value in vars(module).values():
        name = value.__name__ if isinstance(value, ModuleType) else getattr(value, "__module__", None)
        if isinstance(name, str) and name.startswith(ARM_IMPORTS):
            return True
    return False


def pytest_report_header(config: pytest.Config) -> str:
    from hyforce_mj.versions import versions

    v = versions()
    return ("arm inner loop: checked after collection, only if an arm test is collected\n"
            f"versions: mujoco {v['mujoco']}, pin {v['pin']}, numpy {v['numpy']}; "
            f"lock match: {v['lock_match'] is True}")


@pytest.hookimpl(trylast=True)  # after -m/-k deselection: only the tests that will run count
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    modules = {id(m): m for m in (getattr(i, "module", None) for i in items) if m is not None}
    if any(touches_arm(m) for m in modules.values()):
        _ARM_COLLECTED.append(True)
        if not config.option.collectonly:
            inner_loop_status()  # build and self-check now, before the first test


def _not_checked() -> str:
    return f"arm inner loop: not checked ({'collect only' if _ARM_COLLECTED else NO_ARM})"


def pytest_report_collectionfinish(config: pytest.Config) -> str | None:
    if config.get_verbosity() < 0:
        return None
    return _STATUS[0].line() if _STATUS else _not_checked()


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    if not _STATUS and not config.option.collectonly and "hyforce_mj.arm.plant" in sys.modules:
        inner_loop_status()  # no arm test was collected, but the tests imported the arm
    line = f"hyforce-mj tested {_STATUS[0].line()}" if _STATUS else f"hyforce-mj: {_not_checked()}"
    terminalreporter.write_line(line)


@pytest.fixture
def nominal_path() -> Path:
    return SCENARIOS / "paper_nominal.toml"
