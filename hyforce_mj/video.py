"""``hyforce video``: an H.264 film of a scenario (offscreen MuJoCo, EGL), with an overlay.

Frames: ``N = round(duration * fps)`` frames, frame k shows the state at ``t_k = k / fps`` [s]
of *simulated* time (t = 0 included, t = duration not), so the film lasts exactly
``duration`` s at ``fps``. Arm scenarios (``plant.kind = "arm"``) film the MuJoCo arm, rendered
from the run's observer hook at the first control sample with ``t >= t_k``. Reduced scenarios
film a 1-D scene built here (a block on a slide joint above a soft pad on a plate; the pad
compresses by the penetration and turns orange with the force), placed from ``x1(t)`` of the
run's trajectory; lengths are magnified (the overlay states the factor).

Overlay (Pillow): mode badge (POSITION blue / FORCE red, as in plots.MODE_COLOURS), time, and
a strip chart of the measured force f_m [N] against f_d, gamma1, gamma2.
The file appears whole or not at all (temporary name in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .errors import InputError  # noqa: E402
from .scenario import Scenario, load  # noqa: E402

MIN_SIZE, MAX_SIZE = 16, 4096


@dataclass(frozen=True, slots=True)
class Preset:
    """Render quality: scene flags and the offscreen multisample count."""

    shadow: bool
    reflection: bool
    skybox: bool
    offsamples: int


PRESETS: dict[str, Preset] = {
    "fast": Preset(shadow=False, reflection=False, skybox=False, offsamples=4),
    "pretty": Preset(shadow=True, reflection=True, skybox=True, offsamples=8),
}


@dataclass(frozen=True, slots=True)
class VideoOptions:
    """What to film. ``duration`` [s] None = the scenario's run.duration."""

    preset: str = "fast"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    duration: float | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise InputError("--preset", f"must be one of {', '.join(PRESETS)}, got {self.preset!r}")
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not MIN_SIZE <= v <= MAX_SIZE:
                raise InputError(f"--{name}", f"must be an integer in [{MIN_SIZE}, {MAX_SIZE}] "
                                              f"pixels, got {v!r}")
            if v % 2:
                raise InputError(f"--{name}", f"must be even (H.264 yuv420p), got {v}")
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise InputError("--fps", f"must be in (0, 240] frames/s, got {self.fps!r}")
        d = self.duration
        if d is not None and not (isinstance(d, int | float) and math.isfinite(d) and d > 0):
            raise InputError("--duration", f"must be > 0 s, got {d!r}")


@dataclass
class VideoResult:
    """What was written and how fast. ``render_fps``: frames per second of wall time spent
    in render + overlay + encode (the simulation excluded); ``total_s``: whole call [s]."""

    path: Path
    frames: int
    width: int
    height: int
    fps: float
    duration: float
    plant: str
    render_fps: float
    total_s: float
    switch_times: list[float] = field(default_factory=list)


def apply_preset(model: mujoco.MjModel, width: int, height: int, preset: Preset) -> None:
    """Offscreen buffer >= frame size and the preset's sample count (before the Renderer)."""
    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    model.vis.quality.offsamples = preset.offsamples


def make_renderer(model: mujoco.MjModel, width: int, height: int, preset: Preset) -> mujoco.Renderer:
    apply_preset(model, width, height, preset)
    r = mujoco.Renderer(model, height, width)
    for flag, on in ((mujoco.mjtRndFlag.mjRND_SHADOW, preset.shadow),
                     (mujoco.mjtRndFlag.mjRND_REFLECTION, preset.reflection),
                     (mujoco.mjtRndFlag.mjRND_SKYBOX, preset.skybox)):
        r.scene.flags[flag] = int(on)
    return r


class FrameSink:
    """Renders, decorates and encodes frames into a temporary file; ``commit`` renames it."""

    def __init__(self, out: Path, opts: VideoOptions, model: mujoco.MjModel, data: mujoco.MjData,
                 cam: mujoco.MjvCamera, overlay: Overlay, n_frames: int, progress: bool) -> None:
        import imageio.v2 as iio
        from tqdm import tqdm

        self.out, self.opts, self.model, self.data, self.cam = out, opts, model, data, cam
        self.overlay, self.n = overlay, n_frames
        self.tmp = out.with_name(f".{out.stem}.partial-{os.getpid()}{out.suffix}")
        self.renderer = make_renderer(model, opts.width, opts.height, PRESETS[opts.preset])
        self.writer = iio.get_writer(self.tmp, format="FFMPEG", codec="libx264", fps=opts.fps,
                                     quality=7, macro_block_size=1, pixelformat="yuv420p",
                                     ffmpeg_log_level="error")
        self.bar = tqdm(total=n_frames, unit="frame", file=sys.stderr, disable=not progress,
                        desc=f"video {out.name}")
        self.count, self.busy = 0, 0.0

    def frame(self, t: float, q: int, fm: float) -> None:
        """Render the current ``data`` with the overlay for time t [s], mode q, force fm [N]."""
        t0 = time.perf_counter()
        self.renderer.update_scene(self.data, self.cam)
        img = self.renderer.render()
        self.last = self.overlay.draw(img, t, q, fm)
        self.writer.append_data(self.last)
        self.busy += time.perf_counter() - t0
        self.count += 1
        self.bar.update(1)

    def close(self, ok: bool) -> None:
        self.bar.close()
        try:
            self.writer.close()
        finally:
            self.renderer.close()
            if ok:
                os.replace(self.tmp, self.out)
            else:
                self.tmp.unlink(missing_ok=True)


def _load(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if not Path(scenario).is_file():
        raise InputError("scenario", f"no such file: {scenario}")
    return load(scenario)


def _out_path(out: str | Path) -> Path:
    p = Path(out)
    if p.suffix.lower() != ".mp4":
        raise InputError("--out", f"must end in .mp4, got {str(out)!r}")
    if p.is_dir():
        raise InputError("--out", f"is a folder: {p}")
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def export(scenario: str | Path | Scenario, out: str | Path, opts: VideoOptions | None = None,
           progress: bool = False) -> VideoResult:
    """Run ``scenario`` and write its film to ``out`` (.mp4); see the module docstring."""
    from .run import run

    t_start = time.perf_counter()
    opts = opts or VideoOptions()
    sc = _load(scenario)
    path = _out_path(out)
    if opts.duration is not None:
        sc = sc.with_values(run={"duration": float(opts.duration)})
    duration = sc.run.duration
    n = max(1, round(duration * opts.fps))
    overlay = Overlay(sc, opts.width, opts.height, duration)
    sink: FrameSink | None = None
    ok = False
    try:
        if sc.plant.kind == "arm":
            model = arm_render_model(sc.arm)
            data = mujoco.MjData(model)
            state = {"k": 0, "sink": None}

            def observer(plant: Any, t: float, q: int, y: Any, u: float) -> None:
                nonlocal sink
                if sink is None:  # the camera needs the plant's world (plate frame)
                    sink = FrameSink(path, opts, model, data, arm_camera(plant.world), overlay, n,
                                     progress)
                while state["k"] < n and t >= state["k"] / opts.fps - 1e-9:
                    data.qpos[:] = plant.world.mj_data.qpos
                    mujoco.mj_kinematics(model, data)
                    overlay.tint_plate(model, y.fc)
                    sink.frame(t, q, y.fc)
                    state["k"] += 1

            res = run(sc, observer=observer)
        else:
            res = run(sc)
            d = res.solution.data
            model, scale = reduced_model(d)
            data = mujoco.MjData(model)
            overlay.note = f"1-D view, lengths x{scale * 1e3:.3g} (1 mm shown as {scale * 1e3:.3g} mm)"
            sink = FrameSink(path, opts, model, data, reduced_camera(), overlay, n, progress)
            t_col = d[:, 0]
            for k in range(n):
                tk = k / opts.fps
                i = max(0, int(np.searchsorted(t_col, tk + 1e-12, side="right")) - 1)
                x1 = float(np.interp(tk, t_col, d[:, 2]))
                set_reduced_state(model, data, x1, float(d[i, 4]), float(sc.controller.fd), scale)
                sink.frame(tk, int(d[i, 6]), float(d[i, 5]))
        assert sink is not None
        while sink.count < n:  # a run that ended early: hold its last frame
            sink.writer.append_data(sink.last)
            sink.count += 1
        ok = True
    finally:
        if sink is not None:
            sink.close(ok)
    return VideoResult(path, sink.count, opts.width, opts.height, opts.fps, duration, res.plant,
                       sink.count / max(sink.busy, 1e-9), time.perf_counter() - t_start,
                       [jp.t for jp in res.solution.jumps])


def bare_fps(model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera, opts: VideoOptions,
             frames: int = 60) -> float:
    """Frames/s of a bare ``update_scene + render`` loop on the same scene, size and preset."""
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
    opts = opts or VideoOptions()
    sc = _load(scenario)
    res = export(sc, out, opts)
    if sc.plant.kind == "arm":
        from .arm.plant import ArmPlant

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


# ----------------------------------------------------------------------------- CLI
def _int(name: str):
    def conv(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise InputError(f"--{name}", f"must be an integer, got {text!r}") from None
    return conv


def _float(name: str):
    def conv(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise InputError(f"--{name}", f"must be a number, got {text!r}") from None
    return conv


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``hyforce video``."""
    p = subparsers.add_parser("video", help="film a scenario (MP4, H.264, offscreen MuJoCo)")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", required=True, help="output FILE.mp4 (written atomically)")
    p.add_argument("--preset", default="fast", help="fast (no shadows/reflections/skybox) | pretty")
    p.add_argument("--width", type=_int("width"), default=640, help="frame width [px]")
    p.add_argument("--height", type=_int("height"), default=480, help="frame height [px]")
    p.add_argument("--fps", type=_float("fps"), default=30.0, help="frames per simulated second")
    p.add_argument("--duration", type=_float("duration"), default=None,
                   help="simulated time to film [s] (default run.duration)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_video)
    return p


def cmd_video(a: argparse.Namespace) -> int:
    opts = VideoOptions(a.preset, a.width, a.height, a.fps, a.duration)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:  # killed: clean up the temporary file
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    r = export(a.scenario, a.out, opts, progress=not a.no_progress)
    print(f"{r.path}: {r.frames} frames {r.width}x{r.height} at {r.fps:g} fps ({r.duration:g} s, "
          f"{r.plant} plant); render {r.render_fps:.1f} frames/s, total {r.total_s:.1f} s")
    return 0
