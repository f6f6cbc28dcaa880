"""``[environment] model``: which contact law the surface follows, and the keys each law takes.

* ``"kelvin_voigt"`` (default): ``ke`` [N/mm], ``be`` [N*s/mm]; ``fc = ke*x1 + be*x2``
  (bilateral) or ``max(0, ...)`` (unilateral, ``plant.contact``); the only law with
  ``environment.step``.
* ``"hunt_crossley"``: ``ke`` [N/mm], ``dissipation`` [s/mm] (required, >= 0; 0 is an
  undamped spring); ``fc = max(0, ke*x1*(1 + dissipation*x2))`` for ``x1 > 0``
  (``core.contact.HuntCrossley``), unilateral by definition: ``plant.contact`` runs as
  "unilateral" (a note says so when the file gives "bilateral"). ``be`` is refused: the
  surface has no Kelvin-Voigt damping; with ``design = "auto"`` the belief the design is made
  for is ``controller.design_be`` (required there). Runs on the reduced model (its own
  integrator, ``reduced.hunt_crossley``) and not on the MuJoCo arm (MuJoCo has no
  Hunt-Crossley contact: refused when the arm plant is built, ``loop.resolve``).
* ``"hydroelastic"``: the Drake arm only (``arm.engine = "drake"``): a compliant-hydroelastic
  plate of ``hydroelastic_modulus`` E [N/mm^2] and ``slab_thickness`` h [mm] (both required
  there, refused with the other models) with Hunt-Crossley ``dissipation`` [s/mm] (default 0;
  see :mod:`hyforce_mj.drake.contact`); ``be`` refused as for Hunt-Crossley. Refused on the
  reduced model here and on the MuJoCo arm when it is built.
"""

from __future__ import annotations

from dataclasses import replace

from ..errors import ScenarioError
from .schema import ControllerConfig, EnvironmentConfig, PlantConfig

KV, HC, HYDRO = "kelvin_voigt", "hunt_crossley", "hydroelastic"

#: the plants (and engines) that run each model, for the refusals' one line
SUPPORTED_BY = {KV: "the reduced model and the MuJoCo arm",
                HC: "the reduced model and the Drake arm ([arm] engine = 'drake')",
                HYDRO: "the Drake arm only ([arm] engine = 'drake')"}


def check_contact_model(env: EnvironmentConfig, env_keys: set[str], plant: PlantConfig,
                        ctrl: ControllerConfig, ctrl_keys: set[str], contact_given: bool = False
                        ) -> tuple[PlantConfig, list[str]]:
    """The cross-key checks of ``[environment] model`` (module docstring); returns the plant
    (contact unilateral under Hunt-Crossley) and the notes of what changed. Raises
    ``ScenarioError`` naming the key."""
    notes: list[str] = []
    model = env.model
    hydro_keys = {"hydroelastic_modulus", "slab_thickness"}
    if model != HYDRO and hydro_keys & env_keys:
        key = sorted(hydro_keys & env_keys)[0]
        raise ScenarioError(f"environment.{key}", f"only with model = 'hydroelastic', got "
                                                  f"model = {model!r}")
    if model == KV:
        if "dissipation" in env_keys:
            raise ScenarioError("environment.dissipation",
                                "only with model = 'hunt_crossley' (or 'hydroelastic'); a "
                                "Kelvin-Voigt surface's damping is environment.be")
        return plant, notes
    if "step" in env_keys:
        raise ScenarioError("environment.step", f"only with model = 'kelvin_voigt', got "
                                                f"model = {model!r}")
    if model == HYDRO:
        if plant.kind == "reduced":
            raise ScenarioError("environment.model", "'hydroelastic' runs on "
                                f"{SUPPORTED_BY[HYDRO]}, not on the reduced model (it "
                                "supports 'kelvin_voigt' and 'hunt_crossley')")
        for key in sorted(hydro_keys - env_keys):
            raise ScenarioError(f"environment.{key}", "required with model = 'hydroelastic' "
                                                      "(> 0; modulus N/mm^2, thickness mm)")
        _refuse_be(env_keys, ctrl, ctrl_keys, "a hydroelastic")
        return replace(plant, contact="unilateral"), notes
    # Hunt-Crossley
    if "dissipation" not in env_keys:
        raise ScenarioError("environment.dissipation", "required with model = 'hunt_crossley' "
                                                       "[s/mm] (>= 0; 0: an undamped spring)")
    _refuse_be(env_keys, ctrl, ctrl_keys, "a Hunt-Crossley")
    if plant.contact != "unilateral" and contact_given:
        notes.append(f"plant.contact: {plant.contact!r} runs as 'unilateral' with "
                     "environment.model = 'hunt_crossley' (fc = max(0, ke*x1*(1 + d*x2)))")
    return replace(plant, contact="unilateral"), notes


def _refuse_be(env_keys: set[str], ctrl: ControllerConfig, ctrl_keys: set[str],
               what: str) -> None:
    """A non-Kelvin-Voigt surface has no ``be``; an auto design needs the belief's
    ``controller.design_be``."""
    if "be" in env_keys:
        raise ScenarioError("environment.be", f"not a parameter of {what} surface (its damping "
                                              "is ke*dissipation*x1); the Kelvin-Voigt damping "
                                              "a design assumes goes in controller.design_be")
    if ctrl.design == "auto" and "design_be" not in ctrl_keys and ctrl.law != "affine":
        raise ScenarioError("controller.design_be", f"required with design = 'auto' on {what} "
                                                    "surface: the design is made for a "
                                                    "Kelvin-Voigt belief (design_ke defaults to "
                                                    "environment.ke)")


def refuse_unsupported(env: EnvironmentConfig, where: str) -> None:
    """Refuse ``env``'s model on ``where`` ("reduced" | "mujoco") in one line naming
    ``environment.model`` and the engine that supports it."""
    model = env.model
    if where == "mujoco" and model != KV:
        why = ("MuJoCo has no Hunt-Crossley contact" if model == HC
               else "MuJoCo has no hydroelastic contact")
        raise ScenarioError("environment.model", f"{model!r} does not run on the MuJoCo arm "
                                                 f"({why}); it runs on {SUPPORTED_BY[model]}")
    if where == "reduced" and model == HYDRO:
        raise ScenarioError("environment.model", f"'hydroelastic' does not run on the reduced "
                                                 f"model; it runs on {SUPPORTED_BY[HYDRO]}")
