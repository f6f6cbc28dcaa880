"""Test and benchmark hooks of the compiled step (``HY_TEST_API`` in ``hystep.h``,
:data:`abi.TESTING`): bound here, on first use, and never by the step itself."""

from __future__ import annotations

import ctypes
from collections.abc import Callable

import numpy as np

from hyforce_mj.arm.native import abi
from hyforce_mj.arm.native.library import load
from hyforce_mj.arm.native.step import NativeStep


def library() -> ctypes.CDLL:
    """The loaded library with the hooks bound too."""
    lib = load()
    abi.bind(lib, abi.TESTING)
    return lib


def floor(step: NativeStep) -> Callable[[int], None]:
    """``f(n)``: n x (mj_step2, mj_step1, the step's Pinocchio calls) in C++ on ``step``'s
    model and data, without the OSC algebra: the benchmark's compiled floor."""
    fn, h = library().hy_floor, step._h
    return lambda n: fn(h, n)


def log3(rot: np.ndarray) -> np.ndarray:
    """The compiled step's rotation log of the 3 x 3 ``rot`` (its pose error's log3)."""
    r = np.ascontiguousarray(rot, dtype=float)
    w = np.zeros(3)
    library().hy_log3(abi.dp(r), abi.dp(w))
    return w


def capture_waiting() -> int:
    """Threads now waiting in ``hy_capture`` for a capture window to close."""
    return int(library().hy_capture_waiting())
