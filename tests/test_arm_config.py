"""[arm] validation and ArmPlant construction: initial state, errors, natural inertia."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.errors import InputError, RunError, ScenarioError
from hyforce_mj.scenario.arm import ArmConfig, arm_config_from_dict, tilted_normal
from hyforce_mj.units import mass_from_si


def test_defaults_and_tilt() -> None:
    c = arm_config_from_dict({})
    assert c == ArmConfig()
    assert c.substeps == 4 and c.plate_point == (450.0, 0.0, 300.0)  # 1 ms / 0.25 ms
    c = arm_config_from_dict({"plate_tilt_deg": 30, "plate_tilt_azimuth_deg": 90})
    assert np.allclose(c.plate_normal, (0.0, 0.5, math.sqrt(3) / 2))
    c = arm_config_from_dict({"plate_normal": [0, 0, 2], "robot": "ur5"})
    assert c.plate_normal == (0.0, 0.0, 1.0) and c.robot == "ur5"


@pytest.mark.parametrize("table,field,text", [
    ({"robt": "panda"}, "arm.robt", "did you mean 'robot'"),
    ({"robot": "kuka"}, "arm.robot", "panda, ur5"),
    ({"robot": 3}, "arm.robot", "string"),
    ({"inertia": "heavy"}, "arm.inertia", "shaped, natural"),
    ({"timestep": -1e-3}, "arm.timestep", "> 0"),
    ({"timestep": float("nan")}, "arm.timestep", "finite"),
    ({"timestep": 4e-4, "control_period": 1e-3}, "arm.control_period", "multiple"),
    ({"tip_radius": "20"}, "arm.tip_radius", "number"),
    ({"plate_normal": [0, 0]}, "arm.plate_normal", "3 numbers"),
    ({"plate_normal": [0, 0, 0]}, "arm.plate_normal", "non-zero"),
    ({"plate_normal": [0, 0, 1], "plate_tilt_deg": 10}, "arm.plate_tilt_deg", "either"),
    ({"hold_damping": -1}, "arm.hold_damping", ">= 0"),
])
def test_validation_errors(table: dict, field: str, text: str) -> None:
    with pytest.raises(ScenarioError) as e:
        arm_config_from_dict(table)
    assert e.value.field == field and text in e.value.message


def test_initial_state_and_errors() -> None:
    cfg = ArmConfig(plate_normal=tilted_normal(30.0))
    p = ArmPlant(cfg, ke=10.0, be=0.3, mass=1.0, x1=-1.0, x2=2.0)
    s = p.state()
    assert s.t == 0.0 and s.x1 == pytest.approx(-1.0, abs=1e-9)
    assert s.x2 == pytest.approx(2.0, abs=1e-9) and s.fc == 0.0
    # tool axis along -n
    rot = p.world.pin_data.oMf[p.world.tip_frame].rotation
    assert np.allclose(rot[:, 2], -p.world.plate_normal, atol=1e-9)
    assert p.mass == 1.0
    with pytest.raises(InputError):
        p.step(0.0, 7e-4)
    with pytest.raises(InputError):
        ArmPlant(cfg, ke=-1.0, be=0.3)
    with pytest.raises(ScenarioError) as e:
        ArmPlant(ArmConfig(plate_position=(3000.0, 0.0, 0.0)), ke=10.0, be=0.3)
    assert e.value.field == "arm.plate_position"


def test_unreachable_start_names_initial_x1_and_the_reachable_range() -> None:
    """x1 = -2000 mm: the plate is reachable, the start is not; the message gives the range,
    and its end is a start the arm takes while 1 mm farther is refused."""
    import re

    with pytest.raises(ScenarioError) as e:
        ArmPlant(ArmConfig(), ke=10.0, be=0.3, x1=-2000.0)
    assert e.value.field == "initial.x1"
    m = re.search(r"x1 in \[(-?[\d.]+), 18\) mm", str(e.value))
    assert m, str(e.value)
    lo = float(m.group(1))
    assert -2000.0 < lo < -100.0
    assert ArmPlant(ArmConfig(), ke=10.0, be=0.3, x1=lo).state().x1 == pytest.approx(lo, abs=1e-6)
    with pytest.raises(ScenarioError, match="initial.x1"):
        ArmPlant(ArmConfig(), ke=10.0, be=0.3, x1=lo - 1.0)


def test_divergence_raises_run_error() -> None:
    p = ArmPlant(ArmConfig(), ke=1.0, be=0.0, mass=1.0, x1=-1.0)
    with pytest.raises(RunError, match="diverged"):
        for _ in range(3000):
            p.step(1e4, 1e-3)  # 10 kN on the virtual 1000 kg: the tip goes through the plate


def test_natural_inertia_mass_and_free_motion() -> None:
    """natural: m x1'' = u - fc with m = 1/(J M^-1 J^T)_nn; in free motion x1'' = u/m."""
    p = ArmPlant(ArmConfig(inertia="natural"), ke=10.0, be=0.3, x1=-5.0)
    m = p.mass
    assert m == pytest.approx(mass_from_si(p.natural_mass_kg))
    assert 1e-3 < m < 1e-2  # a few kg, 1000x lighter than the paper's unit mass
    u, t = 0.02, 0.05  # 20 mN for 50 ms: x1 = x1(0) + u t^2/(2 m)
    for _ in range(50):
        p.step(u, 1e-3)
    expected = -5.0 + u * t ** 2 / (2 * m)
    assert p.state().x1 == pytest.approx(expected, abs=0.01 * (expected + 5.0))
