"""Press-test identification of the plate's Kelvin-Voigt law on the Drake arm
(``hyforce calibrate --engine drake``): the MuJoCo arm's press test
(:func:`hyforce_mj.arm.calibration.press_test`, the same profile and fit) on
:class:`hyforce_mj.drake.plant.DrakeArmPlant`, with the fit against the end-of-step state
(SAP's force over a step is the law of the state it ends in; fitting the start-of-step state,
the one ContactResults' depth reports, biases ``be`` by ``ke*dt``).
"""

from __future__ import annotations

from hyforce_mj.arm.calibration import Calibration, press_plan, press_test
from hyforce_mj.scenario.arm import ArmConfig
from hyforce_mj.sim.budget import Limits

from . import require


def calibrate(robot: str, ke: float, be: float, timestep: float | None = None,
              duration: float | None = None, config: ArmConfig | None = None,
              force: float = 5.0, *, limits: Limits | None = None) -> Calibration:
    """:func:`hyforce_mj.arm.calibration.calibrate` on the Drake arm: ke [N/mm], be [N*s/mm],
    timestep [s] (default the ``[arm]`` default), duration [s], force [N] (mean press force);
    ``InputError`` naming ``arm.engine`` without pydrake."""
    cfg, x0, w1, w2, n = press_plan(robot, ke, be, timestep, duration, config, force, limits)
    require()
    from .plant import DrakeArmPlant

    plant = DrakeArmPlant(cfg, ke, be, mass=1.0, x1=x0, x2=0.0)
    return press_test(plant, robot, ke, be, cfg.timestep, x0, w1, w2, n, end_of_step=True)
