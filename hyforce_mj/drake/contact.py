"""The plate's contact law on the Drake arm, and the adapter that reads it from a scenario.

* ``"kelvin_voigt"`` (default): ``f = max(0, ke x1 + be x2)``, SAP (see
  :mod:`hyforce_mj.drake.model`);
* ``"hunt_crossley"``: ``f = max(0, ke x1 (1 + d x2))``, d = ``dissipation`` [s/mm], Drake's
  native Hunt-Crossley point contact (the ``kSimilar`` approximation, per geometry
  ``point_contact_stiffness = 2 ke`` and ``hunt_crossley_dissipation = d``: equal stiffnesses
  average the two dissipations). Measured with the press test: ``k = 10.000006 N/mm``,
  ``d = 0.0199999 s/mm`` for 10, 0.02, residual 4.5e-6 N, against the *end-of-step* state, as
  for Kelvin-Voigt (``kLagged`` and ``kTamsi`` gave the same fit).

The scenario keys ``[environment] model`` and ``dissipation`` belong to the reduced model's
Hunt-Crossley work (another change); :func:`surface_law` reads them if the scenario has them
(``getattr``, defaults ``"kelvin_voigt"`` and 0) and nothing else here depends on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError

MODELS: tuple[str, ...] = ("kelvin_voigt", "hunt_crossley")  #: what the Drake arm runs


@dataclass(frozen=True, slots=True)
class SurfaceLaw:
    """The plate's law: ``model`` (MODELS), ke [N/mm], be [N*s/mm] (Kelvin-Voigt), dissipation
    d [s/mm] (Hunt-Crossley)."""

    model: str
    ke: float
    be: float
    dissipation: float = 0.0

    def force(self, x1: float, x2: float) -> float:
        """The law's force [N] at penetration x1 [mm] and rate x2 [mm/s] (0 without contact)."""
        if x1 <= 0.0:
            return 0.0
        if self.model == "hunt_crossley":
            return max(0.0, self.ke * x1 * (1.0 + self.dissipation * x2))
        return max(0.0, self.ke * x1 + self.be * x2)


def surface_law(env: Any, engine: str = "drake") -> SurfaceLaw:
    """The adapter: ``[environment]``'s ke, be and, where the scenario has them, ``model`` and
    ``dissipation``; a model ``engine`` cannot run is refused in one line naming
    ``environment.model`` (MuJoCo has Kelvin-Voigt only; the Drake arm no hydroelastic plate
    yet)."""
    model = str(getattr(env, "model", "kelvin_voigt") or "kelvin_voigt")
    d = float(getattr(env, "dissipation", 0.0) or 0.0)
    if model != "kelvin_voigt" and engine != "drake":
        raise ScenarioError("environment.model", f"{model!r} is not available on arm.engine = "
                                                 f"{engine!r} (MuJoCo's contact is Kelvin-Voigt "
                                                 "only); use arm.engine = 'drake'")
    if model not in MODELS:
        raise ScenarioError("environment.model", f"{model!r} is not available on the Drake arm "
                                                 f"(valid there: {', '.join(MODELS)})")
    if not (math.isfinite(d) and d >= 0.0):
        raise ScenarioError("environment.dissipation", f"must be finite and >= 0, got {d}")
    return SurfaceLaw(model, float(env.ke), float(env.be), d)
