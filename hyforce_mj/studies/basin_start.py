"""One start of the no-bounce map (:mod:`hyforce_mj.studies.basin`, whose docstring defines
it): the grid and parameters (:class:`BasinParams`: ``x1`` [mm], ``x2`` [mm/s] as (lo, hi, n)),
a task of consecutive starts (:class:`Task`, :func:`cells`), each start's run (:func:`start`)
and its status word (:func:`classify`, :data:`STATUS`), journaled as :data:`RECORD` values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..core.control import LAWS
from ..errors import InputError
from ..loop.run import PLANTS, LoopOptions, run
from ..scenario import Scenario, from_dict
from ..sim.trajectory import BOUNCE_DEFINITION, Metrics, false_detections
from .lawset import (
    Settling,
    check_laws,
    detection,
    settling,
    start_mode,
    with_law,
)

STATUS = {
    "clean": "no bounce, no false detection, ended certified (q = 1 and V_F < r_cert/2: "
             "stays in force mode and in contact; an affine law: in its force-loop mode; a "
             "law without one: the true force ends in the band |fc - fd| <= 5 % fd)",
    "bounce": BOUNCE_DEFINITION,
    "zeno": "the simulator stopped the run as Zeno (> 16 jumps at one instant, or two jumps "
            "closer than run.chatter_dwell)",
    "false_detection": "a switch q 0 -> 1 (an affine law: a jump out of its start mode) while "
                       "the true x1 < 0, and no bounce",
    "failed": "diverged, reached run.max_jumps, or not certified by the end of the run",
}
CSV_COLUMNS = ("law", "x1_0", "x2_0", "status", "termination", "impact_velocity",
               "impact_time", "switches", "bounces", "contacts", "false_detections",
               "max_penetration", "final_x1", "final_x2", "final_fc", "final_q", "t_end",
               "certified")
MAX_CELLS = 4000  #: largest n per axis
#: starts per task on the reduced model: ~50 ms of work, so the journal's one fsync'd line
#: per task and the pool's hand-over are a few % of it
BLOCK = 200
Axis = tuple[float, float, int]


def centres(axis: Axis) -> np.ndarray:
    """The ``n`` cell centres of ``(lo, hi, n)``."""
    lo, hi, n = axis
    return lo + (np.arange(n) + 0.5) * ((hi - lo) / n)


def _axis(value: Any, field: str) -> Axis:
    try:
        lo, hi, n = value
    except (TypeError, ValueError):
        raise InputError(field, f"must be (lo, hi, n), got {value!r}") from None
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in (lo, hi)) or not lo < hi:
        raise InputError(field, f"needs finite lo < hi, got {value!r}")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CELLS:
        raise InputError(field, f"n must be a whole number in 1..{MAX_CELLS}, got {n!r}")
    return (float(lo), float(hi), n)


@dataclass(frozen=True)
class BasinParams:
    """Result-affecting parameters (all journaled). ``x1`` [mm], ``x2`` [mm/s]: (lo, hi, n)."""

    x1: Axis = (-5.0, 0.0, 200)
    x2: Axis = (0.0, 20.0, 200)
    laws: tuple[str, ...] = LAWS
    plant: str | None = None  #: None: the scenario's plant.kind
    duration: float | None = None  #: run length [s]; None: the scenario's run.duration
    early_stop: bool = True  #: end a run once certified (``basin``'s docstring)
    block: int | None = None  #: starts per task; None: BLOCK (reduced), 1 (arm)

    def __post_init__(self) -> None:
        """Refuse bad values naming the field (``basin.x1``, ``basin.laws``, ...)."""
        x1, x2 = _axis(self.x1, "basin.x1"), _axis(self.x2, "basin.x2")
        if x1[1] > 0:
            raise InputError("basin.x1", f"starts must be free (hi <= 0 mm), got hi = {x1[1]!r}")
        laws = check_laws(self.laws, "basin.laws")
        if self.plant is not None and self.plant not in PLANTS:
            raise InputError("basin.plant", f"must be one of {', '.join(PLANTS)}, "
                                            f"got {self.plant!r}")
        d = self.duration
        if d is not None and not (isinstance(d, int | float) and not isinstance(d, bool)
                                  and math.isfinite(d) and d > 0):
            raise InputError("basin.duration", f"must be > 0 [s], got {d!r}")
        b = self.block
        if b is not None and (isinstance(b, bool) or not isinstance(b, int) or b < 1):
            raise InputError("basin.block", f"must be a whole number >= 1, got {b!r}")
        if not isinstance(self.early_stop, bool):
            raise InputError("basin.early_stop", f"must be true or false, got {self.early_stop!r}")
        object.__setattr__(self, "x1", x1)
        object.__setattr__(self, "x2", x2)
        object.__setattr__(self, "laws", laws)
        object.__setattr__(self, "duration", None if d is None else float(d))

    @property
    def cell_area(self) -> float:
        """Area of one cell [mm * mm/s]."""
        return (self.x1[1] - self.x1[0]) / self.x1[2] * (self.x2[1] - self.x2[0]) / self.x2[2]


@dataclass(frozen=True)
class Task:
    raw: dict[str, Any]
    law: str
    k0: int  #: first start, row order (x2 index * n_x1 + x1 index)
    k1: int  #: one past the last
    params: BasinParams
    plant: str
    #: the law's scenario (:func:`law_scenario`, made once per law by ``basin``); None: made
    #: from ``raw`` by the task itself
    scenario: Scenario | None = field(default=None, compare=False, repr=False)

    @property
    def key(self) -> str:
        return f"law={self.law}|starts={self.k0}:{self.k1}"


def law_scenario(raw: dict[str, Any], law: str, params: BasinParams) -> Scenario:
    """The scenario with law ``law``, the map's plant (a reduced scenario on the arm gets the
    default ``[arm]`` section, as ``run`` gives it) and run length (gains re-resolved for the
    law: the threshold law's gamma defaults to gamma2; ``lawset.with_law``)."""
    r = with_law(raw, law, field="basin.laws")
    if params.plant is not None:
        r.setdefault("plant", {})["kind"] = params.plant
    if params.duration is not None:
        r.setdefault("run", {})["duration"] = params.duration
    return from_dict(r, name=f"basin_{law}")


def _stop_allowed(sc: Scenario, plant: str) -> bool:
    """Early stop needs a certificate whose plant mass is known before the run."""
    return not (plant == "arm" and sc.arm.inertia == "natural")


RECORD = CSV_COLUMNS[1:]  #: a start's journal record: its values in this order (no law)


def cells(task: Task) -> list[list[Any]]:
    """The records of the task's starts (``basin``'s docstring), each the list of its
    :data:`RECORD` values (a compact journal line: no repeated keys)."""
    p = task.params
    sc = task.scenario if task.scenario is not None else law_scenario(task.raw, task.law, p)
    settle = settling(sc)
    ctrl = sc.build_controller()
    x1s, x2s, n1 = centres(p.x1), centres(p.x2), p.x1[2]
    stop = settle.stop_condition() if (settle.cert is not None and p.early_stop
                           and _stop_allowed(sc, task.plant)) else None
    exact = task.plant == "reduced" and sc.noise.sample_time == 0
    recs = (start(sc, ctrl, settle, float(x1s[k % n1]), float(x2s[k // n1]), task.plant, stop,
                  exact) for k in range(task.k0, task.k1))
    return [[r[k] for k in RECORD] for r in recs]


def start(sc: Scenario, ctrl: Any, settle: Settling, x1: float, x2: float,
          plant: str, stop: Any, exact: bool) -> dict[str, Any]:
    """Run one start ``(x1, x2)``, q = 0 (an affine law: its start mode), and classify it."""
    dur = sc.run.duration
    q0 = start_mode(sc)
    if exact:  # the initial state is not validated beyond being finite: skip re-validation;
        # no output grid (the closed-form flow between events is all the run needs)
        s = replace(sc, initial=replace(sc.initial, x1=x1, x2=x2, q=q0),
                    run=replace(sc.run, output_dt=dur))
        res = run(s, plant="reduced", controller=ctrl, loop=LoopOptions(stop=stop))
    else:
        s = sc.with_values(initial={"x1": x1, "x2": x2, "q": q0})
        res = run(s, plant=plant, loop=LoopOptions(stop=stop))
    m = res.metrics
    false = false_detections(res.solution.jumps, res.t, res.x1, *detection(sc))
    q = m.final_mode if m.final_mode is not None else -1
    cert_end = settle.certified(m.final_position, m.final_velocity, q)
    done = settle.settled(m.final_position, m.final_velocity, q, m.final_force)
    return {"x1_0": x1, "x2_0": x2, "status": classify(m, false, done),
            "termination": m.termination, "impact_velocity": m.impact_velocity,
            "impact_time": m.impact_time, "switches": m.switches, "bounces": m.bounces,
            "contacts": m.contacts, "false_detections": false,
            "max_penetration": m.max_penetration, "final_x1": m.final_position,
            "final_x2": m.final_velocity, "final_fc": m.final_force, "final_q": m.final_mode,
            "t_end": m.final_time, "certified": int(cert_end)}


def classify(m: Metrics, false: int, certified: bool) -> str:
    """The status word of one run (``basin``'s docstring, in that order); ``certified``: the run
    ended settled (certified; a law without certificate: in the force band)."""
    if m.termination in ("diverged", "jumps"):
        return "failed"
    if m.termination == "zeno":
        return "zeno"
    if m.bounces > 0:
        return "bounce"
    if false > 0:
        return "false_detection"
    return "clean" if certified else "failed"
