"""Set-up of the arm: build the compiled step, self-check it on each robot, and say which
inner loop the arm will run, and why (``hyforce setup``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from hyforce_mj.arm.native import SELF_CHECK_TOL, NativeUnavailable, build, library_path, load, mode
from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.scenario.arm import ArmConfig


@dataclass(frozen=True)
class Status:
    """What :func:`check` found: the inner loop the arm will run, and why."""

    inner_loop: str  #: "native" or "python"
    reason: str  #: one line: why this loop
    library: str | None = None  #: path of the compiled step
    build_seconds: float | None = None  #: compile time now (0 when it was cached)
    self_check_error: float | None = None  #: largest relative difference at the start state
    robots: tuple[str, ...] = ()

    def line(self) -> str:
        if self.inner_loop == "native":
            built = f"built in {self.build_seconds:.1f} s" if self.build_seconds else "cached"
            return (f"arm inner loop: native ({built}: {self.library}); self-check on "
                    f"{', '.join(self.robots)} passed, largest relative difference "
                    f"{self.self_check_error:.1e} (bound {SELF_CHECK_TOL:g})")
        return f"arm inner loop: python ({self.reason})"


def check(robots: tuple[str, ...] = ("panda", "ur5")) -> Status:
    """Build the compiled step (if needed) and self-check it on each robot's nominal plant;
    never raises for an unavailable build (the status says why), except under
    ``HYFORCE_NATIVE=1``."""
    m = mode()
    if m == "0":
        return Status("python", "HYFORCE_NATIVE=0 asks for the Python reference loop")
    t0 = time.monotonic()
    try:
        cached = library_path().is_file()
        path = build()
        load()
    except NativeUnavailable as e:
        if m == "1":
            raise
        return Status("python", f"the native step is unavailable: {e}")
    seconds = 0.0 if cached else time.monotonic() - t0
    worst = 0.0
    for robot in robots:
        try:
            plant = ArmPlant(ArmConfig(robot=robot), ke=10.0, be=0.3,
                             inner_loop="native")
        except NativeUnavailable as e:
            if m == "1":
                raise
            return Status("python", f"the native step failed its self-check on the {robot}: {e}",
                          str(path), seconds)
        err = plant.self_check_error
        worst = max(worst, err if err is not None and math.isfinite(err) else math.inf)
    return Status("native", "built and self-checked", str(path), seconds, worst, robots)
