"""Units: the one place conversions happen.

User-facing quantities (scenario files, CLI, results) use the paper's units:

=============  ==============  =========================================
quantity       paper unit      SI
=============  ==============  =========================================
length x1      mm              1e-3 m
velocity x2    mm/s            1e-3 m/s
force          N               N
stiffness ke   N/mm            1e3 N/m
damping be     N*s/mm          1e3 N*s/m
mass m         N*s^2/mm        1e3 kg   (the paper's unit mass = 1000 kg)
time           s               s
=============  ==============  =========================================

Gains follow: kp in N/mm per unit mass, kd in N*s/mm per unit mass, kf dimensionless.
MuJoCo and Pinocchio run in SI; only the arm package converts, through these helpers.
"""

from __future__ import annotations

MM = 1e-3  #: metres per millimetre


def mm_to_m(x: float) -> float:
    """Length or velocity: mm -> m (mm/s -> m/s)."""
    return x * MM


def m_to_mm(x: float) -> float:
    """Length or velocity: m -> mm (m/s -> mm/s)."""
    return x / MM


def stiffness_to_si(ke: float) -> float:
    """Stiffness N/mm -> N/m."""
    return ke / MM


def damping_to_si(be: float) -> float:
    """Damping N*s/mm -> N*s/m."""
    return be / MM


def mass_to_si(m: float) -> float:
    """Mass N*s^2/mm -> kg."""
    return m / MM


def mass_from_si(m_kg: float) -> float:
    """Mass kg -> N*s^2/mm."""
    return m_kg * MM
