"""What to film: :class:`VideoOptions` (preset, size [px], fps [frames/s], duration [s]),
each value checked on construction (one line naming the field, ``video.width``, ...)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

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
