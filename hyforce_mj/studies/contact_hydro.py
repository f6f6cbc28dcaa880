"""A Kelvin-Voigt design on hydroelastic plates (the Drake arm; ``hyforce contact-models
--hydroelastic``). Units: N, mm, s.

Drake's compliant-hydroelastic plate under the rigid tip sphere (radius r) presses with
``f = (E/h) V(x1) (1 + d*x2)``, ``V = pi x1^2 (r - x1/3)`` the cap's volume
(:mod:`hyforce_mj.drake.contact`). **The same static stiffness** as the design's surface
means the same force at the force loop's equilibrium ``x1F = fd/ke``: ``E/h = fd / V(x1F)``
(the slab thickness h is fixed, ``SLAB``, the modulus follows), so the run settles where the
Kelvin-Voigt one does. Its linearisation there (the Lemma 5.1 columns) is the Kelvin-Voigt
surface ``ke_lin = (E/h) pi (2 r x1F - x1F^2)`` (about 2 ke: the force grows like x1^2),
``be_lin = d*fd``. Each row runs the design (kept as designed, as on the Hunt-Crossley
surfaces of :mod:`.contact_models`) on the Panda in Drake, shaped to the scenario's mass,
from the study's starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..scenario import Scenario
from .laws import metrics

SLAB = 10.0  #: mm, the hydroelastic slab's thickness
DURATION = 2.0  #: s, each Drake run (a hydroelastic step costs ~10 ms: about 80 s a run)
COLUMNS_HYDRO = ("design", "start", "dissipation", "modulus", "ke_lin", "be_lin",
                 "impact_velocity", "peak_force", "overshoot", "bounces", "switches",
                 "false_detections", "t_band", "final_force", "duration", "kf_ok", "cond13", "gamma1_ok",
                 "v_ok", "termination")


def plate(sc: Scenario, tip_radius: float) -> tuple[float, float]:
    """``(E [N/mm^2], ke_lin [N/mm])`` of the plate of the same static stiffness (module
    docstring) for the tip radius r [mm]."""
    x1f = sc.fd / sc.environment.ke
    e_h = sc.fd / (math.pi * x1f * x1f * (tip_radius - x1f / 3.0))
    return e_h * SLAB, e_h * math.pi * (2.0 * tip_radius * x1f - x1f * x1f)


def hydroelastic_variant(sc: Scenario, d: float, duration: float = DURATION) -> Scenario:
    """The reduced design ``sc`` on the Drake arm pressing a hydroelastic plate of the same
    static stiffness with dissipation ``d`` [s/mm]; the controller as designed (its belief
    pinned to the design's surface)."""
    from ..scenario.arm import ArmConfig
    from ..scenario.model import from_dict

    modulus, _ = plate(sc, ArmConfig().tip_radius)
    doc: dict[str, Any] = {k: dict(v) if isinstance(v, dict) else v for k, v in sc.raw.items()}
    doc["plant"] = dict(doc.get("plant", {})) | {"kind": "arm"}
    doc["plant"].pop("contact", None)
    doc["environment"] = {"ke": sc.environment.ke, "model": "hydroelastic",
                          "dissipation": float(d), "hydroelastic_modulus": modulus,
                          "slab_thickness": SLAB}
    ctrl = dict(doc.get("controller", {}))
    if ctrl.get("design", "manual") == "auto":  # robust: the box is the belief already
        ctrl.setdefault("design_ke", sc.environment.ke)
        ctrl.setdefault("design_be", sc.environment.be)
    doc["controller"] = ctrl
    doc["run"] = dict(doc.get("run", {})) | {"duration": duration}
    doc["arm"] = {"engine": "drake"}
    doc.pop("noise", None)
    return from_dict(doc, name=f"{sc.name}_hydroelastic_d{d:g}")


def hydro_row(sc: Scenario, started: Scenario, design: str, start: str, d: float,
              duration: float, lemma: Callable[..., dict[str, Any]]) -> dict[str, Any]:
    """One Drake run of the design ``sc`` (``started``: it from the start named ``start``) on
    the hydroelastic plate ``d`` [s/mm]; ``lemma(sc, ke, be, impact)`` gives the Lemma 5.1
    columns (``contact_models.lemma_conditions``)."""
    from ..drake import require
    from ..loop.run import run
    from ..scenario.arm import ArmConfig

    require()
    res = run(hydroelastic_variant(started, d, duration))
    m = metrics(res, sc.fd)
    modulus, ke_lin = plate(sc, ArmConfig().tip_radius)
    be_lin = d * sc.fd
    lem = lemma(sc, ke_lin, be_lin, m["impact_velocity"])
    return {"design": design, "start": start, "dissipation": float(d), "modulus": modulus,
            "ke_lin": ke_lin, "be_lin": be_lin,
            **{k: m[k] for k in ("impact_velocity", "peak_force", "overshoot", "bounces",
                                 "switches", "false_detections", "t_band", "termination")},
            "final_force": res.metrics.final_force, "duration": duration,
            "kf_ok": lem["kf_ok"], "cond13": lem["cond13"], "gamma1_ok": lem["gamma1_ok"],
            "v_ok": lem["v_ok"]}


def markdown(rows: list[dict[str, Any]], fmt: Any) -> str:
    """The hydroelastic rows as a markdown table (``fmt(value, spec)`` formats a cell)."""
    if not rows:
        return ""
    md = ["", "On the Drake arm (Panda), hydroelastic plates of the same static stiffness "
          f"(slab {SLAB:g} mm, E from fd at x1F = fd/ke; {rows[0]['duration']:g} s each; "
          "ke_lin, be_lin: the plate's linearisation at x1F, the Lemma 5.1 columns' surface):",
          "",
          "| design | start | d [s/mm] | E [N/mm^2] | ke_lin [N/mm] | be_lin [N s/mm] | "
          "impact [mm/s] | peak fc [N] | overshoot [N] | bounces | switches | false det. | "
          "t in band [s] | final fc [N] | kf in (k-, k+) | (13) | gamma1 <= max | "
          "impact <= v* |", "|---" * 18 + "|"]
    for r in rows:
        md.append(f"| {r['design']} | {r['start']} | {r['dissipation']:g} | {r['modulus']:.4g} "
                  f"| {r['ke_lin']:.4g} | {r['be_lin']:.3g} | {fmt(r['impact_velocity'], '.4g')} "
                  f"| {fmt(r['peak_force'], '.4g')} | {fmt(r['overshoot'], '.3g')} | "
                  f"{r['bounces']} | {r['switches']} | {r['false_detections']} | "
                  f"{fmt(r['t_band'], '.3g')} | {r['final_force']:.4g} | {fmt(r['kf_ok'], '')} "
                  f"| {fmt(r['cond13'], '')} | {fmt(r['gamma1_ok'], '')} | "
                  f"{fmt(r['v_ok'], '')} |")
    return "\n".join(md) + "\n"
