"""``[arm]`` scenario section: the MuJoCo arm's parameters, validated once.

Units (the paper's, as everywhere user-facing): lengths mm, time s, gains 1/s^2 and 1/s
(the held task directions and the posture are acceleration-level PD laws,
``a = -k*e - d*e'``, so translation and rotation share one pair of gains).

==========================  =================  =========  ==========================================
key                         default            unit       meaning
==========================  =================  =========  ==========================================
robot                       "panda"            -          an arm of example-robot-data by its loader
                                                          name (ROBOT_NAMES; ``hyforce robots``;
                                                          another loader of the installed package
                                                          is derived when the arm is built)
urdf                        (alternative)      -          your robot's URDF (relative: to the
                                                          scenario file); excludes robot and mjcf
mjcf                        (alternative)      -          your robot's MJCF (MuJoCo XML), same rules
package_dirs                []                 -          folders searched for package:// meshes
tool_frame                  (urdf/mjcf)        -          link (URDF) or body/site (MJCF) whose
                                                          origin is the tip-sphere centre, z axis
                                                          the approach axis
joints                      chain to the tool  -          the controlled joints (others held at 0)
home                        searched           rad        start posture / IK seed (one per joint)
plate_position              robot default      mm         a point of the plate's surface (world)
plate_normal                [0, 0, 1]          -          outward surface normal (normalised)
plate_tilt_deg              (alternative)      deg        normal tilted from +z by this angle ...
plate_tilt_azimuth_deg      0                  deg        ... towards the world direction at this
                                                          azimuth (0 = +x); excludes plate_normal
timestep                    2.5e-4             s          MuJoCo physics step
control_period              1e-3               s          zero-order-hold period of u (k*timestep)
inertia                     "shaped"           -          "shaped": m*x'' = u - fc with m = plant
                                                          mass; "natural": eq. 3, F = u + mu
tip_radius                  20                 mm         radius of the spherical tool tip
hold_stiffness              400                1/s^2      PD of the 5 held directions ...
hold_damping                40                 1/s        ... (critical: 2*sqrt(400) = 40)
posture_stiffness           25                 1/s^2      null-space posture PD (Panda only)
posture_damping             10                 1/s
friction_damping            2e-4               N*s/mm     damping b_t of the plate's friction rows
                                                          (environment.mu > 0; see arm.contact)
impratio                    1e4                -          MuJoCo's friction-to-normal impedance
                                                          ratio (environment.mu > 0)
tool                        "sphere"           -          "sphere" (radius tip_radius) or "flat":
                                                          a disc of tool_radius, 10 mm thick, face
                                                          normal to the tool axis
tool_radius                 10                 mm         flat tool only: the disc's radius
surface                     "plane"            -          "plane", "sphere" or "cylinder"; convex,
                                                          touching plate_position with outward
                                                          normal plate_normal there
surface_radius              (required)         mm         sphere / cylinder only: its radius
surface_axis                t2 of plate_normal -          cylinder only: axis direction, must be
                                                          perpendicular to plate_normal
engine                      "mujoco"           -          physics engine: "mujoco" or "drake"
                                                          (Drake's SAP point contact; the optional
                                                          extra, see hyforce_mj.drake)
==========================  =================  =========  ==========================================

Curved surfaces: the sphere's centre is ``plate_position - surface_radius * plate_normal``, the
cylinder's axis passes through that point along ``surface_axis`` (default: the second tangent
t2 of ``arm.model.plate_rotation``, y for n = z, so a ``[task]`` path with ``direction_deg = 0``
runs across it). The switch and the force act along the current contact normal
(:mod:`hyforce_mj.arm.shapes`). The flat tool and the curved surfaces run frictionless
(``environment.mu = 0``) on the Python inner loop; the flat tool needs ``inertia = "shaped"``.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hyforce_mj.errors import ScenarioError

#: the example-robot-data arms that run (hyforce_mj.arm.source derives their defaults;
#: tests/test_robots.py checks this list against the derivation)
ROBOT_NAMES: tuple[str, ...] = (
    "panda", "ur5", "z1", "baxter", "kinova", "panda_collision", "tiago", "tiago_dual",
    "tiago_no_hand", "tiago_pro", "ur3", "ur3_gripper", "ur3_limited", "ur5_gripper",
    "ur5_limited", "ur10", "ur10_limited", "xarm7")
_FLOATING = "floating base (example-robot-data loads it with a free-flyer root)"
_UNREACHABLE = "no plate point in front of it that it reaches with the tool down"
_WEAK = ("no plate point in front of it where holding its weight takes <= 50 % of each "
         "effort limit")
#: the loaders that do not run, and why (checked against the derivation by the tests)
REFUSED_ROBOTS: dict[str, str] = {
    "centauro": _FLOATING,
    "b1": _FLOATING,
    "bravo7_gripper": _WEAK,
    "bravo7_no_ee": _WEAK,
    "falcon_bravo7_no_ee": _FLOATING,
    "falcon_bravo7_gripper": _FLOATING,
    "bluevolta_bravo7_no_ee": _FLOATING,
    "bluevolta_bravo7_gripper": _FLOATING,
    "go1": _FLOATING,
    "go2": _FLOATING,
    "a1": _FLOATING,
    "g1": _FLOATING,
    "g1_with_hands": _FLOATING,
    "b1_z1": _FLOATING,
    "anymal": _FLOATING,
    "anymal_c": _FLOATING,
    "anymal_kinova": _FLOATING,
    "asr_twodof": "2 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "cassie": _FLOATING,
    "double_pendulum": "2 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "double_pendulum_continuous": "2 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "double_pendulum_simple": "2 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "hector": _FLOATING,
    "hextilt": _FLOATING,
    "human": _FLOATING,
    "hyq": _FLOATING,
    "icub": _FLOATING,
    "icub_reduced": _FLOATING,
    "iris": _FLOATING,
    "laikago": _FLOATING,
    "alexander": _FLOATING,
    "alex_nub_hands": _UNREACHABLE,
    "alex_psyonic_hands": _UNREACHABLE,
    "alex_sake_hands": _UNREACHABLE,
    "allegro_right_hand": "4 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "allegro_left_hand": "4 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "quadruped": _FLOATING,
    "romeo": _FLOATING,
    "simple_humanoid": _FLOATING,
    "simple_humanoid_classical": _FLOATING,
    "bolt": _FLOATING,
    "borinot": _FLOATING,
    "so100": _FLOATING,
    "so101": _FLOATING,
    "solo8": _FLOATING,
    "solo12": _FLOATING,
    "finger_edu": "3 arm joints: the task needs >= 6 (5 held directions and the normal)",
    "pr2": _FLOATING,
    "talos": _FLOATING,
    "talos_box": _FLOATING,
    "talos_arm": _UNREACHABLE,
    "talos_legs": _FLOATING,
    "talos_full": _FLOATING,
    "talos_full_box": _FLOATING,
}
INERTIA_MODES: tuple[str, ...] = ("shaped", "natural")
TOOLS: tuple[str, ...] = ("sphere", "flat")
SURFACES: tuple[str, ...] = ("plane", "sphere", "cylinder")
FLAT_TOOL_RADIUS = 10.0  #: default radius of the flat tool [mm]
FLAT_TOOL_THICKNESS = 10.0  #: thickness of the flat tool's disc [mm] (its face: 5 mm off the tip)
ENGINES: tuple[str, ...] = ("mujoco", "drake")
#: plate surface point [mm] used when ``plate_position`` is not given (reachable, tool down)
DEFAULT_PLATE_POSITION: dict[str, tuple[float, float, float]] = {
    "panda": (450.0, 0.0, 300.0),
    "ur5": (450.0, 100.0, 250.0),
}


@dataclass(frozen=True, slots=True)
class ArmConfig:
    """Parameters of the arm plant (see the module docstring for units and meaning)."""

    robot: str = "panda"
    plate_position: tuple[float, float, float] | None = None
    plate_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    timestep: float = 2.5e-4
    control_period: float = 1e-3
    inertia: str = "shaped"
    tip_radius: float = 20.0
    hold_stiffness: float = 400.0
    hold_damping: float = 40.0
    posture_stiffness: float = 25.0
    posture_damping: float = 10.0
    friction_damping: float = 2e-4
    impratio: float = 1e4
    tool: str = "sphere"
    tool_radius: float = FLAT_TOOL_RADIUS
    surface: str = "plane"
    surface_radius: float | None = None
    surface_axis: tuple[float, float, float] | None = None
    engine: str = "mujoco"
    urdf: str | None = None
    mjcf: str | None = None
    package_dirs: tuple[str, ...] = ()
    tool_frame: str | None = None
    joints: tuple[str, ...] | None = None
    home: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _validate(self, "arm")

    @property
    def plate_point(self) -> tuple[float, float, float]:
        """The plate surface point [mm], resolving the robot default."""
        if self.plate_position is not None:
            return self.plate_position
        if self.robot not in DEFAULT_PLATE_POSITION or self.user:
            raise RuntimeError(f"the {self.robot}'s plate point is derived: resolve the config "
                               "first (hyforce_mj.arm.model.resolved_config)")
        return DEFAULT_PLATE_POSITION[self.robot]

    @property
    def tool_offset(self) -> float:
        """Distance [mm] from the tip frame (the sphere's centre; the disc's centre) to the
        tool's contact face along the tool axis."""
        return self.tip_radius if self.tool == "sphere" else 0.5 * FLAT_TOOL_THICKNESS

    @property
    def shaped_contact(self) -> bool:
        """Whether the tool or the surface is not today's sphere on a plane."""
        return self.tool != "sphere" or self.surface != "plane"

    @property
    def user(self) -> bool:
        """A robot of the user's (``urdf`` or ``mjcf``)."""
        return self.urdf is not None or self.mjcf is not None

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.control_period / self.timestep)


def tilted_normal(tilt_deg: float, azimuth_deg: float = 0.0) -> tuple[float, float, float]:
    """Unit normal tilted by ``tilt_deg`` from +z towards azimuth ``azimuth_deg`` (from +x)."""
    th, ph = math.radians(tilt_deg), math.radians(azimuth_deg)
    return (math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th))


def _finite(prefix: str, name: str, value: Any, lo: float | None = None,
            hi: float | None = None, open_lo: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{prefix}.{name}", f"expected a number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"{prefix}.{name}", f"must be finite, got {x}")
    if lo is not None and (x <= lo if open_lo else x < lo):
        raise ScenarioError(f"{prefix}.{name}", f"must be {'>' if open_lo else '>='} {lo}, got {x}")
    if hi is not None and x > hi:
        raise ScenarioError(f"{prefix}.{name}", f"must be <= {hi}, got {x}")
    return x


def _vec3(prefix: str, name: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ScenarioError(f"{prefix}.{name}", f"expected 3 numbers [x, y, z], got {value!r}")
    return tuple(_finite(prefix, f"{name}[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def _other_loader(name: str) -> bool:
    """Whether ``name`` is a loader of the installed example-robot-data that neither list
    knows (a newer release's): it is derived when the arm is built, and refused there with
    the derivation's reason (``arm.source.erd_model``)."""
    import importlib.util

    if importlib.util.find_spec("example_robot_data") is None:
        return False
    from example_robot_data import robots_loader

    return name in robots_loader.ROBOTS


def _validate_robot(c: ArmConfig, prefix: str) -> None:
    if c.urdf is not None and c.mjcf is not None:
        raise ScenarioError(f"{prefix}.mjcf", "give either urdf or mjcf, not both")
    if not c.user:
        if c.robot in REFUSED_ROBOTS:
            raise ScenarioError(f"{prefix}.robot", f"{c.robot}: {REFUSED_ROBOTS[c.robot]}")
        if c.robot not in ROBOT_NAMES and not _other_loader(c.robot):
            raise ScenarioError(f"{prefix}.robot",
                                f"unknown robot {c.robot!r}; valid: {', '.join(ROBOT_NAMES)}, "
                                "or your own (arm.urdf / arm.mjcf)")
        for name in ("tool_frame", "joints", "home"):
            if getattr(c, name) is not None:
                raise ScenarioError(f"{prefix}.{name}", "only with arm.urdf or arm.mjcf")
        return
    for name in ("urdf", "mjcf", "tool_frame"):
        v = getattr(c, name)
        if v is not None and (not isinstance(v, str) or not v):
            raise ScenarioError(f"{prefix}.{name}", f"expected a non-empty string, got {v!r}")
    object.__setattr__(c, "robot", Path(c.urdf or c.mjcf or "user").stem)
    if c.tool_frame is None:
        raise ScenarioError(f"{prefix}.tool_frame", "missing: the frame (link, body or site) "
                                                    "whose origin is the tip-sphere centre")
    for name in ("package_dirs", "joints"):
        v = getattr(c, name)
        if v is None:
            continue
        if not isinstance(v, list | tuple) or not all(isinstance(x, str) and x for x in v):
            raise ScenarioError(f"{prefix}.{name}", f"expected a list of names, got {v!r}")
        object.__setattr__(c, name, tuple(v))
    if c.joints is not None and len(set(c.joints)) != len(c.joints):
        raise ScenarioError(f"{prefix}.joints", f"repeated joint in {list(c.joints)}")
    if c.home is not None:
        if not isinstance(c.home, list | tuple) or not c.home:
            raise ScenarioError(f"{prefix}.home", f"expected a list of angles [rad], got {c.home!r}")
        object.__setattr__(c, "home", tuple(_finite(prefix, f"home[{i}]", v)
                                            for i, v in enumerate(c.home)))


def _validate(c: ArmConfig, prefix: str) -> None:
    _validate_robot(c, prefix)
    if c.inertia not in INERTIA_MODES:
        raise ScenarioError(f"{prefix}.inertia",
                            f"unknown inertia {c.inertia!r}; valid: {', '.join(INERTIA_MODES)}")
    if c.engine not in ENGINES:
        raise ScenarioError(f"{prefix}.engine",
                            f"unknown engine {c.engine!r}; valid: {', '.join(ENGINES)}")
    if c.plate_position is not None:
        object.__setattr__(c, "plate_position", _vec3(prefix, "plate_position", c.plate_position))
    n = _vec3(prefix, "plate_normal", c.plate_normal)
    norm = math.sqrt(sum(v * v for v in n))
    if norm < 1e-9:
        raise ScenarioError(f"{prefix}.plate_normal", "must be a non-zero vector")
    object.__setattr__(c, "plate_normal", tuple(v / norm for v in n))
    dt = _finite(prefix, "timestep", c.timestep, 0.0, 1e-2)
    cp = _finite(prefix, "control_period", c.control_period, 0.0, 1.0)
    k = cp / dt
    if abs(k - round(k)) > 1e-9 * max(1.0, k) or round(k) < 1:
        raise ScenarioError(f"{prefix}.control_period",
                            f"must be a positive multiple of timestep={dt} s, got {cp} s")
    _finite(prefix, "tip_radius", c.tip_radius, 0.0, 200.0)
    for name in ("hold_stiffness", "hold_damping", "posture_stiffness", "posture_damping"):
        _finite(prefix, name, getattr(c, name), 0.0, 1e6, open_lo=False)
    _finite(prefix, "friction_damping", c.friction_damping, 0.0, 1e3)
    _finite(prefix, "impratio", c.impratio, 1.0, 1e8, open_lo=False)
    _validate_shapes(c, prefix)
    if c.engine == "drake" and (c.tool != "sphere" or c.surface != "plane"):
        key = "tool" if c.tool != "sphere" else "surface"
        raise ScenarioError(f"{prefix}.{key}", f"{key} = {getattr(c, key)!r} runs on the MuJoCo "
                                               "arm only (the Drake arm has the sphere tool on "
                                               "the plane)")


def _validate_shapes(c: ArmConfig, prefix: str) -> None:
    """The tool and surface keys (see the module docstring)."""
    for key, valid in (("tool", TOOLS), ("surface", SURFACES)):
        v = getattr(c, key)
        if v not in valid:
            raise ScenarioError(f"{prefix}.{key}", f"unknown {key} {v!r}; valid: {', '.join(valid)}")
    if c.tool == "sphere" and c.tool_radius != FLAT_TOOL_RADIUS:
        raise ScenarioError(f"{prefix}.tool_radius", "only with tool = 'flat' (the sphere's "
                                                      "radius is tip_radius)")
    if c.tool == "flat":
        if c.tip_radius != 20.0:  # the sphere's default: tip_radius was given
            raise ScenarioError(f"{prefix}.tip_radius", "only with tool = 'sphere' (the flat "
                                                        "tool's radius is tool_radius)")
        _finite(prefix, "tool_radius", c.tool_radius, 0.0, 200.0)
        if c.inertia != "shaped":
            raise ScenarioError(f"{prefix}.inertia", "the flat tool needs inertia = 'shaped' "
                                                     "(its several contact rows are predicted "
                                                     "for the shaped inner loop only)")
    if c.surface == "plane":
        for key in ("surface_radius", "surface_axis"):
            if getattr(c, key) is not None:
                raise ScenarioError(f"{prefix}.{key}", "only with surface = 'sphere' or "
                                                       "'cylinder'")
        return
    if c.surface_radius is None:
        raise ScenarioError(f"{prefix}.surface_radius", f"required with surface = {c.surface!r}")
    r = _finite(prefix, "surface_radius", c.surface_radius, 0.0, 1e4)
    object.__setattr__(c, "surface_radius", r)
    if c.tool == "flat" and c.tool_radius >= r:
        raise ScenarioError(f"{prefix}.tool_radius", f"{c.tool_radius:g} mm is too large for "
                                                     f"the {c.surface} of radius {r:g} mm (must "
                                                     "be smaller than surface_radius)")
    if c.surface == "sphere":
        if c.surface_axis is not None:
            raise ScenarioError(f"{prefix}.surface_axis", "only with surface = 'cylinder'")
        return
    if c.surface_axis is None:
        return  # the default axis, t2 of the plate frame (arm.surfaces)
    a = _vec3(prefix, "surface_axis", c.surface_axis)
    norm = math.sqrt(sum(v * v for v in a))
    if norm < 1e-9:
        raise ScenarioError(f"{prefix}.surface_axis", "must be a non-zero vector")
    unit = (a[0] / norm, a[1] / norm, a[2] / norm)
    cos = abs(sum(x * y for x, y in zip(unit, c.plate_normal, strict=True)))
    if cos > 1e-6:
        deg = math.degrees(math.acos(min(cos, 1.0)))
        raise ScenarioError(f"{prefix}.surface_axis", f"must be perpendicular to plate_normal "
                                                      f"(it is at {deg:.4g} deg to it, not 90)")
    object.__setattr__(c, "surface_axis", unit)


def arm_config_from_dict(d: dict[str, Any], prefix: str = "arm") -> ArmConfig:
    """Validate an ``[arm]`` table into an :class:`ArmConfig` (ScenarioError names the field)."""
    if not isinstance(d, dict):
        raise ScenarioError(prefix, f"expected a table, got {type(d).__name__}")
    valid = [f.name for f in fields(ArmConfig)] + ["plate_tilt_deg", "plate_tilt_azimuth_deg"]
    for key in d:
        if key not in valid:
            near = difflib.get_close_matches(str(key), valid, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid: {', '.join(valid)}"
            raise ScenarioError(f"{prefix}.{key}", f"unknown key{hint}")
    kw = dict(d)
    for key in ("robot", "inertia", "tool", "surface", "engine"):
        if key in kw and not isinstance(kw[key], str):
            raise ScenarioError(f"{prefix}.{key}", f"expected a string, got {kw[key]!r}")
    user = [k for k in ("urdf", "mjcf") if k in kw]
    if user and "robot" in kw:
        raise ScenarioError(f"{prefix}.robot", f"give either robot or {user[0]}, not both")
    if user and isinstance(kw[user[0]], str):
        kw["robot"] = Path(kw[user[0]]).stem or "user"
    tilt = kw.pop("plate_tilt_deg", None)
    azim = kw.pop("plate_tilt_azimuth_deg", None)
    if tilt is not None or azim is not None:
        if "plate_normal" in kw:
            raise ScenarioError(f"{prefix}.plate_tilt_deg",
                                "give either plate_normal or plate_tilt_deg, not both")
        t = _finite(prefix, "plate_tilt_deg", 0.0 if tilt is None else tilt, 0.0, 90.0,
                    open_lo=False)
        a = _finite(prefix, "plate_tilt_azimuth_deg", 0.0 if azim is None else azim)
        kw["plate_normal"] = tilted_normal(t, a)
    if kw.get("tool") == "flat" and "tip_radius" in kw:
        raise ScenarioError(f"{prefix}.tip_radius", "only with tool = 'sphere' (the flat tool's "
                                                    "radius is tool_radius)")
    if kw.get("tool", "sphere") == "sphere" and "tool_radius" in kw:
        raise ScenarioError(f"{prefix}.tool_radius", "only with tool = 'flat' (the sphere's "
                                                     "radius is tip_radius)")
    for key in ("plate_position", "plate_normal", "surface_axis"):
        if key in kw:
            kw[key] = _vec3(prefix, key, kw[key])
    cfg = ArmConfig.__new__(ArmConfig)
    for f in fields(ArmConfig):
        object.__setattr__(cfg, f.name, kw.get(f.name, f.default))
    _validate(cfg, prefix)
    return cfg


MAX_MU = 10.0  #: largest friction coefficient accepted


def check_friction(mu: float, config: ArmConfig, field: str = "environment.mu") -> None:
    """Refuse a friction coefficient the arm cannot run (ScenarioError naming ``field``):
    outside {0} U [mjMINMU, MAX_MU], or with ``inertia = "natural"`` (the closed-form
    same-step contact force with friction needs the shaped loop, see arm.osc)."""
    if not (math.isfinite(mu) and mu >= 0.0):
        raise ScenarioError(field, f"must be finite and >= 0, got {mu!r}")
    if mu == 0.0:
        return
    if config.shaped_contact:
        raise ScenarioError(field, f"friction (mu = {mu:g} > 0) needs arm.tool = 'sphere' and "
                                   "arm.surface = 'plane' (the other shapes run frictionless)")
    if config.engine == "drake":
        raise ScenarioError(field, f"friction (mu = {mu:g} > 0) is not available on arm.engine = "
                                   "'drake' (the Drake arm runs frictionless)")
    import mujoco  # (its smallest friction; a constant)

    if not mujoco.mjMINMU <= mu <= MAX_MU:
        raise ScenarioError(field, f"must be 0 (frictionless) or in [{mujoco.mjMINMU:g}, "
                                   f"{MAX_MU:g}] (MuJoCo's smallest friction), got {mu!r}")
    if config.inertia != "shaped":
        raise ScenarioError(field, f"friction (mu = {mu:g} > 0) needs arm.inertia = 'shaped' "
                                   "(the same-step friction force is cancelled by the shaped "
                                   "inner loop only)")
