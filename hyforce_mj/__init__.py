"""hyforce-mj: robust contact detection and force regulation (Carloni et al., ACC 2007).

The reduced 1-D hybrid model is simulated exactly (event-located affine flows); the same
controllers drive a MuJoCo arm through a Pinocchio operational-space inner loop.
Units everywhere outside ``units.py`` conversions: N, mm, s (see ``hyforce_mj.units``).
"""

import os as _os

# offscreen rendering on the CPU unless the user chose a backend; must precede any mujoco import
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
