"""The film's frame sink: renders each frame offscreen (MuJoCo ``Renderer``), draws the
overlay into it and encodes it (H.264, yuv420p, an encoder thread) into a temporary file in
the output's folder; the file appears whole or not at all (``close(ok)``: ``os.replace`` onto
the output, else removed)."""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import OutputError
from ..io.outfolder import record

if TYPE_CHECKING:
    import mujoco

    from .overlay import Overlay
    from .video_options import VideoOptions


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
