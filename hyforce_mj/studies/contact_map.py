"""No-bounce maps per contact model on the reduced model (``hyforce contact-models --map``):
a Kelvin-Voigt design started from a grid of approach states, on its own Kelvin-Voigt surface
and on Hunt-Crossley surfaces of the same ke (``hunt_crossley_variant``, also the study's).

Grid as ``hyforce basin``'s (``basin_start.centres``: the centres of ``n`` equal cells of
``x1 = (lo, hi, n)`` [mm], ``x2 = (lo, hi, n)`` [mm/s]), start mode q = 0, each run
``duration`` s (default: the scenario's). Status of a start (the first that applies):
``bounce`` (trajectory.BOUNCE_DEFINITION), ``false_detection`` (a switch to force mode while
the true x1 < 0), ``clean`` (the run ends in force mode with the true force in the 5 % band,
``laws.metrics``' t_band; no certificate: Lemma 5.1's is for Kelvin-Voigt surfaces),
``unsettled`` (none of these, e.g. still oscillating on an undamped surface). Full-length
runs, no early stop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..loop.run import run
from ..scenario import Scenario
from .basin_start import Axis, _axis, centres
from .laws import metrics

MAP_X1: Axis = (-5.0, 0.0, 12)  #: mm (basin's default range, coarse)
MAP_X2: Axis = (0.0, 20.0, 12)  #: mm/s
MAP_DISSIPATION: tuple[float, ...] = (0.01, 0.06, 0.5)  #: s/mm
STATUS = ("clean", "bounce", "false_detection", "unsettled")


@dataclass(frozen=True)
class MapResult:
    """``status[model]``: an (n_x2, n_x1) array of STATUS words (rows x2, columns x1);
    ``models``: (label, dissipation or None for Kelvin-Voigt)."""

    design: str
    x1: Axis
    x2: Axis
    duration: float
    models: tuple[tuple[str, float | None], ...]
    status: dict[str, np.ndarray] = field(repr=False)

    def summary(self) -> dict[str, dict[str, Any]]:
        """Per model: the count of each status and the clean fraction."""
        out = {}
        for label, s in self.status.items():
            counts = {k: int(np.sum(s == k)) for k in STATUS}
            out[label] = counts | {"clean_fraction": counts["clean"] / s.size}
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"design": self.design, "x1": list(self.x1), "x2": list(self.x2),
                "duration": self.duration, "definitions": __doc__,
                "models": [{"label": lab, "dissipation": d} for lab, d in self.models],
                "summary": self.summary(),
                "status": {k: v.tolist() for k, v in self.status.items()}}

    def markdown(self) -> str:
        md = [f"No-bounce map of {self.design}: x1_0 in [{self.x1[0]:g}, {self.x1[1]:g}] mm, "
              f"x2_0 in [{self.x2[0]:g}, {self.x2[1]:g}] mm/s, {self.x1[2]} x {self.x2[2]} "
              f"starts, {self.duration:g} s each", "",
              "| surface | clean | bounce | false detection | unsettled | clean fraction |",
              "|---|---|---|---|---|---|"]
        for label, s in self.summary().items():
            md.append(f"| {label} | {s['clean']} | {s['bounce']} | {s['false_detection']} | "
                      f"{s['unsettled']} | {s['clean_fraction']:.3f} |")
        return "\n".join(md) + "\n"


def hunt_crossley_variant(sc: Scenario, d: float) -> Scenario:
    """``sc`` (a Kelvin-Voigt design) on a Hunt-Crossley surface of the same ke and
    dissipation ``d`` [s/mm], its controller unchanged (design = "auto": the belief pinned to
    the Kelvin-Voigt surface it was designed for)."""
    e, c = sc.environment, sc.controller
    ctrl = {}
    if c.design == "auto":
        ctrl = {"design_ke": e.ke if c.design_ke is None else c.design_ke,
                "design_be": e.be if c.design_be is None else c.design_be}
    return sc.replace(environment={"model": "hunt_crossley", "dissipation": float(d),
                                   "be": None}, controller=ctrl)


def _status(m: dict[str, Any], final_q: int) -> str:
    if m["bounces"]:
        return "bounce"
    if m["false_detections"]:
        return "false_detection"
    return "clean" if m["t_band"] is not None and final_q == 1 else "unsettled"


def no_bounce_map(sc: Scenario, dissipation: tuple[float, ...] = MAP_DISSIPATION,
                  x1: Axis = MAP_X1, x2: Axis = MAP_X2, duration: float | None = None
                  ) -> MapResult:
    """The map of ``sc`` (a Kelvin-Voigt design) on its surface and on Hunt-Crossley
    ``dissipation`` [s/mm] surfaces (module docstring)."""
    x1, x2 = _axis(x1, "contact_models.map_x1"), _axis(x2, "contact_models.map_x2")
    dur = float(duration if duration is not None else sc.run.duration)
    models: list[tuple[str, float | None]] = [("Kelvin-Voigt", None)]
    models += [(f"HC d = {d:g}", float(d)) for d in dissipation]
    status: dict[str, np.ndarray] = {}
    c1, c2 = centres(x1), centres(x2)
    for label, d in models:
        base = sc if d is None else hunt_crossley_variant(sc, d)
        base = base.replace(run={"duration": dur})
        grid = np.empty((len(c2), len(c1)), dtype=object)
        for i, v in enumerate(c2):
            for k, p in enumerate(c1):
                res = run(base.replace(initial={"x1": float(p), "x2": float(v), "q": 0}))
                grid[i, k] = _status(metrics(res, sc.fd), int(res.q[-1]))
        status[label] = grid
    return MapResult(sc.name, x1, x2, dur, tuple(models), status)


_COLORS = {"clean": "#4daf4a", "bounce": "#e41a1c", "false_detection": "#984ea3",
           "unsettled": "#bbbbbb"}


def map_figure(maps: list[MapResult], path: str | Path) -> Path:
    """One row per map (design), one panel per surface: each start's status over
    (x1_0, x2_0) -> PNG."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    n = max(len(m.status) for m in maps)
    fig = Figure(figsize=(3.2 * n, 3.1 * len(maps) + 0.6), dpi=130)
    axes = np.array(fig.subplots(len(maps), n, squeeze=False))
    cmap = ListedColormap([_COLORS[s] for s in STATUS])
    for row, res in zip(axes, maps, strict=True):
        for ax in row[len(res.status):]:
            ax.set_visible(False)
        for ax, (label, grid) in zip(row, res.status.items(), strict=False):
            idx = np.vectorize(STATUS.index)(grid).astype(float)
            ax.imshow(idx, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5,
                      vmax=len(STATUS) - 0.5,
                      extent=(res.x1[0], res.x1[1], res.x2[0], res.x2[1]))
            ax.set_title(f"{res.design}, {label}: clean {float(np.mean(grid == 'clean')):.0%}",
                         fontsize=8)
            ax.set_xlabel("start x1_0 [mm]", fontsize=8)
        row[0].set_ylabel("start x2_0 [mm/s]", fontsize=8)
    fig.legend(handles=[Patch(color=_COLORS[s], label=s) for s in STATUS], loc="lower center",
               ncol=len(STATUS), fontsize=8)
    fig.suptitle(f"No-bounce maps per contact model ({maps[0].duration:g} s runs)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path)
    return Path(path)
