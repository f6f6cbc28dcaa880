"""The robots that run, and one row of measurements per robot (``hyforce robots --table``,
``python -m hyforce_mj.studies.robots``).

:func:`robots` lists every example-robot-data loader: the arms that run (joints, tool frame,
derived plate point, notes) and those refused (the one-line reason). :func:`robot_row`
measures one robot on the nominal scenario (``arm_nominal`` with ``arm.robot`` replaced and
the plate point derived): natural mass along the normal [kg], calibration error of ke at
10 and 500 N/mm (press test at ``CAL_TIMESTEP``), ``compare`` (max_dx_rel, force_err_rel),
the peak torque ratio (largest peak |tau|/limit over the joints) and the real-time factor
(simulated s per wall s of the whole compare: the arm run and its reduced twin).
"""

from __future__ import annotations

import copy
import time
import tomllib
from dataclasses import asdict, dataclass
from typing import Any

from ..scenario import Scenario
from ..scenario.files import SHIPPED
from ..scenario.model import from_dict

CAL_TIMESTEP = 5e-5  #: s, the press tests' timestep (sqrt(ke/m)*dt < 0.3 at 500 N/mm, >= 0.3 kg)
CAL_KE = (10.0, 500.0)  #: N/mm
CAL_BE = 0.3  #: N*s/mm


@dataclass(frozen=True)
class RobotInfo:
    """One example-robot-data loader: runs (``reason`` empty) or refused."""

    name: str
    runs: bool
    joints: int = 0
    tool_frame: str = ""
    plate_point_mm: tuple[float, float, float] | None = None
    notes: tuple[str, ...] = ()
    reason: str = ""


def robots() -> list[RobotInfo]:
    """Every loader of the installed example-robot-data (the runnable first, by name): the
    runnable ones derived (:func:`hyforce_mj.arm.source.erd_model`), the refused ones with
    ``REFUSED_ROBOTS``' reason (a loader in neither list is derived)."""
    from ..arm.model import robot_model
    from ..arm.source import Refused, erd_names
    from ..scenario.arm import REFUSED_ROBOTS, ROBOT_NAMES, ArmConfig

    out = []
    for name in erd_names():
        if name in REFUSED_ROBOTS:
            out.append(RobotInfo(name, False, reason=REFUSED_ROBOTS[name]))
            continue
        try:
            if name in ROBOT_NAMES:
                rm = robot_model(ArmConfig(robot=name))
            else:
                from ..arm.source import erd_model

                rm = erd_model(name)
            out.append(RobotInfo(name, name in ROBOT_NAMES, len(rm.joints), rm.tool_frame,
                                 tuple(rm.plate_point_mm), rm.notes,  # type: ignore[arg-type]
                                 "" if name in ROBOT_NAMES else "derives, but not in "
                                 "ROBOT_NAMES (a newer example-robot-data)"))
        except Refused as e:
            out.append(RobotInfo(name, False, reason=e.message.removeprefix(f"{name}: ")))
    return sorted(out, key=lambda r: (not r.runs, r.name))


def nominal_scenario(robot: str | None = None, **arm: Any) -> Scenario:
    """The shipped ``arm_nominal`` scenario on ``robot`` (or the user robot given by the
    ``arm`` keys), with its plate point derived (``plate_position`` dropped)."""
    raw = tomllib.loads((SHIPPED / "arm_nominal.toml").read_text())
    raw = copy.deepcopy(raw)
    table = {k: v for k, v in raw["arm"].items() if k not in ("robot", "plate_position")}
    if robot is not None:
        table["robot"] = robot
    table.update(arm)
    raw["arm"] = table
    return from_dict(raw, name=f"arm_nominal_{robot or 'user'}")


@dataclass(frozen=True)
class RobotRow:
    """One robot's measurements (see the module docstring)."""

    robot: str
    joints: int
    natural_mass_kg: float
    cal_timestep: float  #: s
    ke_error_10: float  #: relative
    ke_error_500: float
    max_dx_rel: float
    force_err_rel: float
    peak_torque_ratio: float
    real_time_factor: float
    inner_loop: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def robot_row(robot: str | None = None, duration: float | None = None, **arm: Any) -> RobotRow:
    """Measure one robot (module docstring); ``duration`` [s] shortens the compare run."""
    from ..arm.calibration import calibrate
    from ..studies.compare import compare

    sc = nominal_scenario(robot, **arm)
    cfg = sc.arm
    errs = []
    for ke in CAL_KE:
        cal = calibrate(cfg.robot, ke, CAL_BE, timestep=CAL_TIMESTEP, config=cfg)
        errs.append(cal.ke_error)
    t0 = time.perf_counter()
    res = compare(sc, duration=duration)
    wall = time.perf_counter() - t0
    simulated = duration if duration is not None else sc.run.duration
    arm_m = res.arm
    peak = max(arm_m.get("peak_torque_ratio") or [0.0])
    return RobotRow(cfg.robot, len(arm_m.get("peak_torque_ratio") or ()),
                    float(arm_m.get("natural_mass_kg", float("nan"))), CAL_TIMESTEP,
                    float(errs[0]), float(errs[1]), float(res.max_dx_rel or float("nan")),
                    float(res.force_err_rel), float(peak), simulated / wall,
                    str(arm_m.get("inner_loop", "")))


def table(rows: list[RobotRow]) -> str:
    """A Markdown table of the rows."""
    head = ("| robot | joints | natural mass [kg] | ke err @10 | ke err @500 | max_dx_rel | "
            "force_err_rel | peak tau/limit | real-time factor |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    body = [f"| {r.robot} | {r.joints} | {r.natural_mass_kg:.3f} | {r.ke_error_10:+.1e} | "
            f"{r.ke_error_500:+.1e} | {r.max_dx_rel:.2e} | {r.force_err_rel:.2e} | "
            f"{r.peak_torque_ratio:.3f} | {r.real_time_factor:.1f} |" for r in rows]
    return "\n".join([head, *body])


def main(argv: list[str] | None = None) -> int:
    """``python -m hyforce_mj.studies.robots [NAME ...]``: the table (every robot that runs
    when no name is given)."""
    import sys

    from ..scenario.arm import ROBOT_NAMES

    names = list(argv if argv is not None else sys.argv[1:]) or list(ROBOT_NAMES)
    rows = []
    for n in names:
        try:
            rows.append(robot_row(n))
        except Exception as e:  # noqa: BLE001 (a study: one robot's failure is its row)
            print(f"| {n} | failed: {type(e).__name__}: {str(e).splitlines()[0]} |", flush=True)
            continue
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
