"""The C interface of the compiled step, declared once in ``hystep.h``: the vectors' layout
(parsed from the header), the function prototypes (:data:`PROTOTYPES` for the step,
:data:`TESTING` for the test and benchmark hooks; ``tests/test_arm_native.py`` checks both
against the header's ``extern "C"`` declarations with :func:`declarations`) and their binding.
"""

from __future__ import annotations

import ctypes
import re
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

HEADER = Path(__file__).with_name("hystep.h")


class NativeUnavailable(RuntimeError):
    """The compiled step cannot be built or does not support this model (message says why)."""


# ------------------------------------------------------------------------------ the vectors
@dataclass(frozen=True)
class Layout:
    """The interface of ``hystep.h``: ABI version and the two vectors' fields (name, size
    expression), in order. Sizes are ``k``, ``NJ``, ``NV`` or ``k * NJ`` / ``k * NV``."""

    abi: int
    config: tuple[tuple[str, str], ...]
    out: tuple[tuple[str, str], ...]

    @staticmethod
    def parse(text: str) -> Layout:
        """Read ``HY_ABI_VERSION``, ``HY_CONFIG_FIELDS`` and ``HY_OUT_FIELDS`` from the header."""
        text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)  # comments are whitespace to cpp
        abi = re.search(r"#define\s+HY_ABI_VERSION\s+(\d+)", text)

        def fields(macro: str) -> tuple[tuple[str, str], ...]:
            m = re.search(rf"#define\s+{macro}\(X\)((?:[^\n]*\\\n)*[^\n]*)", text)
            if m is None:
                raise NativeUnavailable(f"{HEADER.name}: {macro} not found")
            body = m.group(1).replace("\\\n", " ")
            return tuple((n, " ".join(s.split())) for n, s in
                         re.findall(r"X\(\s*(\w+)\s*,\s*([^)]+?)\s*\)", body))

        if abi is None:
            raise NativeUnavailable(f"{HEADER.name}: HY_ABI_VERSION not found")
        return Layout(int(abi.group(1)), fields("HY_CONFIG_FIELDS"), fields("HY_OUT_FIELDS"))

    def signature(self) -> str:
        """What the library's ``hy_layout()`` returns for this header (cpp's stringizing)."""
        def part(fs: tuple[tuple[str, str], ...]) -> str:
            return "".join(f"{n}={s};" for n, s in fs)

        return f"config:{part(self.config)}|out:{part(self.out)}"

    @staticmethod
    def _size(expr: str, nj: int, nv: int) -> int:
        m = re.fullmatch(r"(?:(\d+)\s*\*\s*)?(NJ|NV)|(\d+)", expr)
        if m is None:
            raise NativeUnavailable(f"{HEADER.name}: unsupported field size {expr!r}")
        if m.group(3):
            return int(m.group(3))
        return int(m.group(1) or 1) * (nj if m.group(2) == "NJ" else nv)

    def offsets(self, which: str, nj: int, nv: int) -> dict[str, slice]:
        """Field name -> slice of the ``which`` ("config" or "out") vector (a new dict; the
        layout of each (which, nj, nv) is computed once)."""
        return dict(_offsets(self, which, nj, nv))


@lru_cache(maxsize=64)
def _offsets(lay: Layout, which: str, nj: int, nv: int) -> tuple[tuple[str, slice], ...]:
    out, o = [], 0
    for name, expr in getattr(lay, which):
        n = Layout._size(expr, nj, nv)
        out.append((name, slice(o, o + n)))
        o += n
    return tuple(out)


@cache
def layout() -> Layout:
    """The parsed ``hystep.h`` of this installation."""
    return Layout.parse(HEADER.read_text())


# -------------------------------------------------------------------------- the functions
Prototype = tuple[Any, tuple[Any, ...]]  #: (restype, argtypes); restype None is ``void``

_VP, _DP, _D, _I = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.c_double, ctypes.c_int

#: The functions the step uses (``HY_API`` in ``hystep.h``): name -> (restype, argtypes).
PROTOTYPES: dict[str, Prototype] = {
    "hy_abi_version": (_I, ()),
    "hy_layout": (ctypes.c_char_p, ()),
    "hy_capture": (None, (_VP, _VP)),
    "hy_capture_begin": (None, ()),
    "hy_capture_end": (None, ()),
    "hy_create": (_VP, (_I, _I, _DP, _DP)),
    "hy_destroy": (None, (_VP,)),
    "hy_sync": (None, (_VP,)),
    "hy_compute": (None, (_VP,)),
    "hy_step": (_I, (_VP, _D, _I)),
    "hy_step_ref": (_I, (_VP, _D, _I, _DP)),
    "hy_set_ref": (None, (_VP, _DP)),
    "hy_terms": (None, (_VP, _DP, _DP, _DP, _DP, _DP, _DP)),  # the start-state self-check
}

#: Test and benchmark hooks (``HY_TEST_API``), bound only by :mod:`._testing`.
TESTING: dict[str, Prototype] = {
    "hy_floor": (None, (_VP, _I)),
    "hy_capture_waiting": (_I, ()),
    "hy_log3": (None, (_DP, _DP)),
}

#: C spelling in ``hystep.h`` -> ctypes type (``void`` only as a return type).
C_TYPES: dict[str, Any] = {
    "void": None, "int": _I, "double": _D, "void*": _VP, "const char*": ctypes.c_char_p,
    "double*": _DP, "const double*": _DP,
    "const struct mjModel_*": _VP, "struct mjData_*": _VP,  # MuJoCo's raw pointers, opaque
}


def _ctype(spelling: str, where: str) -> Any:
    if spelling not in C_TYPES:
        raise NativeUnavailable(f"{HEADER.name}: {where}: C type {spelling!r} has no ctypes "
                                "mapping in abi.C_TYPES")
    return C_TYPES[spelling]


def declarations(text: str) -> dict[str, dict[str, Prototype]]:
    """The functions declared in the header's ``extern "C"`` block, by their macro
    (``HY_API``, ``HY_TEST_API``): name -> (restype, argtypes) as ctypes types."""
    text = re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)
    block = re.search(r'extern\s+"C"\s*\{(.*?)\n#ifdef\s+__cplusplus\s*\n\s*\}', text, re.S)
    if block is None:
        raise NativeUnavailable(f'{HEADER.name}: no extern "C" block')
    out: dict[str, dict[str, Prototype]] = {}
    for macro, ret, name, args in re.findall(
            r"\b(HY_API|HY_TEST_API)\s+([\w\s*]+?)\s*\b(\w+)\s*\(([^)]*)\)\s*;", block.group(1)):
        argtypes = []
        for a in args.split(","):
            a = " ".join(a.replace("*", "* ").split()).replace(" *", "*")
            if a == "void":
                continue
            m = re.fullmatch(r"(.*?\*|.+?)\s*\b\w+", a)  # drop the parameter's name
            argtypes.append(_ctype(m.group(1).strip() if m else a, name))
        restype = _ctype(" ".join(ret.replace("*", "* ").split()).replace(" *", "*"), name)
        out.setdefault(macro, {})[name] = (restype, tuple(argtypes))
    return out


def bind(lib: ctypes.CDLL, table: dict[str, Prototype]) -> None:
    """Set each function's restype and argtypes from ``table``; a missing symbol is
    :class:`NativeUnavailable`."""
    for name, (restype, argtypes) in table.items():
        try:
            fn = getattr(lib, name)
        except AttributeError as e:
            raise NativeUnavailable(f"the compiled step lacks {name} ({e})") from None
        fn.restype = restype
        fn.argtypes = list(argtypes)


def dp(a: np.ndarray) -> Any:
    """``a``'s data as a ``double*`` (``a`` must be a contiguous float64 array; the pointer
    does not keep ``a`` alive: the caller holds it)."""
    return ctypes.cast(a.ctypes.data, _DP)
