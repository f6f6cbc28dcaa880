"""The plate's contact law on the Drake arm, and the adapter that reads it from a scenario.

* ``"kelvin_voigt"`` (default): ``f = max(0, ke x1 + be x2)``, SAP (see
  :mod:`hyforce_mj.drake.model`);
* ``"hunt_crossley"``: ``f = max(0, ke x1 (1 + d x2))``, d = ``dissipation`` [s/mm], Drake's
  native Hunt-Crossley point contact (the ``kSimilar`` approximation, per geometry
  ``point_contact_stiffness = 2 ke`` and ``hunt_crossley_dissipation = d``: equal stiffnesses
  average the two dissipations). Measured with the press test: ``k = 10.000006 N/mm``,
  ``d = 0.0199999 s/mm`` for 10, 0.02, residual 4.5e-6 N, against the *end-of-step* state, as
  for Kelvin-Voigt (``kLagged`` and ``kTamsi`` gave the same fit);
* ``"hydroelastic"``: a compliant-hydroelastic half-space plate (``hydroelastic_modulus`` E,
  ``slab_thickness`` h, Hunt-Crossley ``dissipation``) under a rigid-hydroelastic tip sphere
  (mesh resolution r/40), ``kSimilar``: ``f = (E/h) pi x1^2 (r - x1/3) (1 + d x2)``, the
  sphere's mesh within 0.2 % of it at x1 = 2 mm, 2 % at 0.2 mm (resolution 0.5 mm, r = 20 mm;
  4 mm resolution: 3 % and 28 %). Not affine: the same-step force is Drake's own, iterated.

The scenario keys ``[environment] model`` and ``dissipation`` belong to the reduced model's
Hunt-Crossley work (another change); :func:`surface_law` reads them if the scenario has them
(``getattr``, defaults ``"kelvin_voigt"`` and 0) and nothing else here depends on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError

MODELS: tuple[str, ...] = ("kelvin_voigt", "hunt_crossley", "hydroelastic")  #: Drake's


@dataclass(frozen=True, slots=True)
class SurfaceLaw:
    """The plate's law: ``model`` (MODELS), ke [N/mm], be [N*s/mm] (Kelvin-Voigt), dissipation
    d [s/mm] (Hunt-Crossley, also the hydroelastic plate's), the hydroelastic plate's modulus
    E [N/mm^2] and slab thickness h [mm], and the tip radius r [mm] (hydroelastic)."""

    model: str
    ke: float
    be: float
    dissipation: float = 0.0
    hydroelastic_modulus: float = 0.0
    slab_thickness: float = 0.0
    tip_radius: float = 0.0

    def force(self, x1: float, x2: float) -> float:
        """The law's force [N] at penetration x1 [mm] and rate x2 [mm/s] (0 without contact);
        hydroelastic: a rigid sphere in the compliant slab, pressure ``E z/h`` at depth z, so
        ``f = (E/h) V_cap (1 + d x2)``, ``V_cap = pi x1^2 (r - x1/3)`` (the cap's volume)."""
        if x1 <= 0.0:
            return 0.0
        if self.model == "hunt_crossley":
            return max(0.0, self.ke * x1 * (1.0 + self.dissipation * x2))
        if self.model == "hydroelastic":
            cap = math.pi * x1 * x1 * (self.tip_radius - x1 / 3.0)
            return max(0.0, self.hydroelastic_modulus / self.slab_thickness * cap
                       * (1.0 + self.dissipation * x2))
        return max(0.0, self.ke * x1 + self.be * x2)


def surface_law(env: Any, engine: str = "drake", tip_radius: float = 20.0) -> SurfaceLaw:
    """The adapter: ``[environment]``'s ke, be and, where the scenario has them, ``model`` and
    ``dissipation`` (and ``hydroelastic_modulus`` [N/mm^2], ``slab_thickness`` [mm] for
    ``"hydroelastic"``; ``tip_radius`` [mm] the arm's); a model ``engine`` cannot run is
    refused in one line naming ``environment.model`` (MuJoCo has Kelvin-Voigt only)."""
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
    if model != "hydroelastic":
        return SurfaceLaw(model, float(env.ke), float(env.be), d)
    vals = []
    for key in ("hydroelastic_modulus", "slab_thickness"):
        v = getattr(env, key, None)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ScenarioError(f"environment.{key}", f"must be a number > 0 with model = "
                                                      f"'hydroelastic', got {v!r}")
        vals.append(float(v))
    return SurfaceLaw(model, float(env.ke), float(env.be), d, vals[0], vals[1], tip_radius)
