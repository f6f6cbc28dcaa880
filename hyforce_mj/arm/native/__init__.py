"""Compiled arm physics step (``hystep.cpp``): the OSC and ``ArmPlant.step`` loop in C++.

The arm's per-physics-step work is ~10 µs of MuJoCo and Pinocchio arithmetic reached, from
Python, through ~60 binding calls of ~0.5 µs each. ``hystep.cpp`` runs the same operations in the
same order (same ``mju_*`` routines; Pinocchio's C++ algorithms instead of its bindings) for a
whole control period per call. The Python implementation (:mod:`hyforce_mj.arm.osc`,
``ArmPlant.step``) stays the reference; ``tests/test_arm_native.py`` holds the two together.

Build: on first use, ``g++ -O2`` (``$CXX`` if set; no ``-march``/fast-math, so results do not
depend on the CPU) against the *installed* MuJoCo headers (``mujoco/include``), Pinocchio, Boost
and Eigen headers (``cmeel.prefix/include``, from the ``pin`` and ``cmeel-eigen`` wheels), linked
to the ``libmujoco`` that the ``mujoco`` package loads. The library is cached in
``$HYFORCE_CACHE`` (default ``$XDG_CACHE_HOME/hyforce-mj`` or ``~/.cache/hyforce-mj``) under a
key hashing the source, both versions, the compiler and the flags: ~30 s and ~1.6 GB once, then
a ``dlopen``. Concurrent first uses (sweep workers) wait on one file lock.

``HYFORCE_NATIVE``: ``auto`` (default: native if it builds, else the Python loop with one
warning), ``0`` (always Python), ``1`` (native or an error).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import weakref
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from hyforce_mj.errors import InputError

SOURCE = Path(__file__).with_name("hystep.cpp")
DEFINES = ("-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")
FLAGS = ("-O2", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden",
         "-fvisibility-inlines-hidden")
_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}

# output buffer layout (hystep.cpp's enum Out)
O_P, O_TWIST, O_CONTACT, O_AREF, O_G0, O_GU, O_DENOM, O_X1, O_X2 = 0, 3, 9, 10, 11, 12, 13, 14, 15
O_DRIFT_T, O_DRIFT_R, O_F_ERR, O_F_APPLIED, O_SATURATED, O_OTHER, O_STEPS, O_PEAK = range(16, 24)


class NativeUnavailable(RuntimeError):
    """The compiled step cannot be built or does not support this model (message says why)."""


def mode() -> str:
    """``HYFORCE_NATIVE``: "auto", "0" or "1" (also off/false/no, on/true/yes)."""
    raw = os.environ.get("HYFORCE_NATIVE", "auto")
    v = raw.strip().lower()
    v = {"": "auto", "off": "0", "false": "0", "no": "0", "on": "1", "true": "1",
         "yes": "1"}.get(v, v)
    if v not in ("auto", "0", "1"):
        raise InputError("HYFORCE_NATIVE", f"must be auto, 0 or 1, got {raw!r}")
    return v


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


def _command(out: Path) -> list[str]:
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if not cxx:
        raise NativeUnavailable("no C++ compiler (g++ or $CXX) on PATH")
    prefix = _prefix()
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen" / "Core").is_file():
        raise NativeUnavailable(f"Eigen headers not found in {eigen} (pip install cmeel-eigen)")
    inc, lib = _mujoco_lib()
    return [cxx, *FLAGS, *DEFINES, f"-I{inc}", f"-I{prefix / 'include'}", f"-I{eigen}",
            str(SOURCE), "-o", str(out), str(lib), f"-Wl,-rpath,{lib.parent}"]


def library_path() -> Path:
    """The cached library for this source, these versions and this compiler (not built)."""
    cmd = _command(Path("OUT"))
    try:
        ver = subprocess.run([cmd[0], "--version"], capture_output=True, text=True,
                             timeout=30).stdout
    except OSError as e:
        raise NativeUnavailable(f"compiler {cmd[0]} does not run: {e}") from None
    h = hashlib.sha256()
    for part in (SOURCE.read_bytes(), mujoco.__version__.encode(), pin.__version__.encode(),
                 ver.encode(), " ".join(cmd).encode(), sys.platform.encode()):
        h.update(part)
        h.update(b"\0")
    return cache_dir() / f"hystep-{h.hexdigest()[:16]}.so"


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
        if not quiet:
            print("hyforce-mj: compiling the native arm step once (~30 s) ...", file=sys.stderr,
                  flush=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".so.tmp")
        os.close(fd)
        try:
            r = subprocess.run(_command(Path(tmp)), capture_output=True, text=True)
            if r.returncode != 0:
                err = [ln for ln in r.stderr.splitlines() if "error" in ln][:1] or r.stderr[-300:]
                raise NativeUnavailable(f"compilation failed: {' '.join(err).strip()}")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return path


_LIB: ctypes.CDLL | None = None
_WARNED = False


def load() -> ctypes.CDLL:
    """The loaded library (built if needed); raises :class:`NativeUnavailable`."""
    global _LIB
    if _LIB is None:
        path = build()
        try:
            lib = ctypes.CDLL(str(path))
            lib.hy_create, lib.hy_step  # noqa: B018  (all symbols present)
        except (OSError, AttributeError) as e:
            raise NativeUnavailable(f"cannot load {path}: {e}") from None
        vp, dp, ip, d, i = (ctypes.c_void_p, ctypes.POINTER(ctypes.c_double),
                            ctypes.POINTER(ctypes.c_int), ctypes.c_double, ctypes.c_int)
        lib.hy_create.restype = vp
        lib.hy_create.argtypes = [vp, vp, i, ip, ip, dp, dp, i, dp, dp, i, i, d, d, dp, dp, dp,
                                  dp, dp, dp, dp, dp, dp, d, dp, d, dp]
        lib.hy_destroy.argtypes = [vp]
        lib.hy_sync.argtypes = [vp]
        lib.hy_compute.argtypes = [vp]
        lib.hy_step.argtypes = [vp, d, i]
        lib.hy_step.restype = i
        lib.hy_terms.argtypes = [vp, dp, dp, dp, dp, dp, dp]
        lib.hy_floor.argtypes = [vp, i]
        _LIB = lib
    return _LIB


def _dp(a: np.ndarray) -> Any:
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _c(a: Any) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


class NativeStep:
    """The compiled step bound to one arm world and OSC (after ``OSC.set_reference``).

    :attr:`out` is the shared output buffer (layout ``O_*``): tip position, twist, contact
    scalars of ``f = max(0, (aref - g0 - gu u) / denom)``, metrics and counters.
    """

    def __init__(self, world: Any, osc: Any, np_min: float) -> None:
        lib = load()
        pm = world.pin_model
        nj = pm.njoints - 1
        axes = []
        for i in range(1, nj + 1):
            name = pm.joints[i].shortname()
            if name not in _AXES:
                raise NativeUnavailable(f"joint {pm.names[i]} is a {name}; supported: RX, RY, RZ")
            axes.append(_AXES[name])
        if np.any(np.asarray(pm.armature) != 0.0):
            raise NativeUnavailable("models with armature are not supported")
        place = np.concatenate([np.concatenate([pm.jointPlacements[i].rotation.ravel(),
                                                pm.jointPlacements[i].translation])
                                for i in range(1, nj + 1)])
        inert = np.concatenate([np.concatenate([[pm.inertias[i].mass], pm.inertias[i].lever,
                                                pm.inertias[i].inertia.ravel()])
                                for i in range(1, nj + 1)])
        fr = pm.frames[world.tip_frame]
        fplace = _c(np.concatenate([fr.placement.rotation.ravel(), fr.placement.translation]))
        parents = (ctypes.c_int * nj)(*[int(pm.parents[i]) for i in range(1, nj + 1)])
        axis = (ctypes.c_int * nj)(*axes)
        self.nv = nv = world.nv
        self.out = np.zeros(O_PEAK + nv)
        keep = [_c(place), _c(inert), fplace, _c(pm.gravity.linear), _c(osc.e6), _c(osc._e6m),
                _c(osc.p_t), _c(osc._gain), _c(osc.p_ref), _c(osc.r_ref), _c(osc.q_post),
                _c(world.tau_limit), _c(world.plate_normal), _c(world.plate_point)]
        pl, ine, fp, g, e6, e6m, pt, gain, pref, rref, qpost, lim, nrm, ppt = keep
        h = lib.hy_create(world.mj_model._address, world.mj_data._address, nj, parents, axis,
                          _dp(pl), _dp(ine), int(fr.parentJoint), _dp(fp), _dp(g),
                          int(osc.shaped), int(osc.redundant), osc.kq, osc.dq, _dp(e6), _dp(e6m),
                          _dp(pt), _dp(gain), _dp(pref), _dp(rref), _dp(qpost), _dp(lim),
                          _dp(nrm), float(np_min), _dp(ppt), float(world.tip_radius),
                          _dp(self.out))
        if not h:
            raise NativeUnavailable("the compiled step refused this model")
        self._lib, self._h, self._world = lib, h, world  # world keeps MjModel/MjData alive
        self._finalizer = weakref.finalize(self, lib.hy_destroy, h)
        self.p = self.out[O_P:O_P + 3]
        self.twist = self.out[O_TWIST:O_TWIST + 6]
        self.peak = self.out[O_PEAK:]
        self._scalars = self.out[O_CONTACT:O_X2 + 1]
        self.step = lambda u, n, _f=lib.hy_step, _h=h: _f(_h, u, n)  # 0 ok, 1 diverged
        self.sync()
        self._self_check(world, osc)

    def _self_check(self, world: Any, osc: Any) -> None:
        """Refuse (NativeUnavailable) a build that disagrees with the Python reference at the
        start state: tip pose and twist, contact force at u = 0, M^-1, h and J."""
        pm, pd, q, v = world.pin_model, world.pin_data, osc.q, osc.v
        t = self.terms(q, v)
        checks = {
            "p": (self.p, osc.p), "twist": (self.twist, osc.twist),
            "force": (np.array([self.force(0.0)]), np.array([osc.force(0.0)])),
            "minv": (t["minv"], pin.computeMinverse(pm, pd, q)),
            "bias": (t["bias"], pin.nonLinearEffects(pm, pd, q, v)),
            "jac": (t["jac"], pin.computeFrameJacobian(pm, pd, q, world.tip_frame,
                                                       pin.LOCAL_WORLD_ALIGNED)),
        }
        osc.prepare()  # the calls above moved Pinocchio's data; restore the start state's
        for name, (a, b) in checks.items():
            err = float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))), 1e-12)
            if not err <= 1e-9:
                raise NativeUnavailable(f"self-check failed: {name} differs from the Python "
                                        f"reference by {err:.1e} (relative)")

    def sync(self) -> None:
        """Recompute everything at MuJoCo's current state (after ``mj_step1``)."""
        self._lib.hy_sync(self._h)

    def compute(self) -> None:
        """Finish the current state's terms (only needed after a divergence)."""
        self._lib.hy_compute(self._h)

    def force(self, u: float) -> float:
        """MuJoCo's contact force [N] at this state under command u (see ``OSC.force``)."""
        return self.normal_state(u)[2]

    def normal_state(self, u: float) -> tuple[float, float, float]:
        """x1 [m], x2 [m/s] and the contact force f [N] under command u, in one read."""
        c, aref, g0, gu, den, x1, x2 = self._scalars.tolist()
        return x1, x2, (max(0.0, (aref - g0 - gu * u) / den) if c != 0.0 else 0.0)

    def floor(self, n: int) -> None:
        """n x (mj_step2, mj_step1, the step's Pinocchio calls) in C++: the compiled floor."""
        self._lib.hy_floor(self._h, n)

    def terms(self, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
        """M^-1, h = C v + g, tip Jacobian (LOCAL_WORLD_ALIGNED) and pose at (q, v) [SI]."""
        n = self.nv
        res = {"minv": np.zeros((n, n)), "bias": np.zeros(n), "jac": np.zeros((6, n)),
               "pose": np.zeros(12)}
        self._lib.hy_terms(self._h, _dp(_c(q)), _dp(_c(v)), *(_dp(a) for a in res.values()))
        return res


def attach(world: Any, osc: Any, np_min: float) -> NativeStep | None:
    """A :class:`NativeStep`, or None for the Python loop (per ``HYFORCE_NATIVE``)."""
    global _WARNED
    m = mode()
    if m == "0":
        return None
    try:
        return NativeStep(world, osc, np_min)
    except NativeUnavailable as e:
        if m == "1":
            raise
        if not _WARNED:
            print(f"hyforce-mj: native arm step unavailable ({e}); using the Python loop",
                  file=sys.stderr)
            _WARNED = True
        return None
