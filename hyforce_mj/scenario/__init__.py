"""Scenario files (TOML), validated once, in one place. Units: N, mm, s (see units.py).

::

    [plant]        kind = "reduced" | "arm";  mass [N*s^2/mm] = 1;
                   contact = "bilateral" | "unilateral" (default bilateral; always unilateral
                   on the arm, whose MuJoCo contact cannot pull)
    [environment]  ke [N/mm] (> 0);  be [N*s/mm] (> 0);  mu [-] = 0 (plate friction, arm only:
                   0 frictionless, > 0 Coulomb with MuJoCo's elliptic cone, condim 3);
                   step = { t [s], ke [N/mm], be [N*s/mm] }: the surface changes at t
                   (contact.SurfaceStep; ke, be default to the values before); a ke above
                   1e3 N/mm or be above 1e2 N*s/mm is noted as N/m typed as N/mm (unit_slips);
                   model = "kelvin_voigt" | "hunt_crossley" (dissipation [s/mm], no be) |
                   "hydroelastic" (the Drake arm): see :mod:`.contact_model`
    [controller]   law = "hybrid" | "discontinuous" | "threshold" | "affine";
                   design = "auto" | "manual" | "robust"
                   kp [1/s^2] = 2;  kd [1/s] = 0.5 (per unit mass);  kf [-];  fd [N];  x1d [mm]
                   gamma1, gamma2 [N] (hysteresis);  gamma [N] (threshold law; default gamma2)
                   p1 = 2, p2 = 0.005 (Lemma 5.1's P_f eigenvalues, used by auto and robust)
                   design_ke [N/mm], design_be [N*s/mm]: the surface the controller is designed
                   for (design = "auto"; default: [environment]'s, i.e. no model mismatch)
                   ke_range [N/mm], be_range [N*s/mm] = [lo, hi]; certificate = "per-plant" |
                   "fixed" (design = "robust", see hyforce_mj.robust)
                   law = "affine": [[controller.mode]] (name, u) and [[controller.guard]]
                   (from, to, when, strict) tables, fd [N] (what the metrics judge), x1d
                   [mm] optional; design = "manual" (see hyforce_mj.affine)
    [initial]      x1 [mm] = -1;  x2 [mm/s] = 0;  q = 0 | 1 (law = "affine": a mode's
                   0-based index or its name)
    [noise]        force_std [N], position_std [mm], velocity_std [mm/s], seed, sample_time [s]
    [sensor]       the force sensor pipeline (hyforce_mj.sensing): source = "contact" | "wrist",
                   bias [N], drift [N/sqrt(s)], lowpass_hz [Hz] | moving_average [samples],
                   hold [samples], quantization [N], delay [samples], tare (wrist)
    [run]          duration [s] = 10;  output_dt [s] = 1e-3;  max_jumps = 10000;
                   chatter_dwell [s] = 0 (> 0: jumps closer than this stop the run as "zeno")
    [arm]          see hyforce_mj.arm.config (only with plant.kind = "arm")
    [task]         a tangential path while the force is regulated: see hyforce_mj.arm.task
                   (the arm only; the reduced model ignores it and mu)

With ``design = "auto"`` the missing kf, x1d, gamma1, gamma2 come from the design
procedure (Lemma 5.1, Sec. V) for the controller's belief ``design_ke, design_be``; given ones
are checked against their admissible ranges. With ``design = "robust"`` they come from
``robust.robust_design`` over ``ke_range x be_range`` (one design for every surface of the
box). With ``design = "manual"`` every gain the law uses must be given. The plant (reduced
model or arm) always presses on ``[environment]``, the truth; so does the sampling check.

The package: :mod:`.schema` (the sections' dataclasses and per-key checks), :mod:`.model`
(``Scenario``, ``from_dict``), :mod:`.controller` (the design step), :mod:`.checks` (the
sampling period, unit slips), :mod:`.variants` (typed variants), :mod:`.files` (``load``,
the shipped scenarios, ``to_dict``), :mod:`.arm`, :mod:`.task`, :mod:`.sensor` (those sections).
"""

from __future__ import annotations

from .checks import BE_PLAUSIBLE, KE_PLAUSIBLE, SAMPLING_BOUND, check_period, loop_rate, unit_slips
from .files import SHIPPED, as_scenario, load, resolve, shipped, to_dict
from .model import Scenario, from_dict
from .schema import (
    SECTIONS,
    ControllerConfig,
    EnvironmentConfig,
    InitialConfig,
    PlantConfig,
    RunConfig,
)

__all__ = ["BE_PLAUSIBLE", "KE_PLAUSIBLE", "SAMPLING_BOUND", "SECTIONS", "SHIPPED",
           "ControllerConfig", "EnvironmentConfig", "InitialConfig", "PlantConfig", "RunConfig",
           "Scenario", "as_scenario", "check_period", "from_dict", "load", "loop_rate", "resolve",
           "shipped", "to_dict", "unit_slips"]
