"""A study's arm cases reuse the worker's built world (arm/worlds.py): a reused world, after
other cases left it at another state, another ke/be and a surface step, gives the same run
bit for bit as a freshly built one; what forces a rebuild; the executor opens the scope."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from hyforce_mj.arm import worlds  # noqa: E402
from hyforce_mj.loop.run import run  # noqa: E402
from hyforce_mj.scenario import as_scenario  # noqa: E402
from hyforce_mj.sim import reuse  # noqa: E402
from hyforce_mj.studies import executor  # noqa: E402

NOMINAL = Path(__file__).resolve().parents[1] / "hyforce_mj" / "scenarios" / "arm_nominal.toml"


def _same(a: object, b: object) -> None:
    assert np.array_equal(a.data, b.data)  # type: ignore[attr-defined]
    assert a.jumps == b.jumps and a.contacts == b.contacts  # type: ignore[attr-defined]
    assert a.arm.to_dict() == b.arm.to_dict()  # type: ignore[attr-defined]


def test_a_reused_world_gives_the_fresh_worlds_run() -> None:
    sc = as_scenario(NOMINAL).replace(run={"duration": 0.8}, environment={"ke": 25.0},
                                      controller={"gamma1": None})
    other = as_scenario(NOMINAL).replace(
        run={"duration": 0.5}, initial={"x1": -0.5}, controller={"gamma1": None},
        environment={"ke": 10.0, "be": 0.2, "step": {"t": 0.2, "ke": 50.0, "be": 0.5}},
        noise={"force_std": 0.3, "sample_time": 0.001, "seed": 3})
    fresh = run(sc)  # outside the scope: a new world
    worlds.clear()
    built0, reused0 = worlds.counts()
    with reuse.shared_worlds():
        run(other)  # builds it, leaves it moved, stiff (the step) and warm-started
        again = run(sc)
    built, reused = worlds.counts()
    assert (built - built0, reused - reused0) == (1, 1)
    _same(fresh, again)
    worlds.clear()


def test_what_forces_a_rebuild(monkeypatch: pytest.MonkeyPatch) -> None:
    """Another [arm] value or environment.mu is another world; HYFORCE_REUSE_WORLDS=0 builds
    every time; outside the scope nothing is cached."""
    sc = as_scenario(NOMINAL).replace(run={"duration": 0.002})
    worlds.clear()
    b0, r0 = worlds.counts()
    with reuse.shared_worlds():
        run(sc)
        run(sc.replace(environment={"mu": 0.3}))
        run(sc.with_values(arm={"tip_radius": 6.0}))
        run(sc.replace(initial={"x1": -2.0}, controller={"kp": 3.0}, noise={"seed": 9}))
        monkeypatch.setenv("HYFORCE_REUSE_WORLDS", "0")
        assert not reuse.enabled()
        run(sc)
    b, r = worlds.counts()
    assert (b - b0, r - r0) == (3, 1)
    assert not reuse.enabled()
    worlds.clear()


def test_the_study_executor_opens_the_scope() -> None:
    (text, _), _ = executor._with_ticks(lambda task: {"on": reuse.enabled()}, 0)
    assert '"on": true' in text.replace(" ", "").replace('"on":true', '"on": true')
    assert not reuse.enabled()
