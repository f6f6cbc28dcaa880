"""Benchmark: a film's export throughput (render + overlay + encode, ``hyforce_mj.viz.video``)
against a bare MuJoCo ``Renderer`` loop on the same scene, size and preset [frames/s]
(``python -m benchmarks.run --only video``: ``video_fps_ratio``)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hyforce_mj.scenario import Scenario, as_scenario
from hyforce_mj.viz.video import VideoOptions, export

if TYPE_CHECKING:
    import mujoco


def bare_fps(model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera, opts: VideoOptions,
             frames: int = 60) -> float:
    """Frames/s of a bare ``update_scene + render`` loop on the same scene, size and preset."""
    from hyforce_mj.viz.scene import PRESETS, make_renderer

    r = make_renderer(model, opts.width, opts.height, PRESETS[opts.preset])
    try:
        r.update_scene(data, cam)
        r.render()  # warm-up (context, textures)
        t0 = time.perf_counter()
        for _ in range(frames):
            r.update_scene(data, cam)
            r.render()
        return frames / (time.perf_counter() - t0)
    finally:
        r.close()


def export_fps(scenario: str | Path | Scenario, out: str | Path, opts: VideoOptions | None = None,
               frames: int = 60) -> dict[str, float]:
    """Benchmark: export throughput (render + overlay + encode) vs the bare render loop [frames/s]
    on the same scene (the scenario's plant) and size. ``ratio`` = export / bare."""
    import mujoco

    from hyforce_mj.viz.scene import arm_camera, arm_render_model, reduced_camera, reduced_model

    opts = opts or VideoOptions()
    sc = as_scenario(scenario)
    res = export(sc, out, opts)
    if sc.plant.kind == "arm":
        from hyforce_mj.arm.plant import ArmPlant

        plant = ArmPlant(sc.arm, ke=sc.environment.ke, be=sc.environment.be, mass=sc.plant.mass,
                         x1=sc.initial.x1, x2=sc.initial.x2)
        model = arm_render_model(sc.arm)
        data = mujoco.MjData(model)
        data.qpos[:] = plant.world.mj_data.qpos
        cam = arm_camera(plant.world)
    else:
        model, _ = reduced_model(np.array([[0.0, 0, sc.initial.x1, 0, 0, 0, 0, 0]]))
        data = mujoco.MjData(model)
        cam = reduced_camera()
    mujoco.mj_kinematics(model, data)
    bare = bare_fps(model, data, cam, opts, frames)
    return {"export_fps": res.render_fps, "bare_fps": bare, "ratio": res.render_fps / bare,
            "frames": float(res.frames), "total_s": res.total_s}
