"""The [controller] section resolved: the affine law's tables and start mode, the design keys, and
the design step (``design = "auto"``: Lemma 5.1 + Sec. V for the controller's belief;
``"robust"``: one design over the box), with the way out of a refused gain.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from ..core.affine import AffineController, parse
from ..core.design import Design, DesignRequest, design
from ..core.robust import RobustDesign, robust_design
from ..errors import DesignError, ScenarioError
from .schema import ControllerConfig, EnvironmentConfig, PlantConfig

_AFFINE_TABLES = ("mode", "guard")


#: [controller] keys an affine law takes (its modes' coefficients are the law)
_AFFINE_KEYS = {"law", "design", "fd", "x1d"}


def _split_affine(raw: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """``raw`` without the affine law's tables (and, with law = "affine", without
    initial.q, which may name a mode): (the rest, the tables, the given initial.q or None)."""
    ctrl = raw.get("controller")
    if not isinstance(ctrl, dict):
        return raw, {}, None
    tables = {k: ctrl[k] for k in _AFFINE_TABLES if k in ctrl}
    affine = ctrl.get("law") == "affine"
    init = raw.get("initial")
    q_given = init.get("q") if affine and isinstance(init, dict) else None
    if not tables and q_given is None:
        return raw, tables, None
    out = dict(raw)
    out["controller"] = {k: v for k, v in ctrl.items() if k not in _AFFINE_TABLES}
    if q_given is not None:
        out["initial"] = {k: v for k, v in init.items() if k != "q"}  # type: ignore[union-attr]
    return out, tables, q_given


def _affine(c: ControllerConfig, given: set[str], tables: dict[str, Any],
            q_given: Any) -> AffineController | None:
    """The affine controller (law = "affine"), after checking the keys that go with it."""
    if c.law != "affine":
        for k in _AFFINE_TABLES:
            if k in tables:
                raise ScenarioError(f"controller.{k}", f"used only with law = 'affine' "
                                                       f"(law = '{c.law}')")
        return None
    for k in sorted(given - _AFFINE_KEYS):
        raise ScenarioError(f"controller.{k}", "not used with law = 'affine' (the modes' "
                                               "coefficients are the law)")
    if c.design != "manual":
        raise ScenarioError("controller.design", "must be 'manual' with law = 'affine' (the "
                                                 f"coefficients are given), got '{c.design}'")
    if c.fd is None:
        raise ScenarioError("controller.fd", "required (desired contact force, N: what the "
                                             "metrics judge the law against)")
    return parse(tables.get("mode"), tables.get("guard"))


def _initial_mode(ctrl: AffineController, q: Any) -> int:
    """initial.q of an affine law: a mode's 0-based index or its name (default 0)."""
    if q is None:
        return 0
    if isinstance(q, str):
        if q not in ctrl.modes:
            raise ScenarioError("initial.q", f"unknown mode {q!r}; modes: {', '.join(ctrl.modes)}")
        return ctrl.modes.index(q)
    if isinstance(q, float) and q.is_integer():
        q = int(q)
    if isinstance(q, bool) or not isinstance(q, int) or not 0 <= q < len(ctrl.modes):
        raise ScenarioError("initial.q", f"must be a mode name or an index 0..{len(ctrl.modes) - 1}"
                                         f", got {q!r}")
    return q


_DESIGN_KEYS = {"design_ke": "auto", "design_be": "auto", "ke_range": "robust",
                "be_range": "robust", "certificate": "robust"}


def _check_design_keys(c: ControllerConfig, given: set[str]) -> None:
    """design_ke/design_be only with design = "auto"; the box only with "robust"."""
    for key, mode in _DESIGN_KEYS.items():
        if key in given and c.design != mode:
            raise ScenarioError(f"controller.{key}", f"used only with design = '{mode}' "
                                                     f"(design = '{c.design}')")
    if c.design == "robust":
        for key, unit in (("ke_range", "N/mm"), ("be_range", "N*s/mm")):
            if key not in given:
                raise ScenarioError(f"controller.{key}", f"required with design = 'robust' "
                                                         f"([lo, hi], {unit})")


def _designed(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig
              ) -> tuple[ControllerConfig, Design | None, RobustDesign | None]:
    """``c`` with the gains design = "auto" or "robust" chooses (unchanged for "manual")."""
    fd = float(c.fd or 0.0)
    if c.design == "auto":
        # the controller's belief (default: the truth); the plant keeps [environment]
        ke = env.ke if c.design_ke is None else c.design_ke
        be = env.be if c.design_be is None else c.design_be
        des = design(DesignRequest(
            ke=ke, be=be, fd=fd, kp=c.kp, kd=c.kd, p1=c.p1, p2=c.p2,
            mass=plant.mass, kf=c.kf, x1d=c.x1d, gamma1=c.gamma1, gamma2=c.gamma2))
        return (replace(c, kf=des.kf, x1d=des.x1d, gamma1=des.gamma1, gamma2=des.gamma2,
                        design_ke=ke, design_be=be), des, None)
    if c.design == "robust":
        rob = robust_design(c.ke_range, c.be_range, fd, c.kp, c.kd, c.p1, c.p2,
                            plant.mass, c.kf, c.x1d, c.gamma1, c.gamma2, c.certificate)
        return replace(c, kf=rob.kf, x1d=rob.x1d, gamma1=rob.gamma1, gamma2=rob.gamma2), None, rob
    return c, None, None


#: the gains the design chooses when they are not given, and their units
_DESIGNED = {"kf": "", "x1d": " mm", "gamma1": " N", "gamma2": " N"}


def _let_design_choose(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig,
                       field: str) -> str:
    """How to get out of a design refusal of a given gain: "; to let the design choose it:
    ..." when removing that gain (and then any other given gain the design refuses next)
    makes the design succeed, naming what it would choose; "" otherwise."""
    freed: list[str] = []
    while field in _DESIGNED and getattr(c, field) is not None and field not in freed:
        freed.append(field)
        free: dict[str, Any] = {field: None}
        c = replace(c, **free)
        try:
            chosen = _designed(c, env, plant)[0]
        except DesignError as e:
            field = e.field
            continue
        values = ", ".join(f"{k} = {getattr(chosen, k):.4g}{_DESIGNED[k]}" for k in freed)
        none = ", ".join(f"'{k}': None" for k in freed)
        keys = " and ".join(freed)
        return (f"; to let the design choose {'it' if len(freed) == 1 else 'them'} ({values}): "
                f"with_values(controller={{{none}}}) or remove {keys} from the file's "
                "[controller]")
    return ""


def _resolve_controller(c: ControllerConfig, env: EnvironmentConfig, plant: PlantConfig
                        ) -> tuple[ControllerConfig, Design | None, RobustDesign | None]:
    """Fill or check gains; every failure names the field."""
    need = ["fd", "kf", "x1d"] + (["gamma1", "gamma2"] if c.law == "hybrid" else [])
    if c.law == "threshold":
        need += ["gamma"] if c.gamma is not None else ["gamma2"]
    if c.design in ("auto", "robust") and c.fd is None:
        raise ScenarioError("controller.fd", "required (desired contact force, N)")
    try:
        c, des, rob = _designed(c, env, plant)
    except DesignError as e:
        raise DesignError(f"controller.{e.field}",
                          e.message + _let_design_choose(c, env, plant, e.field)) from None
    for k in need:
        if getattr(c, k) is None:
            raise ScenarioError(f"controller.{k}", f"required for law = '{c.law}' unless "
                                                   "design = 'auto' or 'robust'")
    if c.law == "hybrid" and not c.gamma1 < c.gamma2:  # type: ignore[operator]
        raise ScenarioError("controller.gamma1",
                            f"must be < controller.gamma2 (got {c.gamma1:g} >= {c.gamma2:g})")
    if c.law == "threshold" and c.gamma is None:
        c = replace(c, gamma=c.gamma2)
    return c, des, rob
