"""One case of the stiffness sweep (:mod:`hyforce_mj.studies.sweep`, whose docstring defines
it): the parameters (:class:`SweepParams`), the scenario at a stiffness ke [N/mm] with a law
(:func:`case_scenario`), the outcome of one start x1(0) [mm] (:func:`classify`: clean = no
bounce, ended normally and certified settled) and the bracket, bisection and checks of the
farthest clean start x0 [mm] of one (ke, law) (:func:`boundary`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from ..errors import InputError
from ..loop.run import PLANTS, LoopOptions, run
from ..scenario import Scenario, from_dict
from ..sim.budget import NO_LIMITS, sweep_runs_bound
from ..sim.trajectory import Metrics
from .executor import tick
from .lawset import (
    Settling,
    certificate_of,
    check_laws,
    label,
    settling,
    start_mode,
    with_law,
)

LAWS3 = ("hybrid", "discontinuous", "threshold")
DESIGNED = ("kf", "x1d", "gamma1", "gamma2", "gamma")
MAX_DOUBLINGS = 6
UNREACHABLE = ("arm.plate_position", "initial.x1")  #: fields of a start the arm cannot take
INSIDE = (0.1, 0.3, 0.5, 0.7, 0.9, 0.99)
OUTSIDE = (1.01, 2.0)


@dataclass(frozen=True)
class SweepParams:
    """Result-affecting parameters (all journaled). Lengths in mm."""

    ke: tuple[float, ...]
    laws: tuple[str, ...] = LAWS3
    tol: float = 1e-3  #: absolute bisection tolerance [mm]
    rtol: float = 1e-4  #: relative bisection tolerance (0: off)
    start: float = 0.01  #: first bracket point |x1(0)| [mm]
    cap: float = 1000.0  #: farthest start tried [mm]
    plant: str | None = None  #: None: the scenario's plant.kind

    def __post_init__(self) -> None:
        """Refuse bad values naming the field (``sweep.ke``, ``sweep.tol``, ...)."""
        ke = tuple(self.ke)
        if not ke or not all(_finite(v) and v > 0 for v in ke):
            raise InputError("sweep.ke", f"must be finite stiffnesses > 0 [N/mm], got {ke!r}")
        if len(set(ke)) != len(ke):
            raise InputError("sweep.ke", f"has duplicates: {ke!r}")
        laws = check_laws(self.laws, "sweep.laws")
        if not (isinstance(self.tol, int | float) and self.tol > 0):
            raise InputError("sweep.tol", f"must be > 0 [mm] (inf: none), got {self.tol!r}")
        if not (_finite(self.rtol) and self.rtol >= 0):
            raise InputError("sweep.rtol", f"must be finite and >= 0, got {self.rtol!r}")
        if self.tol == math.inf and self.rtol == 0:
            raise InputError("sweep.tol", "no tolerance: tol or rtol must be finite and > 0")
        if not (_finite(self.start) and 0 < self.start < self.cap and _finite(self.cap)):
            raise InputError("sweep.start", f"must be > 0 and < sweep.cap = {self.cap!r} [mm], "
                                            f"got {self.start!r}")
        if self.plant is not None and self.plant not in PLANTS:
            raise InputError("sweep.plant", f"must be one of {', '.join(PLANTS)}, "
                                            f"got {self.plant!r}")
        object.__setattr__(self, "ke", tuple(float(v) for v in ke))
        object.__setattr__(self, "laws", laws)


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Case:
    raw: dict[str, Any]
    ke: float
    law: str
    params: SweepParams
    #: the law's scenario (``lawset.law_scenario``, made once per law by ``sweep``): the case
    #: is then a typed variant of it; None: made from ``raw`` (the document)
    scenario: Scenario | None = field(default=None, compare=False, repr=False)

    @property
    def key(self) -> str:
        return f"ke={self.ke!r}|law={self.law}"


def designed(raw: dict[str, Any], law: str) -> bool:
    """Whether the sweep re-designs ``law`` per ke: a built-in law on a scenario of
    ``design = "auto"`` (else it is a fixed law, module docstring)."""
    return law in LAWS3 and raw.get("controller", {}).get("design", "manual") == "auto"


def case_scenario(raw: dict[str, Any], ke: float, law: str, base: Scenario | None = None
                  ) -> Scenario:
    """The scenario at stiffness ``ke`` with the law ``law``, designed by the paper's rule
    (a fixed law: its controller as given, ``lawset.with_law``). ``base``: the law's scenario
    (``lawset.law_scenario`` of the document ``raw``): then a typed variant of it (the same
    scenario, ``Scenario.replace``), else made from the document."""
    name = f"ke{ke:g}_{label(law)}"
    if base is not None:
        ctrl = {"law": law, **dict.fromkeys(DESIGNED)} if designed(raw, law) else {}
        sc = base.replace(environment={"ke": float(ke)}, **({"controller": ctrl} if ctrl else {}))
        return replace(sc, name=name)
    if designed(raw, law):
        r = copy.deepcopy(raw)
        ctrl = r.setdefault("controller", {})
        ctrl["law"] = law
        for k in DESIGNED:
            ctrl.pop(k, None)
    else:
        r = with_law(raw, law, field="sweep.laws")
    r.setdefault("environment", {})["ke"] = float(ke)
    return from_dict(r, name=name)


def certified(sc: Scenario, m: Metrics) -> bool:
    """True if the final state lies in a level set of V_F from which no bounce can follow:
    ``lawset.certificate_of`` (the law's gains on the **true** surface, environment.ke,
    be; under a model mismatch not the design's), q = 1 and V_F < r_cert/2. False when
    there is no certificate (kf outside Lemma 5.1's interval for the true surface, a
    threshold at or above fd, noisy measurement)."""
    cert = certificate_of(sc)
    return cert is not None and m.final_mode == 1 and cert.holds(m.final_position,
                                                                 m.final_velocity, 1)


def classify(sc: Scenario, x1: float, plant: str | None, settle: Settling | None = None,
             ran: Callable[[float], None] | None = None) -> dict[str, Any]:
    """Run from (x1, 0), q = 0 (an affine law: its start mode); extend the duration until
    certified (``settle``: a fixed law's rule, ``lawset.settling``; None: :func:`certified`).
    ``clean`` = no bounce. ``ran(seconds)`` after each run: its simulated time [s]."""
    dur = sc.run.duration

    def done(s: Scenario, m: Metrics) -> bool:
        if settle is None:
            return certified(s, m)
        q = m.final_mode if m.final_mode is not None else -1
        return settle.settled(m.final_position, m.final_velocity, q, m.final_force)

    for _ in range(MAX_DOUBLINGS + 1):
        s = sc.with_values(initial={"x1": float(x1), "x2": 0.0, "q": start_mode(sc)},
                           run={"duration": dur, "output_dt": dur / 200})
        m = run(s, plant=plant, loop=LoopOptions(limits=NO_LIMITS)).metrics  # the sweep's total was checked
        if ran is not None:
            ran(dur)
        ok_end = m.termination == "time"
        if m.bounces > 0 or not ok_end or done(s, m):
            break
        dur *= 2
    cert = ok_end and m.bounces == 0 and done(s, m)
    return {"x1": float(x1), "clean": bool(cert), "bounces": m.bounces,
            "termination": m.termination, "certified": bool(cert), "duration": dur,
            "impact_velocity": m.impact_velocity}


def boundary(case: Case) -> dict[str, Any]:
    """Bracket, bisect and check the no-bounce boundary of one (ke, law). Lengths in mm."""
    p = case.params
    sc = case_scenario(case.raw, case.ke, case.law, case.scenario)
    fixed = not designed(case.raw, case.law)
    settle = settling(sc) if fixed else None
    runs: list[dict[str, Any]] = []
    # the progress bar: a case of its bound of runs at the scenario's duration counts 1
    share = 1.0 / (sweep_runs_bound(p.start, p.cap, p.tol, p.rtol, len(INSIDE) + len(OUTSIDE))
                   * sc.run.duration)

    def ran(seconds: float) -> None:
        tick(seconds * share)

    def clean(x: float) -> bool:
        try:
            o = classify(sc, x, p.plant, settle, ran)
        except InputError as e:  # the arm cannot be placed that far from its plate
            if e.field in UNREACHABLE:
                raise _Unreachable from None
            raise
        runs.append(o)
        return o["clean"]

    def check(x: float, expect: bool) -> list[dict[str, Any]]:
        try:
            return [dict(classify(sc, x, p.plant, settle, ran), expect_clean=expect)]
        except InputError as e:
            if e.field in UNREACHABLE:
                return []
            raise

    first = -p.start
    near: float | None = first
    far: float | None = None
    status = "bisected"
    if not clean(first):
        status, near, far = f"fails_at_start ({runs[0]['termination']}, "\
                            f"{runs[0]['bounces']} bounces)", None, first
    else:
        last = first  # the farthest clean start so far
        while True:
            x = max(2.0 * last, -p.cap)
            try:
                ok = clean(x)
            except _Unreachable:
                status = "beyond_reach"  # no bounce from any start the arm can be placed at
                break
            if ok:
                near = last = x
                if x <= -p.cap:
                    status = "beyond_cap"
                    break
            else:
                far = x
                break
    width = None
    if status == "bisected":
        assert near is not None and far is not None
        while near - far > min(p.tol, p.rtol * abs(near) if p.rtol > 0 else math.inf):
            mid = 0.5 * (near + far)
            if clean(mid):
                near = mid
            else:
                far = mid
        width = near - far
    checks = []
    if near is not None:
        checks += [c for f in INSIDE for c in check(f * near, True)]
    if far is not None:
        checks += [c for f in OUTSIDE for c in check(max(f * far, -p.cap), False)]
    bad = [c["x1"] for c in checks if c["clean"] != c["expect_clean"]]
    d = None if fixed else sc.design
    assert fixed or d is not None
    impact = next((r["impact_velocity"] for r in runs if r["x1"] == near), None)
    return {"ke": case.ke, "law": case.law, "status": status, "x0": near, "x_bounce": far,
            "width": width, "runs": len(runs) + len(checks), "checks": checks,
            "monotone_violations": bad, "impact_velocity_at_x0": impact,
            "max_duration": max(r["duration"] for r in runs + checks),
            "x1d": d.x1d if d else None, "v_max": d.v_max if d else None,
            "kf": d.kf if d else None, "gamma1": d.gamma1 if d else None,
            "gamma2": d.gamma2 if d else None,
            "gamma": sc.controller.gamma if not fixed else None} | (
                {"designed": False, "settling": settle.rule} if settle is not None else {})


class _Unreachable(Exception):
    """A start farther than the arm can be placed from the plate."""
