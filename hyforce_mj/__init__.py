"""hyforce-mj: robust contact detection and force regulation (Carloni et al., ACC 2007).

The reduced 1-D hybrid model is simulated exactly (event-located affine flows); the same
controllers drive a MuJoCo arm through a Pinocchio operational-space inner loop. Units
everywhere: N, mm, s (conversions to SI only in ``hyforce_mj.units``).

The public API (``import hyforce_mj as hy``)::

    sc = hy.load("scenarios/paper_nominal.toml")          # a validated Scenario
    sc = sc.replace(controller={"fd": 8.0})               # a typed variant (re-designed)
    res = hy.run(sc)                                      # or plant="arm", controller=...
    res.t, res.x1, res.fc, res.q                          # named arrays (s, mm, N, mode)
    res.summary.switches, res.summary.to_dict()           # typed; the dict is summary.json
    hy.design(ke=10, be=0.3, fd=5).kf                     # Lemma 5.1 + Sec. V
    hy.sweep(sc, hy.SweepParams(ke=(5, 10))).table["x0_hybrid"]       # in memory
    hy.montecarlo(sc, hy.MCParams(sigma=(0.5,), runs=4)).table        # (out= to journal)
    hy.basin(sc, hy.BasinParams(x1=(-40, 0, 50), x2=(0, 100, 50))).table  # no-bounce map
    hy.compare(sc), hy.calibrate("panda", 10, 0.3), hy.video(sc, "film.mp4")
    hy.solref_for("model.xml", "ball", "floor", ke=10, be=0.3)  # any MuJoCo model's contact
    hy.run(sc, loop=hy.LoopOptions(limits=hy.Limits(max_rows=1e9), progress=print))
                                                          # above a limit: refused before it
                                                          # starts, hy.LimitError (budget)
    hy.run(sc, controller=obj)                            # your own: a hy.SampledController
    hy.load("law_spott").build_controller()               # law = "affine": hy.AffineController

Everything listed in ``__all__`` is importable from here; the arm (mujoco, pinocchio) is
imported only when ``calibrate``, ``Calibration``, ``ArmConfig``, ``solref_for`` or
``SolrefResult`` is first used, or an arm run starts. Filming and arm runs on a machine
without a display need ``MUJOCO_GL=egl`` (or ``osmesa``) in the environment before mujoco
is first imported; the ``hyforce`` command sets it, a script or notebook sets it itself.
The functions ``run``, ``design``, ``compare``, ``sweep``, ``montecarlo``, ``basin`` and
``video`` share their names with the modules that implement them: import a module's other
names with ``from hyforce_mj.studies.sweep_case import Case``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .core.affine import AffineController, AffineGuard, from_switched
from .core.contact import SurfaceStep
from .core.control import (
    Controller,
    Discontinuous,
    ForceLaw,
    HybridHysteresis,
    Measurement,
    PositionPD,
    SampledController,
    Threshold,
)
from .core.design import Design, DesignRequest, design
from .core.robust import RobustDesign, robust_design
from .errors import DesignError, HyforceError, InputError, OutputError, RunError, ScenarioError
from .io.table import Table
from .loop.run import LoopOptions, RunResult, run
from .loop.summary import ArmMetrics, Summary
from .scenario import Scenario, from_dict, load
from .sim.budget import Estimate, LimitError, Limits
from .sim.sensing import SensorConfig
from .sim.trajectory import COLUMNS, Metrics
from .studies.basin import BasinResult, basin
from .studies.basin_start import BasinParams
from .studies.compare import CompareResult, compare
from .studies.montecarlo import MCParams, MonteCarloResult, montecarlo
from .studies.sweep import SweepResult, sweep
from .studies.sweep_case import SweepParams
from .version import __version__
from .viz.runfolder import write_run
from .viz.video import VideoOptions, VideoResult
from .viz.video import export as video

if TYPE_CHECKING:
    from .arm.calibration import Calibration, calibrate
    from .arm.solref import SolrefResult, solref_for
    from .scenario.arm import ArmConfig

__all__ = [
    "AffineController", "AffineGuard", "COLUMNS", "ArmConfig", "ArmMetrics", "BasinParams",
    "BasinResult", "Calibration", "CompareResult", "Controller", "Design", "DesignError",
    "DesignRequest",
    "Discontinuous", "Estimate", "ForceLaw", "HybridHysteresis", "HyforceError", "InputError",
    "LimitError", "Limits", "LoopOptions", "MCParams", "Measurement", "Metrics", "MonteCarloResult",
    "OutputError", "PositionPD", "RobustDesign", "RunError", "RunResult", "SampledController",
    "Scenario", "ScenarioError", "SensorConfig", "SolrefResult", "Summary", "SurfaceStep",
    "SweepParams", "SweepResult", "Table", "Threshold", "VideoOptions", "VideoResult", "__version__", "basin",
    "calibrate", "compare", "design", "from_dict", "from_switched", "load", "montecarlo",
    "robust_design", "run", "solref_for", "sweep", "video", "write_run",
]

_LAZY = {  # name -> module: importing these imports mujoco and pinocchio
    "calibrate": "hyforce_mj.arm.calibration",
    "Calibration": "hyforce_mj.arm.calibration",
    "ArmConfig": "hyforce_mj.scenario.arm",
    "solref_for": "hyforce_mj.arm.solref",
    "SolrefResult": "hyforce_mj.arm.solref",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hyforce_mj' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
