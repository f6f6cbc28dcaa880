"""The compiled closed loop bound to one arm run (:class:`NativeBlocks`): whole blocks of
control periods of :func:`hyforce_mj.loop.sampled.run_sampled` in C++ (``hyloop.cpp``, in the
step's library), declared once in ``hyloop.h`` (its version, the config and info vectors'
fields, the functions: :data:`PROTOTYPES`, checked against the header by
``tests/test_arm_closed_loop.py``)."""

from __future__ import annotations

import ctypes
import re
import weakref
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from hyforce_mj.arm.native.abi import NativeUnavailable, Prototype, bind, dp
from hyforce_mj.arm.native.library import load

HEADER = Path(__file__).with_name("hyloop.h")

_VP, _DP, _D, _I = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_double, ctypes.c_int

#: The closed loop's functions (``HY_API`` in ``hyloop.h``): name -> (restype, argtypes).
PROTOTYPES: dict[str, Prototype] = {
    "hy_loop_version": (_I, ()),
    "hy_loop_layout": (ctypes.c_char_p, ()),
    "hy_loop_create": (_VP, (_VP, _DP, _DP, _D, _D, _DP)),
    "hy_loop_destroy": (None, (_VP,)),
    "hy_loop_block": (_I, (_VP, _I, _DP, _DP, _DP, _DP, _DP)),
}





@cache
def header() -> tuple[int, tuple[str, ...], tuple[str, ...], dict[str, int]]:
    """``hyloop.h``'s version, config and info field names (each of size 1) and the
    ``HY_LOOP_*`` return values."""
    text = re.sub(r"/\*.*?\*/", " ", HEADER.read_text(), flags=re.S)
    ver = re.search(r"#define\s+HY_LOOP_VERSION\s+(\d+)", text)
    if ver is None:
        raise NativeUnavailable(f"{HEADER.name}: HY_LOOP_VERSION not found")

    def fields(macro: str) -> tuple[str, ...]:
        m = re.search(rf"#define\s+{macro}\(X\)((?:[^\n]*\\\n)*[^\n]*)", text)
        if m is None:
            raise NativeUnavailable(f"{HEADER.name}: {macro} not found")
        found = re.findall(r"X\(\s*(\w+)\s*,\s*([^)]+?)\s*\)", m.group(1).replace("\\\n", " "))
        if any(size != "1" for _, size in found):
            raise NativeUnavailable(f"{HEADER.name}: {macro}: every field has size 1")
        return tuple(n for n, _ in found)

    codes = {n: int(v) for n, v in re.findall(r"#define\s+HY_LOOP_([A-Z_]+)\s+(\d+)", text)
             if n != "VERSION"}
    return (int(ver.group(1)), fields("HY_LOOP_CONFIG_FIELDS"), fields("HY_LOOP_INFO_FIELDS"),
            codes)


def signature() -> str:
    """What the library's ``hy_loop_layout()`` returns for this header."""
    _, config, info, _ = header()
    return ("config:" + "".join(f"{n}=1;" for n in config)
            + "|info:" + "".join(f"{n}=1;" for n in info))


_BOUND: list[ctypes.CDLL] = []


def library() -> ctypes.CDLL:
    """The step's library with the closed loop's functions bound, checked against
    ``hyloop.h``; raises :class:`NativeUnavailable`."""
    if not _BOUND:
        lib = load()
        bind(lib, PROTOTYPES)
        ver = header()[0]
        if lib.hy_loop_version() != ver or lib.hy_loop_layout().decode() != signature():
            raise NativeUnavailable(f"the library's closed loop does not match {HEADER.name} "
                                    f"(version {lib.hy_loop_version()} vs {ver})")
        _BOUND.append(lib)
    return _BOUND[0]


class NativeBlocks:
    """One run of the compiled closed loop on a :class:`~hyforce_mj.arm.native.NativeStep`:
    ``config`` (every ``HY_LOOP_CONFIG_FIELDS`` name), ``table`` (the controller, see
    hyloop.h), from mode ``q0`` with the plant's held command ``u_held`` [N]; blocks of at
    most ``capacity`` samples."""

    def __init__(self, step: Any, config: dict[str, float], table: np.ndarray, q0: int,
                 u_held: float, capacity: int) -> None:
        lib = library()
        _, names, info_names, codes = header()
        if set(config) != set(names):
            raise NativeUnavailable(f"{HEADER.name}'s config fields {sorted(names)} are not the "
                                    f"ones given {sorted(config)}")
        self.codes = {v: k for k, v in codes.items()}
        cfg = np.array([float(config[n]) for n in names])
        self._table = np.ascontiguousarray(table, dtype=np.float64)
        self.info = np.zeros(len(info_names))
        self.i = {n: k for k, n in enumerate(info_names)}
        zeno = int(config["zeno_jumps"])
        self.capacity = capacity
        self.rows = np.zeros((capacity * (zeno + 1), 8))
        self.samples = np.zeros((capacity, 3))
        self.jumps = np.zeros((max(1, capacity * zeno), 6))
        self._none = np.zeros((1, 3))
        h = lib.hy_loop_create(step._h, dp(cfg), dp(self._table), float(q0), float(u_held),
                               dp(self.info))
        if not h:
            raise NativeUnavailable("the compiled closed loop refused this run")
        self._lib, self._h, self._step = lib, h, step  # the step outlives the loop
        self._finalizer = weakref.finalize(self, lib.hy_loop_destroy, h)
        self._ptrs = (dp(self.rows), dp(self.samples), dp(self.jumps))

    def get(self, name: str) -> float:
        """An ``HY_LOOP_INFO_FIELDS`` value after the last block."""
        return float(self.info[self.i[name]])

    def block(self, count: int, noise: np.ndarray | None, drift: np.ndarray | None
              ) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
        """Up to ``count`` (<= capacity) samples: ``(why it ended: a HY_LOOP_* name, the
        trace rows, the checked samples' (t, x1, x2), the jumps)`` (views, valid until the
        next call)."""
        if count > self.capacity:
            raise ValueError(f"count {count} > capacity {self.capacity}")
        nz = self._none if noise is None else np.ascontiguousarray(noise, dtype=np.float64)
        dr = self._none if drift is None else np.ascontiguousarray(drift, dtype=np.float64)
        code = int(self._lib.hy_loop_block(self._h, int(count), dp(nz), dp(dr), *self._ptrs))
        info, i = self.info, self.i
        return (self.codes[code], self.rows[:int(info[i["rows"]])],
                self.samples[:int(info[i["samples"]])], self.jumps[:int(info[i["jumps"]])])
