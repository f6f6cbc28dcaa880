"""MuJoCo's tip/plate contact follows Kelvin-Voigt f = ke x1 + be x2 (press-test identification)."""

from __future__ import annotations

import pytest

from hyforce_mj.arm.calibration import calibrate
from hyforce_mj.arm.contact import CONTACT_IMPEDANCE, contact_inverse_mass
from hyforce_mj.arm.model import build_world
from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.scenario.arm import ArmConfig

KE_VALUES = [1.0, 5.0, 10.0, 25.0, 50.0, 100.0, 200.0, 500.0]


@pytest.mark.slow
@pytest.mark.parametrize("ke", KE_VALUES)
def test_calibration_within_one_percent(ke: float) -> None:
    c = calibrate("panda", ke, 0.3, timestep=ArmConfig().timestep)
    assert c.n_samples > 300
    assert abs(c.ke_error) < 0.01 and abs(c.be_error) < 0.01
    assert abs(c.ke_identified / ke - 1) == pytest.approx(abs(c.ke_error))
    assert c.omega_dt < 0.2  # sqrt(ke/m_true) dt well below 1 at the chosen timestep
    # the residual acceleration dependence is MuJoCo's d/((1-d) Ahat), a few grams
    ahat = contact_inverse_mass(build_world(ArmConfig()))
    d = CONTACT_IMPEDANCE
    assert c.accel_term_kg == pytest.approx(d / ((1 - d) * ahat), rel=1e-2)


def test_calibration_ur5() -> None:
    c = calibrate("ur5", 10.0, 0.3)
    assert abs(c.ke_error) < 0.01 and abs(c.be_error) < 0.01


def test_unilateral_and_free_force() -> None:
    """No force when free (x1 < 0); force never negative (MuJoCo is unilateral)."""
    p = ArmPlant(ArmConfig(), ke=10.0, be=0.3, x1=-1.0, x2=0.0)
    assert p.state().fc == 0.0
    p = ArmPlant(ArmConfig(), ke=10.0, be=0.3, x1=0.2, x2=-50.0)  # leaving fast: ke x1 + be x2 < 0
    s = p.state()
    assert s.x1 > 0 and 10.0 * s.x1 + 0.3 * s.x2 < 0
    assert s.fc == 0.0
    p.step(0.0, 1e-3)
    assert p.last_applied_force == 0.0
