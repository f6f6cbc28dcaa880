"""The film's overlay (Pillow), drawn into each RGB frame by :class:`Overlay`: mode badge (the
mode's name in its colour, by name as in the figures: ``colours.mode_colours``, POSITION
blue / FORCE red for the built-in laws), time, a strip chart of the measured force f_m [N]
against f_d and the law's force thresholds (gamma1, gamma2 of the hybrid and threshold laws;
each guard "measured force >= c" or "<= c" of an affine law, in the colour of the mode it
jumps to; none for the discontinuous law, which switches on x1) with a force scale [N] and a
time axis [s] (the scale grows when the force passes its top: no peak is clipped), a
magnified normal-distance gauge (x1 [mm], the surface at 0: the 1 mm approach is invisible at
arm scale), and the key of the plate's colour (the measured force, 0 to 1.5 fd).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scenario import Scenario

if TYPE_CHECKING:
    import mujoco

MODE_RGB = {0: (31, 119, 180), 1: (214, 39, 40)}  #: tab:blue / tab:red (colours.MODE_COLOURS)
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

        from .affine_drawing import force_thresholds
        from .colours import mode_colours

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
