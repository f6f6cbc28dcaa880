"""``hyforce video``: an H.264 film of a scenario (offscreen MuJoCo, EGL), with an overlay.

Frames: ``N = round(duration * fps)`` frames, frame k shows the state at ``t_k = k / fps`` [s]
of *simulated* time (t = 0 included, t = duration not), so the film lasts exactly
``duration`` s at ``fps``. Arm scenarios (``plant.kind = "arm"``) film the MuJoCo arm, rendered
from the run's observer hook at the first control sample with ``t >= t_k``. Reduced scenarios
film a 1-D scene built here (a block on a slide joint above a soft pad on a plate; the pad
compresses by the penetration and turns orange with the force), placed from ``x1(t)`` of the
run's trajectory; lengths are magnified (the overlay states the factor).

Overlay (Pillow): mode badge (the mode's name in its colour, by name as in the figures:
``plots.mode_colours``, POSITION blue / FORCE red for the built-in laws), time, a strip chart
of the measured force f_m [N] against f_d and the law's force thresholds (gamma1, gamma2 of
the hybrid and threshold laws; each guard "measured force >= c" or "<= c" of an affine law,
in the colour of the mode it jumps to; none for the discontinuous law, which switches on x1)
with a force scale [N] and a time axis [s] (the scale grows when the force passes its top:
no peak is clipped), a
magnified normal-distance gauge (x1 [mm], the surface at 0: the 1 mm approach is invisible at
arm scale), and the key of the plate's colour (the measured force, 0 to 1.5 fd).
The file appears whole or not at all (temporary name in the same folder, then ``os.replace``).

Rendering is offscreen: on a machine without a display set ``MUJOCO_GL=egl`` (or ``osmesa``)
in the environment before mujoco is first imported (the ``hyforce`` command does so itself).
Importing this module does not import mujoco; filming does.
"""

from __future__ import annotations

import math
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, OutputError
from ..io.outfolder import claim_file, record
from ..loop.run import PLANTS, LoopOptions
from ..scenario import Scenario, as_scenario
from ..sim.budget import Estimate, Hint, Limits, estimate_frames, estimate_run
from ..sim.budget import limits as make_limits

if TYPE_CHECKING:
    import mujoco

MIN_SIZE, MAX_SIZE = 16, 4096
PRESET_NAMES = ("fast", "pretty")  #: the keys of ``scene.PRESETS`` (a test holds them equal)


@dataclass(frozen=True, slots=True)
class VideoOptions:
    """What to film. ``duration`` [s] None = the scenario's run.duration."""

    preset: str = "fast"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    duration: float | None = None

    def __post_init__(self) -> None:
        """Refuse bad values naming the field (``video.preset``, ``video.width``, ...)."""
        if self.preset not in PRESET_NAMES:
            raise InputError("video.preset", f"must be one of {', '.join(PRESET_NAMES)}, "
                                             f"got {self.preset!r}")
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not MIN_SIZE <= v <= MAX_SIZE:
                raise InputError(f"video.{name}", f"must be an integer in [{MIN_SIZE}, "
                                                  f"{MAX_SIZE}] pixels, got {v!r}")
            if v % 2:
                raise InputError(f"video.{name}", f"must be even (H.264 yuv420p), got {v}")
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise InputError("video.fps", f"must be in (0, 240] frames/s, got {self.fps!r}")
        d = self.duration
        if d is not None and not (isinstance(d, int | float) and math.isfinite(d) and d > 0):
            raise InputError("video.duration", f"must be > 0 s, got {d!r}")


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
    #: what the validation changed on its own (e.g. bilateral -> unilateral on the arm)
    notes: tuple[str, ...] = ()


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
    """Draws the mode badge, time, title, the force strip chart (numeric force scale [N] and
    time axis [s]; the scale grows, never clips, when the force passes its top), a magnified
    normal-distance gauge (x1 [mm] from the start to the deepest expected penetration, the
    surface at x1 = 0) and the plate-colour key (colour = measured force) into RGB frames."""

    def __init__(self, sc: Scenario, width: int, height: int, duration: float) -> None:
        from matplotlib.colors import to_rgb

        from .plots import force_thresholds, mode_colours

        c = sc.controller
        self.w, self.h, self.duration = width, height, duration
        self.fd = sc.fd
        g = c.gamma if c.gamma is not None else 0.0
        self.g1 = float(c.gamma1 if c.gamma1 is not None else g)
        self.g2 = float(c.gamma2 if c.gamma2 is not None else g)
        names = sc.affine.modes if sc.affine is not None else ("position", "force")
        #: the badge's colour per mode, by name (the figures' colours)
        self.mode_rgbs: list[tuple[int, int, int]] = [
            (round(255 * r), round(255 * g_), round(255 * b))
            for r, g_, b in (to_rgb(col) for col in mode_colours(names))]
        #: the chart's dashed lines (level [N], RGB, label at the right, label on the line):
        #: fd, then the law's force thresholds
        self.lines: list[tuple[float, tuple[int, int, int], str, str]] = [
            (self.fd, (60, 200, 60), "fd", "")]
        if sc.affine is not None:
            self.lines += [(lv, self.mode_rgbs[tq], "", lab)
                           for lv, tq, lab in force_thresholds(sc.affine)]
        elif c.law != "discontinuous":  # it switches on x1: no force threshold
            self.lines += [(self.g2, (230, 230, 230), "γ2", ""), (self.g1, (150, 150, 150), "γ1", "")]
        self.fmax = 1.4 * max(max(lv for lv, *_ in self.lines), 1e-9)
        self.fs = max(9, height // 28)
        self.font = _font(self.fs)
        self.small = _font(max(8, int(self.fs * 0.72)))
        self.title = (f"{sc.name}: {sc.plant.kind} plant, {c.law} law, "
                      f"ke = {sc.environment.ke:g} N/mm, fd = {self.fd:g} N")
        self.note = ""
        self.coloured = "plate"  #: what the force colours: the arm's plate, the 1-D scene's pad
        # the gauge's span [mm]: from the start to 1.6 times the force equilibrium fd/ke
        self.x1_lo = min(float(sc.initial.x1), -1e-3)
        self.x1_hi = 1.6 * max(sc.fd / sc.environment.ke, 1e-6)
        #: an affine law's mode names (the badge shows them), else POSITION / FORCE
        self.modes: tuple[str, ...] | None = sc.affine.modes if sc.affine is not None else None
        self.hist: list[tuple[float, float]] = []
        self.plate_id = -1
        self._static: tuple[Any, tuple[int, int, int, int], tuple[str, float]] | None = None
        self._px0, self._px1 = 0, 1

    def mode_rgb(self, q: int) -> tuple[int, int, int]:
        """The badge's colour of mode ``q`` (by its name; MODE_RGB's by index past the names)."""
        if 0 <= q < len(self.mode_rgbs):
            return self.mode_rgbs[q]
        return MODE_RGB.get(q, (40, 140, 60))

    def mode_text(self, q: int) -> str:
        """The badge's word for mode ``q``."""
        if self.modes is not None and 0 <= q < len(self.modes):
            return self.modes[q].upper()
        return MODE_TEXT.get(q, f"MODE {q}")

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
        return int(0.5 * self.w), int(0.64 * self.h), self.w - m, self.h - m

    def plot_box(self) -> tuple[int, int, int, int]:
        """The chart's plotting area (x0, top, x1, bottom) [px]: inside the tick labels."""
        cx0, cy0, cx1, cy1 = self.chart_box()
        return (cx0 + int(2.6 * self.fs), cy0 + self.fs + 4, cx1 - int(2.2 * self.fs),
                cy1 - int(1.2 * self.fs))

    def gauge_box(self) -> tuple[int, int, int, int]:
        """The normal-distance gauge (x0, y0, x1, y1) [px], bottom left."""
        m = max(4, self.fs // 2)
        _, cy0, _, cy1 = self.chart_box()
        return m, cy0 - int(1.5 * self.fs), m + int(1.6 * self.fs), cy1

    def tint_plate(self, model: mujoco.MjModel, fc: float) -> None:
        """Arm scene: plate colour from the measured force (blue -> orange at 1.5 fd)."""
        from .scene import _force_rgba

        if self.plate_id < 0:
            self.plate_id = model.geom("plate").id
        model.geom_rgba[self.plate_id] = _force_rgba(fc, self.fd)

    def draw(self, img: np.ndarray, t: float, q: int, fm: float,
             x1: float | None = None) -> np.ndarray:
        """The frame with the overlay (t [s], mode q, measured force fm [N], the true
        normal distance x1 [mm] for the gauge: none drawn if None)."""
        from PIL import Image, ImageDraw

        self.hist.append((t, fm))
        if fm > self.fmax / 1.05:  # the scale grows: the peak is never clipped
            self.fmax = 1.25 * fm
        im = Image.fromarray(img)
        if self._static is None or self._static[2] != (self.note, self.fmax):
            self._static = self._static_layer()
        layer, box, _ = self._static
        im.paste(layer, box[:2], layer)
        dr = ImageDraw.Draw(im)
        x0, y0, x1_, y1 = self.badge_box()
        dr.rectangle((x0, y0, x1_, y1), fill=self.mode_rgb(int(q)))
        dr.text((x0 + int(0.9 * self.fs), (y0 + y1) // 2), self.mode_text(int(q)), font=self.font,
                fill=(255, 255, 255), anchor="lm")
        dr.text((self.w - x0, y0), f"t = {t:6.3f} s", font=self.font, fill=(255, 255, 255),
                anchor="ra", stroke_width=2, stroke_fill=(0, 0, 0))
        cx0, cy0, _, _ = self.chart_box()
        pts = [(self._t_px(tt), self._y(f)) for tt, f in self.hist]
        if len(pts) > 1:
            dr.line(pts, fill=(255, 210, 60), width=2)
        dr.text((cx0 + 4, cy0 + 2), f"measured force fm = {fm:6.2f} N (scale: N)", font=self.small,
                fill=(255, 210, 60))
        if x1 is not None:
            self._gauge_marker(dr, x1)
        return np.asarray(im)

    def _t_px(self, t: float) -> float:
        px0, _, px1, _ = self.plot_box()
        return px0 + (px1 - px0) * min(max(t / self.duration, 0.0), 1.0)

    def _y(self, f: float) -> float:
        _, top, _, bottom = self.plot_box()
        return bottom - (bottom - top) * min(max(f / self.fmax, -0.05), 1.0)

    def gauge_y(self, x1: float) -> float:
        """Pixel row of x1 [mm] on the gauge (start at the top, deepest at the bottom)."""
        _, y0, _, y1 = self.gauge_box()
        top, bottom = y0 + self.fs + 2, y1 - self.fs - 2
        w = (min(max(x1, self.x1_lo), self.x1_hi) - self.x1_lo) / (self.x1_hi - self.x1_lo)
        return top + (bottom - top) * w

    def _gauge_marker(self, dr: Any, x1: float) -> None:
        gx0, _, gx1, _ = self.gauge_box()
        y = self.gauge_y(x1)
        dr.rectangle((gx0 + 3, y - 2, gx1 - 3, y + 2), fill=(255, 210, 60))
        label = f"gap {-x1:.3g} mm" if x1 < 0 else f"in {x1:.3g} mm"
        dr.text((gx1 + 4, y), label, font=self.small, fill=(255, 210, 60), anchor="lm",
                stroke_width=1, stroke_fill=(0, 0, 0))

    def _static_layer(self) -> tuple[Any, tuple[int, int, int, int], tuple[str, float]]:
        """Title, notes, chart frame and scales, gauge and colour key, drawn once per scale
        (RGBA, cropped to its bounding box)."""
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
        self._gauge(dr)
        self._colour_key(dr)
        box = layer.getbbox() or (0, 0, 1, 1)
        return layer.crop(box), box, (self.note, self.fmax)

    def _chart(self, dr: Any) -> None:
        cx0, cy0, cx1, cy1 = self.chart_box()
        px0, top, px1, bottom = self.plot_box()
        self._px0, self._px1 = px0, px1
        grey = (160, 160, 160, 255)
        dr.rectangle((cx0, cy0, cx1, cy1), fill=(20, 22, 28, 255), outline=grey)
        dr.line((px0, top, px0, bottom, px1, bottom), fill=grey, width=1)
        for f in _ticks(self.fmax):  # force scale [N]
            yy = self._y(f)
            dr.line((px0 - 3, yy, px0, yy), fill=grey)
            dr.text((px0 - 4, yy), f"{f:g}", font=self.small, fill=grey, anchor="rm")
        ts = _ticks(self.duration)
        for tt in ts:  # time axis [s]
            xx = self._t_px(tt)
            dr.line((xx, bottom, xx, bottom + 3), fill=grey)
            dr.text((xx, bottom + 3), f"{tt:g}{' s' if tt == ts[-1] else ''}", font=self.small,
                    fill=grey, anchor="ma")
        placed: list[tuple[float, float, float]] = []  # guard labels: (row, left, right) [px]
        for f, col, name, on_line in self.lines:
            yy = self._y(f)
            for xa in range(px0, px1, 8):  # dashed
                dr.line((xa, yy, min(xa + 4, px1), yy), fill=col, width=1)
            if name:
                dr.text((px1 + 3, yy), name, font=self.small, fill=col, anchor="lm")
            if on_line:  # an affine guard: "from→to: fc ≥ c N" just above its line
                self._guard_label(dr, on_line, yy, col, placed)

    def _guard_label(self, dr: Any, text: str, yy: float, col: tuple[int, int, int],
                     placed: list[tuple[float, float, float]]) -> None:
        """A guard's label above its line at the chart's left end, else its right end, else
        its short form ("→target" of "from→target: ...") at either end: the first place
        that overlaps no label drawn before; none if every place does."""
        px0, _, px1, _ = self.plot_box()
        short = "→" + text.split("→", 1)[-1].split(":", 1)[0]
        for label in (text, short):
            w = float(dr.textlength(label, font=self.small))
            for left in (px0 + 3.0, px1 - 3.0 - w):
                if left < px0 or any(abs(yy - y) <= 0.8 * self.fs and left < b and left + w > a
                                     for y, a, b in placed):
                    continue  # wider than the chart, or over a label
                placed.append((yy, left, left + w))
                dr.text((left, yy - 1), label, font=self.small, fill=col, anchor="ld")
                return

    def _gauge(self, dr: Any) -> None:
        """Frame, surface line and scale of the normal-distance gauge (x1 magnified)."""
        gx0, gy0, gx1, gy1 = self.gauge_box()
        grey = (160, 160, 160, 255)
        dr.rectangle((gx0, gy0, gx1, gy1), fill=(20, 22, 28, 200), outline=grey)
        ys = self.gauge_y(0.0)
        dr.rectangle((gx0 + 1, ys, gx1 - 1, gy1 - 1), fill=(60, 80, 110, 220))  # the surface
        dr.line((gx0, ys, gx1 + 3, ys), fill=(230, 230, 230), width=1)
        for x in (self.x1_lo, self.x1_hi):
            dr.text(((gx0 + gx1) // 2, self.gauge_y(x) + (-2 if x < 0 else 2)), f"{x:+.2g}",
                    font=self.small, fill=(230, 230, 230), anchor="ms" if x < 0 else "mt")
        dr.text((gx1 + 4, ys), "surface", font=self.small, fill=grey, anchor="lt")
        dr.text((gx0, gy0 - 2), "normal distance x1 [mm], magnified", font=self.small,
                fill=(230, 230, 230),
                anchor="ld", stroke_width=1, stroke_fill=(0, 0, 0))

    def _colour_key(self, dr: Any) -> None:
        """The plate colour's key: measured force from 0 to 1.5 fd."""
        from .scene import _force_rgba

        m = max(4, self.fs // 2)
        _, _, _, by1 = self.badge_box()
        x1 = self.w - m - int(0.6 * self.fs)
        x0 = max(x1 - int(0.28 * self.w), int(0.6 * self.w))
        y0 = by1 + int(1.6 * self.fs)  # top right, under the time
        for xa in range(x0, x1):
            r, g, b, _ = _force_rgba(1.5 * self.fd * (xa - x0) / max(x1 - x0, 1), self.fd)
            dr.line((xa, y0, xa, y0 + self.fs // 2), fill=(int(255 * r), int(255 * g),
                                                           int(255 * b), 255))
        dr.text((x0, y0 - 1), f"{self.coloured} colour = force", font=self.small, fill=(230, 230, 230),
                anchor="ld", stroke_width=1, stroke_fill=(0, 0, 0))
        dr.text((x0, y0 + self.fs // 2 + 1), "0", font=self.small, fill=(230, 230, 230),
                anchor="la", stroke_width=1, stroke_fill=(0, 0, 0))
        dr.text((x1, y0 + self.fs // 2 + 1), f"{1.5 * self.fd:g} N", font=self.small,
                fill=(230, 230, 230), anchor="ra", stroke_width=1, stroke_fill=(0, 0, 0))


def _ticks(top: float) -> list[float]:
    """2-4 round tick values in [0, top] (steps 1, 2, 2.5 or 5 x 10^k)."""
    if not top > 0:
        return [0.0]
    raw = top / 3
    k = 10 ** math.floor(math.log10(raw))
    step = next(m * k for m in (1, 2, 2.5, 5, 10) if m * k >= raw)
    return [i * step for i in range(int(top / step + 1e-9) + 1)]


class FrameSink:
    """Renders, decorates and encodes frames into a temporary file; ``commit`` renames it."""

    def __init__(self, out: Path, opts: VideoOptions, model: mujoco.MjModel, data: mujoco.MjData,
                 cam: mujoco.MjvCamera, overlay: Overlay, n_frames: int, progress: bool) -> None:
        import imageio.v2 as iio
        from tqdm import tqdm

        from .scene import PRESETS, make_renderer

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

    def frame(self, t: float, q: int, fm: float, x1: float | None = None) -> None:
        """Render the current ``data`` with the overlay for time t [s], mode q, force fm [N],
        normal distance x1 [mm]."""
        t0 = time.perf_counter()
        self.renderer.update_scene(self.data, self.cam)
        img = self.renderer.render()
        self.last = self.overlay.draw(img, t, q, fm, x1)
        self.put(self.last)
        self.busy += time.perf_counter() - t0
        self.count += 1
        self.bar.update(1)

    def put(self, img: np.ndarray) -> None:
        """Queue a frame for the encoder thread (overlaps encoding with rendering)."""
        if self.error is not None:
            raise OutputError(str(self.out), f"encoding failed: {self.error}") from self.error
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
                record(self.out.parent, [self.out.name], "video")  # ours (outfolder)
            else:
                self.tmp.unlink(missing_ok=True)


def _out_path(out: str | Path, force: bool = False) -> Path:
    p = Path(out)
    if p.suffix.lower() != ".mp4":
        raise InputError("video.out", f"must end in .mp4, got {str(out)!r}")
    if p.is_dir():
        raise InputError("video.out", f"is a folder: {p}")
    claim_file(p, "video.out", force=force)  # a bad path, another's file: one line, first
    return p


def estimate(sc: Scenario, opts: VideoOptions) -> Estimate:
    """A film's cost before it starts: ``max(1, round(duration*fps))`` frames over the
    scenario's run (its rows and, on the arm, physics steps)."""
    if opts.duration is not None:
        sc = sc.with_values(run={"duration": float(opts.duration)})
    frames = max(1, round(sc.run.duration * opts.fps))
    one = estimate_run(sc, written=False)
    field = "video.duration" if opts.duration is not None else "run.duration"
    fix = "shorten video.duration" if opts.duration is not None else "give a shorter video.duration"
    hint = Hint(field, f"{fix} or lower video.fps")
    out = estimate_frames(frames, one, hint)
    if opts.duration is not None:
        out = Estimate(out.rows, out.bytes, out.physics_steps, out.runs, out.frames,
                       Hint(field, f"shorten video.duration or {one.rows_hint.remedy}"),
                       Hint(field, f"shorten video.duration or {one.steps_hint.remedy}"),
                       out.runs_hint, hint, out.what)
    return out


def export(scenario: str | Path | Scenario, out: str | Path, opts: VideoOptions | None = None,
           progress: bool = False, *, limits: Limits | None = None,
           max_frames: float | None = None, max_rows: float | None = None,
           max_steps: float | None = None,
           announce: Callable[[Estimate], None] | None = None,
           plant: str | None = None, force: bool = False) -> VideoResult:
    """Run ``scenario`` (a ``Scenario`` or a TOML path) and write its film to ``out`` (.mp4);
    see the module docstring. ``plant``: "reduced" | "arm" (default the scenario's
    ``plant.kind``; as ``run(plant=)``: a reduced scenario filmed on the arm gets the default
    ``[arm]`` section and unilateral contact, said in ``VideoResult.notes``; an arm scenario
    with "reduced" is filmed in the 1-D view). ``progress``: a frame bar on stderr. Before
    any work the film's cost (:func:`estimate`: frames, the run's rows and physics steps) is
    refused above ``limits`` (``max_frames=`` ... raise one; exit 2) and ``out`` checked
    writable (an existing file not written by hyforce is replaced only with ``force``); then
    ``announce(estimate)`` is called if given."""
    t_start = time.perf_counter()
    opts = opts or VideoOptions()
    sc = as_scenario(scenario)
    if plant is not None and plant not in PLANTS:
        raise InputError("plant", f"must be one of {', '.join(PLANTS)}, got {plant!r}")
    if plant is not None and plant != sc.plant.kind:
        sc = sc.with_values(plant={"kind": plant})  # re-validated (the arm: unilateral)
    lim = make_limits(limits, max_frames=max_frames, max_rows=max_rows, max_steps=max_steps)
    path = _out_path(out, force)  # a bad path first (one line, exit 2)
    est = estimate(sc, opts)
    est.check(lim)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError("video.out", f"cannot create {path}: {e.strerror}") from None
    if announce is not None:  # accepted: say what it will cost
        announce(est)

    import mujoco

    from ..loop.run import run
    from .scene import arm_camera, arm_render_model, reduced_camera, reduced_model, set_reduced_state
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
                    sink.frame(t, q, y.fc, plant.state().x1)
                    state["k"] += 1

            res = run(sc, loop=LoopOptions(observer=observer, limits=lim))
        else:
            res = run(sc, loop=LoopOptions(limits=lim))
            d = res.solution.data
            model, scale = reduced_model(d)
            data = mujoco.MjData(model)
            overlay.note = f"1-D view (reduced model), lengths magnified x{scale * 1e3:.3g}"
            overlay.coloured = "pad"
            sink = FrameSink(path, opts, model, data, reduced_camera(), overlay, n, progress)
            t_col = d[:, 0]
            for k in range(n):
                tk = k / opts.fps
                i = max(0, int(np.searchsorted(t_col, tk + 1e-12, side="right")) - 1)
                x1 = float(np.interp(tk, t_col, d[:, 2]))
                set_reduced_state(model, data, x1, float(d[i, 4]), sc.fd, scale)
                sink.frame(tk, int(d[i, 6]), float(d[i, 5]), x1)
        assert sink is not None
        while sink.count < n:  # a run that ended early: hold its last frame
            sink.put(sink.last)
            sink.count += 1
        ok = True
    finally:
        if sink is not None:
            sink.close(ok)
            if ok and sink.error is not None:
                raise OutputError(str(path), f"encoding failed: {sink.error}")
    return VideoResult(path, sink.count, opts.width, opts.height, opts.fps, duration, res.plant,
                       sink.count / max(sink.busy, 1e-9), time.perf_counter() - t_start,
                       [jp.t for jp in res.solution.jumps], tuple(res.scenario.notes))


def bare_fps(model: mujoco.MjModel, data: mujoco.MjData, cam: mujoco.MjvCamera, opts: VideoOptions,
             frames: int = 60) -> float:
    """Frames/s of a bare ``update_scene + render`` loop on the same scene, size and preset."""
    from .scene import PRESETS, make_renderer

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

    from .scene import arm_camera, arm_render_model, reduced_camera, reduced_model

    opts = opts or VideoOptions()
    sc = as_scenario(scenario)
    res = export(sc, out, opts)
    if sc.plant.kind == "arm":
        from ..arm.plant import ArmPlant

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
