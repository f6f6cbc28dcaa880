"""The robust design's result: the conditions met over the box, and its text output.

Forces in N, lengths in mm, velocities in mm/s; ke [N/mm], be [N*s/mm].
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .conditions import _witness


@dataclass(frozen=True, slots=True)
class Condition:
    """One of the paper's conditions, made uniform over the box."""

    name: str  #: e.g. "kf < k+ (Q_f > 0)"
    field: str  #: the design field it constrains
    bound: float  #: the worst value over the box (certified; N, mm, mm/s or -)
    ke: float  #: worst-case plant [N/mm]
    be: float  #: worst-case plant [N*s/mm]
    margin: float  #: distance of the chosen value to ``bound`` (> 0: met at every plant)
    gap: float  #: |bound - value at (ke, be)|: how far the certified bound may be from the
    #: true extreme (0: attained, e.g. at a corner where the quantity is monotone in ke, be)
    boxes: int  #: sub-boxes examined by the branch and bound (1: the first enclosure was exact)


@dataclass(frozen=True, slots=True)
class RobustDesign:
    """The robust design. Forces in N, lengths in mm, velocities in mm/s."""

    ke_range: tuple[float, float]  #: [N/mm]
    be_range: tuple[float, float]  #: [N*s/mm]
    fd: float
    kp: float
    kd: float
    mass: float
    p1: float
    p2: float
    certificate: str  #: "per-plant" | "fixed" (the eigenvalue ratio of each plant's P_f)
    reference: tuple[float, float]  #: (ke, be) whose midpoint B/A is kf ("per-plant")
    ratio_range: tuple[float, float]  #: p1/p2 of the plants' P_f over the box (min, max)
    kf_range: tuple[float, float]  #: inside every plant's own Q_f > 0 interval
    kf: float
    v_max: float  #: smallest v* over the box: admissible impact velocity at every plant
    gamma1_range: tuple[float, float]
    gamma2_range: tuple[float, float]
    x1d_min: float
    x1d: float
    gamma1: float
    gamma2: float
    conditions: tuple[Condition, ...]

    def plant_ratio(self, ke: float, be: float) -> float:
        """p1/p2 of the P_f certifying the plant (ke [N/mm], be [N*s/mm])."""
        if self.certificate == "fixed":
            return self.p1 / self.p2
        m = self.mass
        return 1.0 / _witness(self.kf, ke / m, (be / ke) ** 2)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        d["conditions"] = [asdict(c) for c in self.conditions]
        return d


def describe(rd: RobustDesign) -> list[str]:
    """What a human-readable ``hyforce design --ke LO:HI --be LO:HI`` prints."""
    ke, be = rd.ke_range, rd.be_range
    lines = [
        f"robust design for ke in [{ke[0]:g}, {ke[1]:g}] N/mm, be in [{be[0]:g}, {be[1]:g}] "
        f"N*s/mm, fd = {rd.fd:g} N, kp = {rd.kp:g}, kd = {rd.kd:g}, mass = {rd.mass:g} N*s^2/mm",
        f"  certificate   {rd.certificate}: each plant's P_f has p1/p2 in "
        f"[{rd.ratio_range[0]:.6g}, {rd.ratio_range[1]:.6g}]"
        + (f" (kf = midpoint at ke = {rd.reference[0]:.6g}, be = {rd.reference[1]:.6g})"
           if rd.certificate == "per-plant" else ""),
        f"  kf            {rd.kf:.6g}   inside every plant's Q_f > 0 interval "
        f"({rd.kf_range[0]:.6g}, {rd.kf_range[1]:.6g})",
        f"  v* (max impact velocity at every plant)  {rd.v_max:.6g} mm/s",
        f"  gamma1        {rd.gamma1:.6g} N   range [{rd.gamma1_range[0]:.6g}, "
        f"{rd.gamma1_range[1]:.6g}]",
        f"  gamma2        {rd.gamma2:.6g} N   range [{rd.gamma2_range[0]:.6g}, "
        f"{rd.gamma2_range[1]:.6g}]",
        f"  x1d           {rd.x1d:.6g} mm   (x1d_min = {rd.x1d_min:.6g} mm)",
        "  conditions (worst plant, margin):",
    ]
    for c in rd.conditions:
        lines.append(f"    {c.name:<52} worst {c.bound:.6g} at ke={c.ke:.6g}, be={c.be:.6g}; "
                     f"margin {c.margin:.4g}")
    return lines
