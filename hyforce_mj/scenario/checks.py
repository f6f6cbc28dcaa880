"""Checks across sections: the sampled loop's period against the closed loop's fastest rate (on the
true surface), and values far outside any real surface (a likely unit slip, noted).
"""

from __future__ import annotations

import math

from ..errors import ScenarioError
from .schema import ControllerConfig, EnvironmentConfig

SAMPLING_BOUND = 0.3  #: largest rate*dt accepted for a sampled (zero-order-hold) loop


def loop_rate(c: ControllerConfig, env: EnvironmentConfig, mass: float) -> float:
    """Fastest rate of the closed loop [1/s]: max of kf*be/m, sqrt(kf*ke/m) (force loop),
    sqrt(kp + ke/m), kd + be/m (position loop in contact; Hunt-Crossley: be = ke*dissipation*
    max(fd/ke, x1d), its damping there). ``env`` is the true surface (not
    the controller's belief design_ke, design_be): the sampled loop is stable or not on the
    plant it runs on."""
    ke, be = env.ke / mass, env.be / mass
    if env.model == "hunt_crossley":  # its damping at the deepest penetration the loop holds
        reach = max(float(c.fd or 0.0) / env.ke, float(c.x1d or 0.0))
        be = env.ke * float(env.dissipation or 0.0) * reach / mass
    kf = float(c.kf)  # type: ignore[arg-type]
    return max(kf * be, math.sqrt(kf * ke), math.sqrt(c.kp + ke), c.kd + be)


def _above(x: float, bound: float) -> str:
    """``x`` (> bound) with the fewest significant digits (>= 3) that print it above bound."""
    for digits in range(3, 18):
        text = f"{x:.{digits}g}"
        if float(text) > bound:
            return text
    return repr(x)


# Above these a surface is most likely given in SI, 1000x too large (N/m typed as N/mm, N*s/m
# as N*s/mm): a note (Scenario.notes), and the sampling refusal names the slip.
#: N/mm (1e6 N/m): the paper's surfaces are 5-50 N/mm; only metal on metal is stiffer (Hertz, a
#: 20 mm steel tip at 5 N: ~2e4 N/mm), while 1e3-1e6 is the usual range of stiffnesses in N/m
KE_PLAUSIBLE = 1e3


#: N*s/mm (1e5 N*s/m): over 100x the damping of real contacts (~0.01-1 N*s/mm; the paper's 0.3)
BE_PLAUSIBLE = 1e2


def _slip(field: str, value: float, what: str, short: bool) -> str | None:
    """The note for a stiffness (``what = "ke"``) or damping (``"be"``) above its plausible
    bound (``short``: the clause a refusal appends), else None."""
    unit, si, bound, kind = (("N/mm", "N/m", KE_PLAUSIBLE, "as stiff as metal on metal") if
                             what == "ke" else
                             ("N*s/mm", "N*s/m", BE_PLAUSIBLE, "over 100x any real contact's "
                                                               "damping"))
    if not value > bound:
        return None
    if short:
        return f"{field} = {value:g} {unit} ({si} typed as {unit}? {value / 1000:g} {unit})"
    return (f"{field}: {value:g} {unit} is above {bound:g} {unit} ({kind}); {si} typed as "
            f"{unit}? {value:g} {si} = {value / 1000:g} {unit}")


def unit_slips(env: EnvironmentConfig, c: ControllerConfig | None = None,
               short: bool = False) -> list[str]:
    """One note per stiffness or damping (the surface, its step, the controller's belief and
    box) above ``KE_PLAUSIBLE`` / ``BE_PLAUSIBLE``, naming the likely unit slip."""
    vals: list[tuple[str, float | None, str]] = [
        ("environment.ke", env.ke, "ke"), ("environment.be", env.be, "be")]
    if env.step is not None:
        vals += [("environment.step.ke", env.step.ke, "ke"),
                 ("environment.step.be", env.step.be, "be")]
    if c is not None:
        vals += [("controller.design_ke", c.design_ke, "ke"),
                 ("controller.design_be", c.design_be, "be"),
                 ("controller.ke_range", c.ke_range[1] if c.ke_range else None, "ke"),
                 ("controller.be_range", c.be_range[1] if c.be_range else None, "be")]
    out = [_slip(f, v, w, short) for f, v, w in vals if v is not None]
    return [n for n in out if n is not None]


def check_period(where: str, dt: float, c: ControllerConfig, env: EnvironmentConfig,
                 mass: float, rate: float | None = None) -> None:
    """Refuse a control/sensor period too coarse for the loop (rate*dt > SAMPLING_BOUND);
    ``rate`` [1/s] if given (an affine law's ``loop_rate``), else ``loop_rate``'s."""
    rate = loop_rate(c, env, mass) if rate is None else rate
    if rate * dt > SAMPLING_BOUND:
        slip = ", ".join(unit_slips(env, short=True))
        slip = f"; is the surface in SI units? {slip}" if slip else ""
        raise ScenarioError(where, f"{dt:g} s is too coarse for this loop: rate*dt = "
                                   f"{_above(rate * dt, SAMPLING_BOUND)} > {SAMPLING_BOUND} "
                                   f"(rate {rate:.4g} 1/s from "
                                   f"kf, ke, be, kp, kd, mass); use <= {SAMPLING_BOUND / rate:.3g} s"
                                   + slip)
