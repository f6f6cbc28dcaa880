"""Built arm worlds reused within a study: cases that differ only in the start, the gains,
the seed, the noise or the surface's ``ke``, ``be`` reset the MuJoCo/Pinocchio world a worker
already built instead of compiling the URDF and the scene again (~0.1-0.3 s per case).

A world is keyed by what :func:`hyforce_mj.arm.model.build_world` reads: the whole
``[arm]`` section (``ArmConfig``: robot, plate, tip, timestep, every gain of the inner loop),
``environment.mu`` (the contact's condim and friction) and the wrist sensor
(``sensor.source = "wrist"``). Any of those changing forces a rebuild; nothing else does.
Reset means ``mj_resetData`` (MuJoCo's data as a fresh ``MjData``: time 0, ``qpos0``, no
warm start) and a new Pinocchio ``Data``; ``ArmPlant`` then sets the plate's contact
parameters (:func:`hyforce_mj.arm.contact.set_plate_contact` writes every field it owns, so a
world another ``ke``, ``be`` or a surface step left behind is made new) and places the arm, as
for a built one. ``tests/test_arm_worlds.py`` holds a reused world to a fresh one, bit for bit.

Reuse is on only inside :func:`shared_worlds` (:mod:`hyforce_mj.sim.reuse`; the study
executor's tasks,
:mod:`hyforce_mj.studies.executor`), per thread: a script holding two plants at once never
shares a world. ``HYFORCE_REUSE_WORLDS=0`` turns it off (every case builds its world, the
code path before reuse existed; the benchmarks' baseline)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from hyforce_mj.sim.reuse import enabled, shared_worlds

if TYPE_CHECKING:
    from hyforce_mj.arm.model import World

__all__ = ["KEEP", "clear", "counts", "enabled", "shared_worlds", "world_for"]

KEEP = 4  #: worlds kept per thread (least recently used dropped)
_LOCAL = threading.local()


def _state() -> Any:
    st = _LOCAL
    if not hasattr(st, "cache"):
        st.cache = OrderedDict()
        st.built = st.reused = 0
    return st


def clear() -> None:
    """Drop this thread's cached worlds."""
    _state().cache.clear()


def counts() -> tuple[int, int]:
    """``(built, reused)`` worlds of this thread through :func:`world_for` so far."""
    st = _state()
    return st.built, st.reused


def world_for(config: Any, mu: float = 0.0, wrist: bool = False) -> World:
    """:func:`build_world`'s world for ``(config, mu, wrist)``: inside :func:`shared_worlds` a
    cached one reset (see the module docstring), else a new one."""
    import mujoco

    from hyforce_mj.arm.model import build_world

    st = _state()
    if not enabled():
        return build_world(config, mu, wrist)
    key = (config, float(mu), bool(wrist))
    w = st.cache.get(key)
    if w is None:
        w = build_world(config, mu, wrist)
        st.cache[key] = w
        while len(st.cache) > KEEP:
            st.cache.popitem(last=False)
        st.built += 1
        return w
    st.cache.move_to_end(key)
    st.reused += 1
    mujoco.mj_resetData(w.mj_model, w.mj_data)
    fresh = replace(w, pin_data=w.pin_model.createData())
    st.cache[key] = fresh
    return fresh
