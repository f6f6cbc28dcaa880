"""Building and loading the compiled step: compiler discovery, the command, the cache and its
key, the locked build, and :func:`load` (the library checked against ``hystep.h``).

The library is cached in ``$HYFORCE_CACHE`` (default ``$XDG_CACHE_HOME/hyforce-mj`` or
``~/.cache/hyforce-mj``) under a key hashing ``hystep.cpp``, ``hystep.h``, both versions, the
compiler and the flags; concurrent first uses (sweep workers) wait on one file lock.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import mujoco
import pinocchio as pin

from hyforce_mj.arm.native import abi
from hyforce_mj.arm.native.abi import HEADER, NativeUnavailable

SOURCE = Path(__file__).with_name("hystep.cpp")
DEFINES = ("-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")
FLAGS = ("-O2", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden",
         "-fvisibility-inlines-hidden")


# ---------------------------------------------------------------------------------- building
def _prefix() -> Path:
    """The cmeel prefix holding Pinocchio's, Boost's and Eigen's headers."""
    p = Path(pin.__file__).resolve()
    for parent in p.parents:
        if (parent / "include" / "pinocchio").is_dir():
            return parent
    raise NativeUnavailable(f"Pinocchio's C++ headers not found above {p}")


def _mujoco_lib() -> tuple[Path, Path]:
    d = Path(mujoco.__file__).resolve().parent
    libs = sorted(d.glob("libmujoco.so*"))
    if not (d / "include" / "mujoco" / "mujoco.h").is_file() or not libs:
        raise NativeUnavailable(f"MuJoCo's headers or libmujoco not found in {d}")
    return d / "include", libs[-1]


def cache_dir() -> Path:
    base = os.environ.get("HYFORCE_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hyforce-mj")
    return Path(base)


def compiler() -> str | None:
    """The C++ compiler a build would use (``$CXX``, else g++ or c++ on PATH), or None."""
    return os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")


def _command(out: Path) -> list[str]:
    cxx = compiler()
    if not cxx:
        raise NativeUnavailable("no C++ compiler (g++ or $CXX) on PATH")
    prefix = _prefix()
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen" / "Core").is_file():
        raise NativeUnavailable(f"Eigen headers not found in {eigen} (pip install cmeel-eigen)")
    inc, lib = _mujoco_lib()
    return [cxx, *FLAGS, *DEFINES, f"-I{inc}", f"-I{prefix / 'include'}", f"-I{eigen}",
            f"-I{SOURCE.parent}", str(SOURCE), "-o", str(out), str(lib),
            f"-Wl,-rpath,{lib.parent}"]


def sources() -> list[Path]:
    """The files compiled into the library: ``hystep.cpp`` and what it includes from its
    folder (``hystep.h``, the closed loop's ``hyloop.cpp``/``hyloop.h``), in a fixed order."""
    here = SOURCE.parent
    return [SOURCE, HEADER, *sorted(p for p in (*here.glob("*.cpp"), *here.glob("*.h"))
                                    if p not in (SOURCE, HEADER))]


def library_path() -> Path:
    """The cached library for this source, these versions and this compiler (not built)."""
    cmd = _command(Path("OUT"))
    try:
        ver = subprocess.run([cmd[0], "--version"], capture_output=True, text=True,
                             timeout=30).stdout
    except OSError as e:
        raise NativeUnavailable(f"compiler {cmd[0]} does not run: {e}") from None
    h = hashlib.sha256()
    for part in (*(f.read_bytes() for f in sources()), mujoco.__version__.encode(),
                 pin.__version__.encode(), ver.encode(), " ".join(cmd).encode(),
                 sys.platform.encode()):
        h.update(part)
        h.update(b"\0")
    return cache_dir() / f"hystep-{h.hexdigest()[:16]}.so"


class _Ticker:
    """Elapsed-time progress on stderr while the compiler runs: one line rewritten in place
    on a terminal, else a line every ``every`` seconds (logs stay readable)."""

    def __init__(self, what: str, every: float = 15.0) -> None:
        self.what, self.every = what, every
        self.t0 = time.monotonic()
        self.tty = sys.stderr.isatty()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        period = 1.0 if self.tty else self.every
        while not self._stop.wait(period):
            el = time.monotonic() - self.t0
            end = "\r" if self.tty else "\n"
            print(f"hyforce-mj: {self.what} ... {el:.0f} s", end=end, file=sys.stderr, flush=True)

    def __enter__(self) -> _Ticker:
        print(f"hyforce-mj: {self.what} (once per install; ~35 s, ~1.6 GB of compiler memory)",
              file=sys.stderr, flush=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        el = time.monotonic() - self.t0
        state = "done" if exc[0] is None else "failed"
        pad = " " * 20 if self.tty else ""
        print(f"hyforce-mj: {self.what}: {state} in {el:.1f} s{pad}", file=sys.stderr, flush=True)


def build(quiet: bool = False) -> Path:
    """Compile (once, under a file lock) and return the library's path."""
    try:
        import fcntl
    except ImportError:
        raise NativeUnavailable("needs a POSIX system (fcntl)") from None
    path = library_path()
    if path.is_file():
        return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise NativeUnavailable(f"cache folder {path.parent} not writable ({e}); "
                                "set HYFORCE_CACHE") from None
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.is_file():  # built by a concurrent process meanwhile
            return path
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".so.tmp")
        os.close(fd)
        try:
            ticker = _Ticker("compiling the native arm step") if not quiet else None
            with ticker or contextlib.nullcontext():
                r = subprocess.run(_command(Path(tmp)), capture_output=True, text=True)
                if r.returncode != 0:
                    err = [ln for ln in r.stderr.splitlines() if "error" in ln][:1] \
                        or [r.stderr[-300:]]
                    raise NativeUnavailable(f"compilation failed: {' '.join(err).strip()}")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return path


_LIB: ctypes.CDLL | None = None


def load() -> ctypes.CDLL:
    """The loaded library (built if needed), checked against ``hystep.h`` (ABI version and
    layout) and bound to :data:`abi.PROTOTYPES`; raises :class:`NativeUnavailable`."""
    global _LIB
    if _LIB is None:
        path = build()
        ident = {k: abi.PROTOTYPES[k] for k in ("hy_abi_version", "hy_layout")}
        try:
            lib = ctypes.CDLL(str(path))
            abi.bind(lib, ident)
        except OSError as e:
            raise NativeUnavailable(f"cannot load {path}: {e}") from None
        lay = abi.layout()
        if lib.hy_abi_version() != lay.abi or lib.hy_layout().decode() != lay.signature():
            raise NativeUnavailable(f"{path} does not match {HEADER.name} (ABI "
                                    f"{lib.hy_abi_version()} vs {lay.abi}); delete it to rebuild")
        abi.bind(lib, abi.PROTOTYPES)
        _LIB = lib
    return _LIB
