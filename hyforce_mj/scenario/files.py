"""Scenario files: the shipped scenarios (package data, found by name), ``load`` (TOML, validated)
and ``to_dict`` (the resolved document, for provenance).
"""

from __future__ import annotations

import copy
import hashlib
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..core.contact import SurfaceStep
from ..errors import ScenarioError
from ..errors import suggest as _suggest
from .controller import _AFFINE_KEYS
from .model import Scenario, from_dict
from .schema import SECTIONS

SHIPPED = Path(__file__).resolve().parents[1] / "scenarios"  #: the scenarios shipped with the package


def shipped() -> list[str]:
    """Names of the shipped scenarios (``load(name)`` finds them from any directory)."""
    return sorted(p.stem for p in SHIPPED.glob("*.toml"))


def resolve(path: str | Path) -> Path:
    """``path`` itself if it exists; else a shipped scenario named by it (``paper_nominal``,
    ``paper_nominal.toml`` or ``scenarios/paper_nominal.toml``); else ``path`` unchanged."""
    p = Path(path)
    if p.exists():
        return p
    cand = SHIPPED / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if cand.is_file() and p.parent in (Path("."), Path("scenarios")):
        return cand
    return p


def load(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file (or a shipped scenario by name, see
    :func:`resolve`)."""
    p = resolve(path)
    try:
        text = p.read_bytes()
    except FileNotFoundError:
        if p.parent in (Path("."), Path("scenarios")):  # a shipped name, mistyped?
            raise ScenarioError(str(path), "no such file" + _suggest(
                p.stem if p.suffix == ".toml" else p.name, shipped(), "shipped scenarios")
                ) from None
        raise ScenarioError(str(path), "no such file (shipped scenarios: "
                            f"{', '.join(shipped())})") from None
    except OSError as e:
        raise ScenarioError(str(path), f"cannot read: {e.strerror}") from None
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(str(path), "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(path), f"malformed TOML: {e}") from None
    _anchor_paths(raw, p.parent)
    return from_dict(raw, name=p.stem, source_hash=hashlib.sha256(text).hexdigest())


def _anchor_paths(raw: dict[str, Any], base: Path) -> None:
    """``arm.urdf``, ``arm.mjcf`` and ``arm.package_dirs`` relative to the scenario file's
    folder are made absolute (the resolved document then reloads from anywhere)."""
    arm = raw.get("arm")
    if not isinstance(arm, dict):
        return
    for key in ("urdf", "mjcf"):
        if isinstance(arm.get(key), str) and arm[key] and not Path(arm[key]).is_absolute():
            arm[key] = str((base / arm[key]).resolve())
    dirs = arm.get("package_dirs")
    if isinstance(dirs, list):
        arm["package_dirs"] = [str((base / d).resolve()) if isinstance(d, str) and d
                               and not Path(d).is_absolute() else d for d in dirs]


def as_scenario(scenario: Scenario | str | Path) -> Scenario:
    """``scenario`` itself, or the scenario file at that path (:func:`load`)."""
    return scenario if isinstance(scenario, Scenario) else load(scenario)


def to_dict(sc: Scenario) -> dict[str, Any]:
    """The scenario with resolved values (designed gains filled in; None dropped)."""
    out: dict[str, Any] = {}
    for sec in SECTIONS:
        obj = getattr(sc, sec)
        out[sec] = {f.name: list(v) if isinstance(v, tuple) else v.to_dict()
                    if isinstance(v, SurfaceStep) else v
                    for f in fields(obj) if (v := getattr(obj, f.name)) is not None}
    if sc.controller.design != "robust":
        out["controller"].pop("certificate", None)
    env = out["environment"]
    if env.get("model") == "kelvin_voigt":
        env.pop("model")  # the default, as before the key existed
    elif env.get("model") == "hunt_crossley":
        env.pop("be", None)  # not a Hunt-Crossley parameter (scenario.contact_model)
    if sc.affine is not None:  # only its own keys: the document reloads (from_dict) as it is
        out["controller"] = {k: v for k, v in out["controller"].items() if k in _AFFINE_KEYS}
        out["controller"].update(sc.affine.to_tables())
    if "arm" in sc.raw:
        out["arm"] = copy.deepcopy(sc.raw["arm"])
    if sc.task is not None:
        out["task"] = sc.task.to_dict()
    if "sensor" in sc.raw:
        out["sensor"] = sc.sensor.to_dict()
    return out
