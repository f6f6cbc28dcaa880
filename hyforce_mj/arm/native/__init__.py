"""Compiled arm physics step (``hystep.cpp``): the OSC and ``ArmPlant.step`` loop in C++.

The arm's per-physics-step work is ~10 µs of MuJoCo and Pinocchio arithmetic reached, from
Python, through ~60 binding calls of ~0.5 µs each. ``hystep.cpp`` runs the same operations in the
same order (Pinocchio's C++ algorithms instead of its bindings; the small dense algebra in
fixed-size Eigen products instead of ``mju_*`` calls, equal to rounding) for a whole control
period per call. The Python implementation (:mod:`hyforce_mj.arm.osc`,
:class:`hyforce_mj.arm.loop.PythonLoop`) stays the reference; ``tests/test_arm_native.py`` holds
the two together.

Interface: declared once in ``hystep.h`` (ABI version, the config and output vectors' field
lists, the functions). :class:`Layout` reads that header; :func:`load` checks the library
against it (``hy_abi_version``, ``hy_layout``) before any call and binds the step's functions
from one table (``abi.PROTOTYPES``, checked against the header by the tests); test and
benchmark hooks (``abi.TESTING``) are bound only by :mod:`hyforce_mj.arm.native._testing`.

Model and data: MuJoCo's bindings document one way to hand their raw ``mjModel*``/``mjData*`` to
C code: a physics callback implemented in a native library, installed with
``mujoco.set_mjcb_passive`` (a ctypes function pointer; MuJoCo calls it with its raw model and
data). ``step._capture`` installs ``hy_capture`` around one ``mujoco.mj_passive(m, d)`` (which
recomputes passive forces from the current state: no state change) and restores the previous
callback; ``hy_create`` then binds to the captured pointers. No private attribute is used.
That window is process-global; what another thread stepping MuJoCo then sees is in
:func:`hyforce_mj.arm.native.step._capture`.

Build: on first use, ``g++ -O2`` (``$CXX`` if set; no ``-march``/fast-math, so results do not
depend on the CPU) against the *installed* MuJoCo headers (``mujoco/include``), Pinocchio, Boost
and Eigen headers (``cmeel.prefix/include``, from the ``pin`` and ``cmeel-eigen`` wheels), linked
to the ``libmujoco`` that the ``mujoco`` package loads. The library is cached in
``$HYFORCE_CACHE`` (default ``$XDG_CACHE_HOME/hyforce-mj`` or ``~/.cache/hyforce-mj``) under a
key hashing the source, the header, both versions, the compiler and the flags: ~35 s and
~1.6 GB of compiler memory once, then a ``dlopen``. Concurrent first uses (sweep workers) wait on
one file lock. ``hyforce setup`` (:func:`hyforce_mj.arm.setup.check`; or ``python -m
hyforce_mj.arm.native``) builds it ahead, self-checks it and reports whether the arm runs native.

Modules: :mod:`.abi` (the header's layout, the prototype tables), :mod:`.library` (compiler,
cache, build, load), :mod:`.step` (the capture, :class:`NativeStep`, the fallback policy),
:mod:`._testing` (test and benchmark hooks); this package re-exports what callers use.

``HYFORCE_NATIVE``: ``auto`` (default: native if it builds, else the Python loop with one
warning), ``0`` (always Python), ``1`` (native or an error).
"""

from __future__ import annotations

from hyforce_mj.arm.native.abi import HEADER, Layout, NativeUnavailable, layout
from hyforce_mj.arm.native.library import (
    DEFINES,
    FLAGS,
    SOURCE,
    build,
    cache_dir,
    compiler,
    library_path,
    load,
)
from hyforce_mj.arm.native.step import SELF_CHECK_TOL, NativeStep, attach, mode

__all__ = ["DEFINES", "FLAGS", "HEADER", "SELF_CHECK_TOL", "SOURCE", "Layout", "NativeStep",
           "NativeUnavailable", "attach", "build", "cache_dir", "compiler", "layout",
           "library_path", "load", "mode"]
