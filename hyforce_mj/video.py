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
import queue
import signal
import sys
import threading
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


# ----------------------------------------------------------------------------- scenes
PAD = 0.08  #: reduced scene: uncompressed pad thickness [m]
_SKY = dict(rgb1=[0.62, 0.76, 0.92], rgb2=[0.1, 0.12, 0.2], width=256, height=256)
_GRID = dict(rgb1=[0.82, 0.82, 0.8], rgb2=[0.62, 0.62, 0.6], width=256, height=256)
_REDUCED_XML = f"""<mujoco><visual><headlight ambient=".35 .35 .35" diffuse=".45 .45 .45"/></visual>
<asset><texture name="sky" type="skybox" builtin="gradient" rgb1=".62 .76 .92" rgb2=".1 .12 .2"
 width="256" height="256"/><texture name="grid" type="2d" builtin="checker" rgb1=".82 .82 .8"
 rgb2=".62 .62 .6" width="256" height="256"/>
<material name="floor" texture="grid" texrepeat="10 10" reflectance=".25"/></asset>
<worldbody><light pos=".4 -.6 1.2" dir="-.4 .6 -1.2" diffuse=".6 .6 .6" castshadow="true"/>
<geom name="floor" type="plane" size="3 3 .01" pos="0 0 {-PAD - 0.04}" material="floor"/>
<geom name="plate" type="box" size=".25 .2 .02" pos="0 0 {-PAD - 0.02}" rgba=".35 .45 .6 1"/>
<geom name="pad" type="box" size=".08 .08 {PAD / 2}" pos="0 0 {-PAD / 2}" rgba=".55 .75 .9 1"/>
<body name="tool"><joint name="x1" type="slide" axis="0 0 -1"/>
<geom type="box" size=".04 .04 .04" pos="0 0 .04" rgba=".85 .2 .15 1"/>
<geom type="cylinder" size=".012 .3" pos="0 0 .38" rgba=".7 .7 .72 1"/></body></worldbody></mujoco>"""


def reduced_model(data: np.ndarray) -> tuple[mujoco.MjModel, float]:
    """The 1-D scene and its length scale [m shown per mm] (largest |x1| shown as 6 cm)."""
    reach = float(np.max(np.abs(data[:, 2]))) if len(data) else 1.0
    return mujoco.MjModel.from_xml_string(_REDUCED_XML), 0.06 / max(reach, 1e-3)


def _force_rgba(fc: float, fd: float) -> list[float]:
    w = min(max(fc / fd, 0.0), 1.5) / 1.5 if fd > 0 else 0.0
    a, b = np.array([0.55, 0.75, 0.9]), np.array([1.0, 0.5, 0.08])
    return [*((1 - w) * a + w * b), 1.0]


def set_reduced_state(model: mujoco.MjModel, data: mujoco.MjData, x1: float, fc: float, fd: float,
                      scale: float) -> None:
    """Block at penetration x1 [mm] (scaled), pad compressed by it, pad colour from fc/fd."""
    data.qpos[0] = x1 * scale
    g = model.geom("pad").id
    half = 0.5 * (PAD - max(x1, 0.0) * scale)
    model.geom_size[g, 2] = half
    model.geom_pos[g, 2] = -PAD + half
    model.geom_rgba[g] = _force_rgba(fc, fd)
    mujoco.mj_kinematics(model, data)


def reduced_camera() -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.09, 0.0, -0.03)
    cam.distance, cam.azimuth, cam.elevation = 0.55, 90.0, -12.0
    return cam


def arm_render_model(config: Any) -> mujoco.MjModel:
    """The arm scene of ``arm.model.mj_spec`` plus floor, skybox and a plate pedestal (visual
    only, no joints: qpos is the plant's)."""
    from .arm.model import PLATE_HALF_SIZE, mj_spec

    spec = mj_spec(config)
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, **_SKY)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, **_GRID)
    mat = spec.add_material(name="floor", texrepeat=[12, 12], reflectance=0.2)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    wb = spec.worldbody
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.01], material="floor",
                contype=0, conaffinity=0)
    p = np.asarray(config.plate_point, dtype=float) / 1000.0
    n = np.asarray(config.plate_normal, dtype=float)
    top = float((p - n * 2 * PLATE_HALF_SIZE[2])[2])
    if top > 0.05:
        wb.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.06, 0.06, top / 2],
                    pos=[p[0], p[1], top / 2], rgba=[0.3, 0.3, 0.33, 1], contype=0, conaffinity=0)
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    return spec.compile()


def arm_camera(world: Any, distance: float = 0.7) -> mujoco.MjvCamera:
    """Free camera on the plate point, looking along the plate (a tangent, tipped 10 deg down
    within the plate plane; at least 10 deg down), from the side of the base-to-plate line."""
    n, p = world.plate_normal, world.plate_point
    z = np.array([0.0, 0.0, 1.0])
    h = np.array([p[0], p[1], 0.0])
    h = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-6 else np.array([1.0, 0.0, 0.0])
    side = np.cross(z, h)
    d0 = np.cross(n, z)
    d0 = side if np.linalg.norm(d0) < 1e-6 else d0 / np.linalg.norm(d0)
    d0 = d0 if d0 @ side >= 0 else -d0
    t2 = np.cross(n, d0)
    t2 = t2 if t2[2] <= 0 else -t2
    d = math.cos(math.radians(10)) * d0 + math.sin(math.radians(10)) * t2
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = p + n * 0.05
    cam.distance = distance
    cam.azimuth = math.degrees(math.atan2(d[1], d[0]))
    cam.elevation = min(math.degrees(math.asin(float(np.clip(d[2], -1, 1)))), -10.0)
    return cam


# ----------------------------------------------------------------------------- overlay
MODE_RGB = {0: (31, 119, 180), 1: (214, 39, 40)}  #: tab:blue / tab:red (plots.MODE_COLOURS)
MODE_TEXT = {0: "POSITION", 1: "FORCE"}


def _font(size: int) -> Any:
    """DejaVu Sans (shipped with matplotlib: has the Greek letters), else Pillow's default."""
    from PIL import ImageFont

    try:
        import matplotlib

        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts/ttf/DejaVuSans.ttf"),
                                  size)
    except OSError:
        return ImageFont.load_default(size=size)


class Overlay:
    """Draws the mode badge, time, title and force strip chart into RGB frames."""

    def __init__(self, sc: Scenario, width: int, height: int, duration: float) -> None:
        c = sc.controller
        self.w, self.h, self.duration = width, height, duration
        self.fd = sc.fd
        g = c.gamma if c.gamma is not None else 0.0
        self.g1 = float(c.gamma1 if c.gamma1 is not None else g)
        self.g2 = float(c.gamma2 if c.gamma2 is not None else g)
        self.fmax = 1.4 * max(self.fd, self.g2, 1e-9)
        self.fs = max(9, height // 28)
        self.font = _font(self.fs)
        self.small = _font(max(8, int(self.fs * 0.72)))
        self.title = (f"{sc.name}: {sc.plant.kind} plant, {c.law} law, "
                      f"ke = {sc.environment.ke:g} N/mm, fd = {self.fd:g} N")
        self.note = ""
        self.hist: list[tuple[float, float]] = []
        self.plate_id = -1
        self._static: tuple[Any, tuple[int, int, int, int], str] | None = None
        self._px0, self._px1 = 0, 1

    def badge_box(self) -> tuple[int, int, int, int]:
        """Mode badge (x0, y0, x1, y1) [px]."""
        m = max(4, self.fs // 2)
        return m, m, m + int(7.2 * self.fs), m + int(1.9 * self.fs)

    def badge_probe(self) -> tuple[int, int, int, int]:
        """A text-free patch of the badge (its left margin), for checking its colour."""
        x0, y0, _, y1 = self.badge_box()
        return x0 + 2, y0 + 3, x0 + int(0.9 * self.fs) - 2, y1 - 3

    def chart_box(self) -> tuple[int, int, int, int]:
        m = max(4, self.fs // 2)
        return int(0.5 * self.w), int(0.68 * self.h), self.w - m, self.h - m

    def tint_plate(self, model: mujoco.MjModel, fc: float) -> None:
        """Arm scene: plate colour from the measured force (blue -> orange at 1.5 fd)."""
        if self.plate_id < 0:
            self.plate_id = model.geom("plate").id
        model.geom_rgba[self.plate_id] = _force_rgba(fc, self.fd)

    def draw(self, img: np.ndarray, t: float, q: int, fm: float) -> np.ndarray:
        """The frame with the overlay (t [s], mode q, measured force fm [N])."""
        from PIL import Image, ImageDraw

        self.hist.append((t, fm))
        im = Image.fromarray(img)
        if self._static is None or self._static[2] != self.note:
            self._static = self._static_layer()
        layer, box, _ = self._static
        im.paste(layer, box[:2], layer)
        dr = ImageDraw.Draw(im)
        x0, y0, x1, y1 = self.badge_box()
        dr.rectangle((x0, y0, x1, y1), fill=MODE_RGB[int(q)])
        dr.text((x0 + int(0.9 * self.fs), (y0 + y1) // 2), MODE_TEXT[int(q)], font=self.font,
                fill=(255, 255, 255), anchor="lm")
        dr.text((self.w - x0, y0), f"t = {t:6.3f} s", font=self.font, fill=(255, 255, 255),
                anchor="ra", stroke_width=2, stroke_fill=(0, 0, 0))
        cx0, cy0, _, _ = self.chart_box()
        pts = [(self._px0 + (self._px1 - self._px0) * min(tt / self.duration, 1.0), self._y(f))
               for tt, f in self.hist]
        if len(pts) > 1:
            dr.line(pts, fill=(255, 210, 60), width=2)
        dr.text((cx0 + 4, cy0 + 2), f"measured force fm = {fm:6.2f} N", font=self.small,
                fill=(255, 210, 60))
        return np.asarray(im)

    def _y(self, f: float) -> float:
        _, cy0, _, cy1 = self.chart_box()
        top = cy0 + self.fs + 4
        return cy1 - 4 - (cy1 - 4 - top) * min(max(f / self.fmax, -0.05), 1.05)

    def _static_layer(self) -> tuple[Any, tuple[int, int, int, int], str]:
        """Title, note and chart frame drawn once (RGBA, cropped to its bounding box)."""
        from PIL import Image, ImageDraw

        layer = Image.new("RGBA", (self.w, self.h), (0, 0, 0, 0))
        dr = ImageDraw.Draw(layer)
        x0, _, _, y1 = self.badge_box()
        dr.text((x0, y1 + 4), self.title, font=self.small, fill=(255, 255, 255), stroke_width=1,
                stroke_fill=(0, 0, 0))
        if self.note:
            dr.text((x0, y1 + 6 + self.fs), self.note, font=self.small, fill=(255, 255, 160),
                    stroke_width=1, stroke_fill=(0, 0, 0))
        self._chart(dr)
        box = layer.getbbox() or (0, 0, 1, 1)
        return layer.crop(box), box, self.note

    def _chart(self, dr: Any) -> None:
        cx0, cy0, cx1, cy1 = self.chart_box()
        dr.rectangle((cx0, cy0, cx1, cy1), fill=(20, 22, 28, 255), outline=(160, 160, 160, 255))
        self._px0, self._px1 = cx0 + 4, cx1 - int(2.2 * self.fs)
        for f, col, name in ((self.fd, (60, 200, 60), "fd"), (self.g2, (230, 230, 230), "γ2"),
                             (self.g1, (150, 150, 150), "γ1")):
            yy = self._y(f)
            for xa in range(self._px0, self._px1, 8):  # dashed
                dr.line((xa, yy, min(xa + 4, self._px1), yy), fill=col, width=1)
            dr.text((self._px1 + 3, yy), name, font=self.small, fill=col, anchor="lm")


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
                                     ffmpeg_log_level="error", output_params=["-preset", "veryfast"])
        self.queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=8)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._encode, daemon=True)
        self.thread.start()
        self.bar = tqdm(total=n_frames, unit="frame", file=sys.stderr, disable=not progress,
                        desc=f"video {out.name}")
        self.count, self.busy = 0, 0.0

    def frame(self, t: float, q: int, fm: float) -> None:
        """Render the current ``data`` with the overlay for time t [s], mode q, force fm [N]."""
        t0 = time.perf_counter()
        self.renderer.update_scene(self.data, self.cam)
        img = self.renderer.render()
        self.last = self.overlay.draw(img, t, q, fm)
        self.put(self.last)
        self.busy += time.perf_counter() - t0
        self.count += 1
        self.bar.update(1)

    def put(self, img: np.ndarray) -> None:
        """Queue a frame for the encoder thread (overlaps encoding with rendering)."""
        if self.error is not None:
            raise self.error
        self.queue.put(img)

    def _encode(self) -> None:
        while (img := self.queue.get()) is not None:
            if self.error is None:
                try:
                    self.writer.append_data(img)
                except BaseException as e:  # noqa: BLE001 - re-raised in the render thread
                    self.error = e

    def close(self, ok: bool) -> None:
        self.bar.close()
        self.queue.put(None)
        self.thread.join()
        ok = ok and self.error is None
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
            state = {"k": 0}  # next frame index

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
            overlay.note = f"1-D view (reduced model), lengths magnified x{scale * 1e3:.3g}"
            sink = FrameSink(path, opts, model, data, reduced_camera(), overlay, n, progress)
            t_col = d[:, 0]
            for k in range(n):
                tk = k / opts.fps
                i = max(0, int(np.searchsorted(t_col, tk + 1e-12, side="right")) - 1)
                x1 = float(np.interp(tk, t_col, d[:, 2]))
                set_reduced_state(model, data, x1, float(d[i, 4]), sc.fd, scale)
                sink.frame(tk, int(d[i, 6]), float(d[i, 5]))
        assert sink is not None
        while sink.count < n:  # a run that ended early: hold its last frame
            sink.put(sink.last)
            sink.count += 1
        ok = True
    finally:
        if sink is not None:
            sink.close(ok)
            if ok and sink.error is not None:
                raise InputError("--out", f"encoding failed: {sink.error}")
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
