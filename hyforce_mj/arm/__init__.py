"""The MuJoCo arm plant: Panda / UR5 from example-robot-data, one URDF for MuJoCo and Pinocchio.

``ArmPlant(ArmConfig(...), ke, be, mass, x1, x2)`` implements ``hyforce_mj.sim.plant.StepPlant``
along the normal of a rigid plate touched by a spherical tool tip (or a flat tool; a plate,
sphere or cylinder surface: ``arm.surfaces``, ``arm.shapes``); ``calibrate`` identifies the
plate's Kelvin-Voigt law from a press test. Importing this package imports mujoco and pinocchio.
"""

from hyforce_mj.arm.calibration import Calibration, calibrate
from hyforce_mj.arm.contact import set_plate_contact
from hyforce_mj.arm.model import World, build_world
from hyforce_mj.arm.plant import ArmPlant
from hyforce_mj.scenario.arm import ArmConfig, arm_config_from_dict, tilted_normal

__all__ = ["ArmConfig", "ArmPlant", "Calibration", "World", "arm_config_from_dict",
           "build_world", "calibrate", "set_plate_contact", "tilted_normal"]
