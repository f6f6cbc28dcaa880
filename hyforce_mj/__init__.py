"""hyforce-mj: robust contact detection and force regulation (Carloni et al., ACC 2007).

The reduced 1-D hybrid model is simulated exactly (event-located affine flows); the same
controllers drive a MuJoCo arm through a Pinocchio operational-space inner loop.
Units everywhere outside ``units.py`` conversions: N, mm, s (see ``hyforce_mj.units``).
"""

__version__ = "0.1.0"
