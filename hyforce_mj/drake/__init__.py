"""The arm in Drake (``[arm] engine = "drake"``): the same URDF, tip sphere and plate in a
discrete ``MultibodyPlant`` (SAP solver, point contact), the same OSC inner loop (Pinocchio on
Drake's state) behind the same plant protocol as the MuJoCo arm.

Importing this package does not import pydrake (an optional extra: ``pip install ".[drake]"``);
:func:`require` says in one line which extra to install. The modules:
:mod:`~hyforce_mj.drake.model` (the plant, its contact), :mod:`~hyforce_mj.drake.plant`
(``DrakeArmPlant``, the ``StepPlant``), :mod:`~hyforce_mj.drake.calibration` (the press test).
"""

from __future__ import annotations

import importlib.util

from ..errors import InputError

#: the one line said when pydrake is missing
MISSING = 'needs Drake (pydrake), an optional extra: pip install ".[drake]"'


def available() -> bool:
    """Whether pydrake can be imported (without importing it)."""
    try:
        return importlib.util.find_spec("pydrake") is not None
    except (ImportError, ValueError):
        return False


def require(field: str = "arm.engine") -> None:
    """Raise ``InputError(field, MISSING)`` (exit 2, one line) unless pydrake imports."""
    try:
        import pydrake  # noqa: F401
    except ImportError:
        raise InputError(field, f"'drake' {MISSING}") from None
