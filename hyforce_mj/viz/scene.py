"""What the film shows: render presets, the reduced model's 1-D scene, the arm's render
model and the cameras (used by :mod:`hyforce_mj.viz.video`).

The reduced scene is a block on a slide joint above a soft pad on a plate: the pad compresses
by the penetration x1 (magnified by the returned scale) and turns orange with the force. The
arm's render model is the plant's MuJoCo scene with the plate drawn at its pose. Lengths in
MuJoCo are metres; the scenario's are mm (converted here, as in the arm package).
Offscreen rendering needs ``MUJOCO_GL`` (e.g. ``egl``) set before mujoco is imported on a
machine without a display; the ``hyforce`` command sets it, library users set it themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ..units import mm_to_m


@dataclass(frozen=True, slots=True)
class Preset:
    """Render quality: scene flags and the offscreen multisample count."""

    shadow: bool
    reflection: bool
    skybox: bool
    offsamples: int


PRESETS: dict[str, Preset] = {
    "fast": Preset(shadow=False, reflection=False, skybox=False, offsamples=4),
    "pretty": Preset(shadow=True, reflection=True, skybox=True, offsamples=8),
}


def apply_preset(model: mujoco.MjModel, width: int, height: int, preset: Preset) -> None:
    """Offscreen buffer >= frame size and the preset's sample count (before the Renderer)."""
    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    model.vis.quality.offsamples = preset.offsamples


def make_renderer(model: mujoco.MjModel, width: int, height: int, preset: Preset) -> mujoco.Renderer:
    apply_preset(model, width, height, preset)
    r = mujoco.Renderer(model, height, width)
    for flag, on in ((mujoco.mjtRndFlag.mjRND_SHADOW, preset.shadow),
                     (mujoco.mjtRndFlag.mjRND_REFLECTION, preset.reflection),
                     (mujoco.mjtRndFlag.mjRND_SKYBOX, preset.skybox)):
        r.scene.flags[flag] = int(on)
    return r


# ----------------------------------------------------------------------------- scenes
PAD = 0.08  #: reduced scene: uncompressed pad thickness [m]
_SKY = dict(rgb1=[0.62, 0.76, 0.92], rgb2=[0.1, 0.12, 0.2], width=256, height=256)
_GRID = dict(rgb1=[0.82, 0.82, 0.8], rgb2=[0.62, 0.62, 0.6], width=256, height=256)
_REDUCED_XML = f"""<mujoco><visual><headlight ambient=".35 .35 .35" diffuse=".45 .45 .45"/></visual>
<asset><texture name="sky" type="skybox" builtin="gradient" rgb1=".62 .76 .92" rgb2=".1 .12 .2"
 width="256" height="256"/><texture name="grid" type="2d" builtin="checker" rgb1=".82 .82 .8"
 rgb2=".62 .62 .6" width="256" height="256"/>
<material name="floor" texture="grid" texrepeat="10 10" reflectance=".25"/></asset>
<worldbody><light pos=".4 -.6 1.2" dir="-.4 .6 -1.2" diffuse=".6 .6 .6" castshadow="true"/>
<geom name="floor" type="plane" size="3 3 .01" pos="0 0 {-PAD - 0.04}" material="floor"/>
<geom name="plate" type="box" size=".25 .2 .02" pos="0 0 {-PAD - 0.02}" rgba=".35 .45 .6 1"/>
<geom name="pad" type="box" size=".08 .08 {PAD / 2}" pos="0 0 {-PAD / 2}" rgba=".55 .75 .9 1"/>
<body name="tool"><joint name="x1" type="slide" axis="0 0 -1"/>
<geom type="box" size=".04 .04 .04" pos="0 0 .04" rgba=".85 .2 .15 1"/>
<geom type="cylinder" size=".012 .3" pos="0 0 .38" rgba=".7 .7 .72 1"/></body></worldbody></mujoco>"""


def reduced_model(data: np.ndarray) -> tuple[mujoco.MjModel, float]:
    """The 1-D scene and its length scale [m shown per mm] (largest |x1| shown as 6 cm)."""
    reach = float(np.max(np.abs(data[:, 2]))) if len(data) else 1.0
    return mujoco.MjModel.from_xml_string(_REDUCED_XML), 0.06 / max(reach, 1e-3)


def _force_rgba(fc: float, fd: float) -> list[float]:
    w = min(max(fc / fd, 0.0), 1.5) / 1.5 if fd > 0 else 0.0
    a, b = np.array([0.55, 0.75, 0.9]), np.array([1.0, 0.5, 0.08])
    return [*((1 - w) * a + w * b), 1.0]


def set_reduced_state(model: mujoco.MjModel, data: mujoco.MjData, x1: float, fc: float, fd: float,
                      scale: float) -> None:
    """Block at penetration x1 [mm] (scaled), pad compressed by it, pad colour from fc/fd."""
    data.qpos[0] = x1 * scale
    g = model.geom("pad").id
    half = 0.5 * (PAD - max(x1, 0.0) * scale)
    model.geom_size[g, 2] = half
    model.geom_pos[g, 2] = -PAD + half
    model.geom_rgba[g] = _force_rgba(fc, fd)
    mujoco.mj_kinematics(model, data)


def reduced_camera() -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.09, 0.0, -0.03)
    cam.distance, cam.azimuth, cam.elevation = 0.55, 90.0, -12.0
    return cam


def arm_render_model(config: Any) -> mujoco.MjModel:
    """The arm scene of ``arm.model.mj_spec`` (the tool and surface MuJoCo has: sphere or flat
    tool; plate box, sphere or cylinder, all named ``plate``) plus floor, skybox and a pedestal
    under the surface (visual only, no joints: qpos is the plant's)."""
    from ..arm.model import PLATE_HALF_SIZE, mj_spec, resolved_config

    config = resolved_config(config)
    spec = mj_spec(config)
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, **_SKY)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, **_GRID)
    mat = spec.add_material(name="floor", texrepeat=[12, 12], reflectance=0.2)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    wb = spec.worldbody
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.01], material="floor",
                contype=0, conaffinity=0)
    p = np.asarray(config.plate_point, dtype=float) * mm_to_m(1.0)
    n = np.asarray(config.plate_normal, dtype=float)
    if getattr(config, "surface", "plane") == "plane":
        top = float((p - n * 2 * PLATE_HALF_SIZE[2])[2])
    else:  # a sphere or cylinder surface (arm.surfaces): its lowest point, axis horizontal
        r = float(config.surface_radius) * mm_to_m(1.0)
        top = float((p - n * r)[2]) - r
    if top > 0.05:
        wb.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.06, 0.06, top / 2],
                    pos=[p[0], p[1], top / 2], rgba=[0.3, 0.3, 0.33, 1], contype=0, conaffinity=0)
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    return spec.compile()


def arm_camera(world: Any, distance: float = 0.7) -> mujoco.MjvCamera:
    """Free camera on the plate point, looking along the plate (a tangent, tipped 10 deg down
    within the plate plane; at least 10 deg down), from the side of the base-to-plate line."""
    n, p = world.plate_normal, world.plate_point
    z = np.array([0.0, 0.0, 1.0])
    h = np.array([p[0], p[1], 0.0])
    h = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-6 else np.array([1.0, 0.0, 0.0])
    side = np.cross(z, h)
    d0 = np.cross(n, z)
    d0 = side if np.linalg.norm(d0) < 1e-6 else d0 / np.linalg.norm(d0)
    d0 = d0 if d0 @ side >= 0 else -d0
    t2 = np.cross(n, d0)
    t2 = t2 if t2[2] <= 0 else -t2
    d = math.cos(math.radians(10)) * d0 + math.sin(math.radians(10)) * t2
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = p + n * 0.05
    cam.distance = distance
    cam.azimuth = math.degrees(math.atan2(d[1], d[0]))
    cam.elevation = min(math.degrees(math.asin(float(np.clip(d[2], -1, 1)))), -10.0)
    return cam


# ----------------------------------------------------------------------------- overlay
