"""Kelvin-Voigt contact along the normal (paper eq. 5). Units: N, mm, s.

``x1`` is the penetration (``x1 < 0``: out of contact), ``x2 = x1'``::

    bilateral  : fc = ke*x1 + be*x2          if x1 >= 0, else 0   (the paper's model)
    unilateral : fc = max(0, ke*x1 + be*x2)  if x1 >= 0, else 0   (a surface cannot pull)

In the bilateral model the force may become negative (the surface pulls the tool) while
``x1 >= 0``; the unilateral model clips it at zero, which is what a physics engine does.

Hunt-Crossley contact (``HuntCrossley``, ``[environment] model = "hunt_crossley"``): the
damping scales with the penetration, always unilateral::

    fc = max(0, ke*x1*(1 + dissipation*x2))   if x1 > 0, else 0   (dissipation [s/mm])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

ContactKind = Literal["bilateral", "unilateral"]
CONTACT_KINDS: tuple[str, ...] = ("bilateral", "unilateral")
#: ``[environment] model``: the contact laws a scenario may name ("hydroelastic": reserved for
#: the Drake arm)
CONTACT_MODELS: tuple[str, ...] = ("kelvin_voigt", "hunt_crossley", "hydroelastic")


@dataclass(frozen=True, slots=True)
class KelvinVoigt:
    """Viscoelastic surface: stiffness ``ke`` [N/mm], damping ``be`` [N*s/mm]."""

    ke: float
    be: float
    kind: ContactKind = "bilateral"


@dataclass(frozen=True, slots=True)
class HuntCrossley:
    """Hunt-Crossley surface (K. H. Hunt, F. R. E. Crossley, J. Appl. Mech. 42, 1975):
    static stiffness ``ke`` [N/mm], ``dissipation`` [s/mm];
    ``fc = max(0, ke*x1*(1 + dissipation*x2))`` for ``x1 > 0``, else 0 [N]."""

    ke: float
    dissipation: float

    def force(self, x1: float, x2: float) -> float:
        """The contact force [N] at penetration ``x1`` [mm], velocity ``x2`` [mm/s]."""
        if not x1 > 0.0:
            return 0.0
        return max(0.0, self.ke * x1 * (1.0 + self.dissipation * x2))

    def restitution(self, v_in: float) -> float:
        """The coefficient of restitution ``e = -v_out/v_in`` of a free impact (no input) at
        ``v_in`` [mm/s] > 0, from the first integral of ``m x'' = -ke x (1 + d x')``
        (Marhefka & Orin, IEEE Trans. SMC-A 29(6), 1999): ``d v - ln(1 + d v)`` takes the
        same value at entry and exit, the exit velocity lying in ``(-1/d, 0)``; independent
        of the mass and of ``ke``; 1 for ``d = 0``. For small ``d v_in``,
        ``e ~ 1 - (2/3) d v_in`` (Hunt & Crossley 1975)."""
        d = self.dissipation
        if d == 0.0 or v_in <= 0.0:
            return 1.0
        target = d * v_in - math.log1p(d * v_in)
        lo, hi = -1.0 / d, 0.0  # g(v) = d v - ln(1 + d v) falls from +inf to 0 on (lo, hi)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if d * mid - math.log1p(d * mid) > target:
                lo = mid
            else:
                hi = mid
        return -0.5 * (lo + hi) / v_in

    def linearized_be(self, x1: float) -> float:
        """``d fc / d x2`` at penetration ``x1`` [mm] (in contact): the Kelvin-Voigt damping
        [N*s/mm] the surface has there, ``ke*dissipation*x1`` (at the force loop's equilibrium
        ``x1 = fd/ke``: ``dissipation*fd``)."""
        return self.ke * self.dissipation * max(x1, 0.0)



@dataclass(frozen=True, slots=True)
class SurfaceStep:
    """``[environment] step = { t = 2.0, ke = 25, be = 0.3 }``: at time ``t`` [s] the surface
    becomes ``ke`` [N/mm], ``be`` [N*s/mm] (the changing-stiffness experiment). The force
    jumps with it (``fc = ke*x1 + be*x2`` of the new surface at the same state); the
    controller is not told."""

    t: float
    ke: float
    be: float

    def to_dict(self) -> dict[str, float]:
        return {"t": self.t, "ke": self.ke, "be": self.be}


def surface_step_from_dict(raw: object, ke: float, be: float, duration: float,
                           error: type[Exception], name: str = "environment.step"
                           ) -> SurfaceStep:
    """Validate ``{t, ke, be}`` (ke, be default to the surface before the step; 0 < t <
    duration); a bad value raises ``error(field, message)`` naming it."""
    if not isinstance(raw, dict):
        raise error(name, f"must be a table {{ t = ..., ke = ..., be = ... }}, got {raw!r}")
    valid = ("t", "ke", "be")
    vals = {"ke": ke, "be": be}
    for k, v in raw.items():
        if k not in valid:
            raise error(f"{name}.{k}", f"unknown key; valid keys: {', '.join(valid)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v == v \
                or v in (float("inf"), float("-inf")):
            raise error(f"{name}.{k}", f"must be a finite number, got {v!r}")
        vals[k] = float(v)
    if "t" not in vals:
        raise error(f"{name}.t", "required: the time of the step [s]")
    if not 0.0 < vals["t"] < duration:
        raise error(f"{name}.t", f"must be inside the run, 0 < t < run.duration = "
                                 f"{duration:g} s, got {vals['t']:g}")
    for k in ("ke", "be"):
        if not vals[k] > 0:
            raise error(f"{name}.{k}", f"must be > 0, got {vals[k]:g}")
    return SurfaceStep(vals["t"], vals["ke"], vals["be"])
