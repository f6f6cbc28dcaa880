"""Tool and surface geometry of the arm scene (``arm.tool``, ``arm.surface``), SI units (m).

The tip frame (``hyforce_tip``, z = approach direction) carries the tool: today's sphere
(radius ``tip_radius``, centred on the frame) or the flat tool, a cylinder of radius
``tool_radius`` and thickness ``FLAT_TOOL_THICKNESS`` centred on the frame with its axis along z,
so that its face lies ``offset = thickness/2`` ahead of the frame (the sphere's offset is its
radius). The surface is convex and touches the plate point ``p_s`` with outward normal ``n_0``:

* ``plane``: today's box, top face through ``p_s``;
* ``sphere``: centre ``c = p_s - R n_0``;
* ``cylinder``: axis ``a`` (perpendicular to ``n_0``) through ``c = p_s - R n_0``, half-length
  ``CYLINDER_HALF_LENGTH``.

:meth:`Surface.contact` gives the penetration and the current outward normal at the tip
frame p: plane ``x1 = offset - n_0.(p - p_s)``, ``n = n_0``; sphere ``x1 = (R + offset) - |p - c|``,
``n = (p - c)/|p - c|``; cylinder the same with the distance to the axis. Its rate is
``x1' = -n.p'`` (the normal's rate is tangential), and ``x1'' = -n.p'' - n'.p'`` with
:meth:`Surface.curvature` ``n'.p' = |Q_t p'|^2 / rho`` (rho the distance to the centre or the
axis, Q_t the projection on the tangent directions that turn the normal).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from hyforce_mj.scenario.arm import FLAT_TOOL_THICKNESS, ArmConfig
from hyforce_mj.units import mm_to_m

CYLINDER_HALF_LENGTH = 0.25  #: half-length of the cylinder surface [m]
PRESS_CHECK = 1e-4  #: penetration [m] at which :func:`contact_set_size` asks MuJoCo's collider


def frame(normal: np.ndarray) -> np.ndarray:
    """The deterministic frame (t1, t2, n) of ``arm.model.plate_rotation`` (t1 = x for n = z)."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    a = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(a, n)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


@dataclass(frozen=True)
class Surface:
    """The tool/surface geometry of one scene (module docstring); lengths in m."""

    tool: str  #: "sphere" or "flat"
    kind: str  #: "plane", "sphere" or "cylinder"
    point: np.ndarray  #: p_s, where the tool first touches
    normal0: np.ndarray  #: n_0, the outward normal there
    offset: float  #: tip frame to the tool's face along the tool axis
    radius: float = 0.0  #: R of the sphere or cylinder (0 for the plane)
    centre: np.ndarray | None = None  #: p_s - R n_0 (curved surfaces)
    axis: np.ndarray | None = None  #: the cylinder's unit axis
    tool_radius: float = 0.0  #: the flat tool's disc radius
    n_contacts: int = 1  #: contact points MuJoCo makes with the tool pressed flat (measured)

    @property
    def curved(self) -> bool:
        return self.kind != "plane"

    def contact(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Penetration x1 [m] of the tool at tip position p [m] and the outward normal there."""
        if self.kind == "plane":
            return self.offset - float(self.normal0 @ (p - self.point)), self.normal0
        assert self.centre is not None
        d = p - self.centre
        if self.axis is not None:
            d = d - self.axis * float(self.axis @ d)
        rho = math.sqrt(float(d @ d))
        return self.radius + self.offset - rho, d / rho

    def curvature(self, p: np.ndarray, pdot: np.ndarray, n: np.ndarray) -> float:
        """``n'.p'`` [m/s^2] at tip position p [m], velocity pdot [m/s], normal n (0: plane)."""
        if self.kind == "plane":
            return 0.0
        assert self.centre is not None
        d = p - self.centre
        v = pdot
        if self.axis is not None:
            d = d - self.axis * float(self.axis @ d)
            v = v - self.axis * float(self.axis @ v)
        vn = float(n @ v)
        return (float(v @ v) - vn * vn) / math.sqrt(float(d @ d))


    def wrapper(self, p_hold: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """The map of a ``[task]`` path (points of the tangent plane at p_hold, ``(n, 3)``
        [m]) onto the surface concentric with this one through p_hold, preserving lengths:
        sphere ``c + rho (cos(s/rho) n_h + sin(s/rho) d/s)`` (d the displacement, s = |d|);
        cylinder ``c_h + alpha a + rho (cos(beta/rho) n_h + sin(beta/rho) b)`` (d = alpha a +
        beta b, b = a x n_h): geodesics for lines. rho = distance of p_hold to the centre or
        the axis, n_h its direction."""
        assert self.centre is not None
        hold = np.array(p_hold, dtype=float)
        axis = self.axis
        c = self.centre if axis is None else self.centre + axis * float(axis @ (hold - self.centre))
        h = hold - c
        rho = float(np.linalg.norm(h))
        nh = h / rho

        def wrap(x: np.ndarray) -> np.ndarray:
            d = np.atleast_2d(x) - hold
            d = d - np.outer(d @ nh, nh)
            if axis is None:
                s = np.linalg.norm(d, axis=1)
                safe = np.where(s > 0.0, s, 1.0)
                return c + rho * (np.outer(np.cos(s / rho), nh)
                                  + (np.sin(s / rho) / safe)[:, None] * d)
            b = np.cross(axis, nh)
            al, be = d @ axis, d @ b
            return c + np.outer(al, axis) + rho * (np.outer(np.cos(be / rho), nh)
                                                   + np.outer(np.sin(be / rho), b))

        return wrap


def surface_axis(config: ArmConfig) -> np.ndarray:
    """The cylinder's unit axis: ``arm.surface_axis`` or t2 of the plate frame."""
    if config.surface_axis is not None:
        a = np.asarray(config.surface_axis, dtype=float)
        return a / np.linalg.norm(a)
    return frame(np.asarray(config.plate_normal))[:, 1]


def add_tool(body: mujoco.MjsBody, config: ArmConfig, contype: int) -> mujoco.MjsGeom:
    """The tool geom ``tip`` on the tip body (sphere or flat disc; no mass)."""
    rgba = [0.85, 0.2, 0.15, 1.0]
    if config.tool == "flat":
        return body.add_geom(name="tip", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                             size=[mm_to_m(config.tool_radius), mm_to_m(0.5 * FLAT_TOOL_THICKNESS), 0],
                             rgba=rgba, contype=contype, conaffinity=0, condim=1)
    return body.add_geom(name="tip", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                         size=[mm_to_m(config.tip_radius), 0, 0], rgba=rgba, contype=contype,
                         conaffinity=0, condim=1)


def _quat(rot: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).flatten())
    return q.tolist()


def add_surface(world: mujoco.MjsBody, config: ArmConfig,
                plate_half_size: tuple[float, float, float]) -> mujoco.MjsGeom:
    """The surface geom ``plate`` fixed to the world (box, sphere or cylinder)."""
    rot = frame(np.asarray(config.plate_normal))
    n = rot[:, 2]
    p = np.array([mm_to_m(v) for v in config.plate_point])
    kw = dict(name="plate", rgba=[0.35, 0.45, 0.6, 1.0], contype=0, conaffinity=1, condim=1)
    if config.surface == "plane":
        return world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(plate_half_size),
                              pos=(p - n * plate_half_size[2]).tolist(), quat=_quat(rot), **kw)
    assert config.surface_radius is not None
    r = mm_to_m(config.surface_radius)
    centre = (p - r * n).tolist()
    if config.surface == "sphere":
        return world.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], pos=centre, **kw)
    a = surface_axis(config)
    crot = np.column_stack([n, np.cross(a, n), a])  # the geom's local z = the axis
    return world.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, CYLINDER_HALF_LENGTH, 0],
                          pos=centre, quat=_quat(crot), **kw)


def contact_set_size(config: ArmConfig, plate_half_size: tuple[float, float, float]) -> int:
    """How many contact points MuJoCo's collider makes between the tool, pressed
    ``PRESS_CHECK`` into the surface at the plate point with its axis along -n_0, and the
    surface (sphere tool: 1; flat tool: 4 on the plane, 2 on the cylinder, 1 on the sphere)."""
    spec = mujoco.MjSpec()
    add_surface(spec.worldbody, config, plate_half_size)
    rot = frame(np.asarray(config.plate_normal))
    tool_rot = np.column_stack([rot[:, 0], -rot[:, 1], -rot[:, 2]])  # z = -n (proper rotation)
    off = mm_to_m(config.tool_offset)
    p = np.array([mm_to_m(v) for v in config.plate_point]) + rot[:, 2] * (off - PRESS_CHECK)
    body = spec.worldbody.add_body(name="tool", pos=p.tolist(), quat=_quat(tool_rot))
    body.add_freejoint()  # a moving body (static bodies do not collide with the world)
    add_tool(body, config, 1)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return int(d.ncon)


def make_surface(config: ArmConfig, plate_half_size: tuple[float, float, float]) -> Surface:
    """The :class:`Surface` of ``config`` (SI)."""
    n = frame(np.asarray(config.plate_normal))[:, 2]
    p = np.array([mm_to_m(v) for v in config.plate_point])
    off = mm_to_m(config.tool_offset)
    k = contact_set_size(config, plate_half_size)
    if k < 1:
        raise RuntimeError(f"MuJoCo made no contact between the {config.tool} tool and the "
                           f"{config.surface} pressed {PRESS_CHECK} m")
    tr = mm_to_m(config.tool_radius) if config.tool == "flat" else 0.0
    if config.surface == "plane":
        return Surface(config.tool, "plane", p, n, off, tool_radius=tr, n_contacts=k)
    assert config.surface_radius is not None
    r = mm_to_m(config.surface_radius)
    axis = surface_axis(config) if config.surface == "cylinder" else None
    return Surface(config.tool, config.surface, p, n, off, r, p - r * n, axis, tr, k)
