"""``hyforce video``: an H.264 film of a scenario (offscreen MuJoCo, EGL), with an overlay.

Frames: ``N = round(duration * fps)`` frames, frame k shows the state at ``t_k = k / fps`` [s]
of *simulated* time (t = 0 included, t = duration not), so the film lasts exactly
``duration`` s at ``fps``. Arm scenarios (``plant.kind = "arm"``) film the MuJoCo arm, rendered
from the run's observer hook at the first control sample with ``t >= t_k``. Reduced scenarios
film a 1-D scene built here (a block on a slide joint above a soft pad on a plate; the pad
compresses by the penetration and turns orange with the force), placed from ``x1(t)`` of the
run's trajectory; lengths are magnified (the overlay states the factor).

Overlay: :mod:`~hyforce_mj.viz.overlay` (mode badge, force strip chart with the law's
thresholds, normal-distance gauge, plate-colour key); encoding: :mod:`~hyforce_mj.viz.sink`.
The file appears whole or not at all (temporary name in the same folder, then ``os.replace``).

Rendering is offscreen: on a machine without a display set ``MUJOCO_GL=egl`` (or ``osmesa``)
in the environment before mujoco is first imported (the ``hyforce`` command does so itself).
Importing this module does not import mujoco; filming does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, OutputError
from ..io.outfolder import claim_file
from ..loop.run import PLANTS, LoopOptions
from ..scenario import Scenario, as_scenario
from ..sim.budget import Estimate, Hint, Limits, estimate_frames, estimate_run
from ..sim.budget import limits as make_limits
from .overlay import Overlay
from .sink import FrameSink
from .video_options import MAX_SIZE, MIN_SIZE, PRESET_NAMES, VideoOptions

__all__ = ["MAX_SIZE", "MIN_SIZE", "PRESET_NAMES", "VideoOptions", "VideoResult", "estimate", "export"]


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
