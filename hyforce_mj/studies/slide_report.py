"""The sliding study's report (:mod:`hyforce_mj.studies.slide`): its table as CSV and
Markdown (``ROW_KEYS``, forces in N, lengths in mm), the figures ``force.png``, ``path.png``,
``tracking.png`` (+ ``default_rows.png``), and :func:`write`, which puts them in a folder whole.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..arm.sliding import samples
from ..io.outfolder import writing
from ..io.results import dumps
from .slide import ROW_DEFINITIONS, ROW_KEYS, Study


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


MD_COLUMNS = (("case", "case"), ("force_band_max_n", "band max [N]"),
              ("force_band_rms_n", "band rms [N]"), ("static_band_max_n", "static band max [N]"),
              ("mu0_max_dfc_n", "max |fc - fc(mu=0)| [N]"),
              ("tracking_error_max_mm", "track max [mm]"),
              ("tracking_error_rms_mm", "track rms [mm]"), ("false_releases", "false rel."),
              ("bounces", "bounces"), ("creep_max_mm", "creep [mm]"),
              ("friction_ratio_min", "|ft|/(mu fn) min"),
              ("reduced_window_dx_rel", "dx1/(fd/ke) vs reduced, moving"),
              ("max_force_prediction_error_n", "f_n pred. err [N]"),
              ("max_friction_prediction_error_n", "f_t pred. err [N]"),
              ("peak_torque_ratio", "peak torque/limit"))


def markdown(st: Study) -> str:
    """The table as Markdown, with the definitions."""
    head = "| " + " | ".join(h for _, h in MD_COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(MD_COLUMNS)]
    for r in st.rows:
        lines.append("| " + " | ".join(f"`{r[k]}`" if k == "case" else _fmt(r[k])
                                       for k, _ in MD_COLUMNS) + " |")
    t = st.scenario.task
    assert t is not None
    lines += ["", f"Scenario `{st.scenario.name}`: {t.path} of {t.length:g} mm at "
                  f"direction {t.direction_deg:g} deg in the plate's tangent frame, ramps "
                  f"{t.ramp:g} s, start {t.start!r} (+{t.settle:g} s), runs of {st.duration:g} s; "
                  f"{st.sensor()['text']}."]
    lines += [f"- {k}: {v}" for k, v in ROW_DEFINITIONS.items()]
    return "\n".join(lines) + "\n"


def csv(st: Study) -> str:
    lines = [",".join(ROW_KEYS)]
    for r in st.rows:
        lines.append(",".join("" if r[k] is None else repr(r[k]) if isinstance(r[k], float)
                              else str(r[k]) for k in ROW_KEYS))
    return "\n".join(lines) + "\n"


def figures(st: Study, folder: str | Path) -> list[Path]:
    """``force.png`` (fc - fd vs t, moving phase shaded, the band of each case),
    ``path.png`` (reference vs actual tangential path, and their difference) and
    ``tracking.png`` (tracking error vs t) of the sliding cases and static presses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    out: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        out.append(folder / name)
        fig.savefig(out[-1])
        plt.close(fig)

    fd = st.scenario.fd
    by = {r["case"]: r for r in st.rows}
    speeds = sorted({r["speed"] for r in st.rows if r["kind"] == "slide"})
    colours = plt.get_cmap("viridis")
    mus = sorted({r["mu"] for r in st.rows})
    col = {m: colours(0.15 + 0.7 * i / max(1, len(mus) - 1)) for i, m in enumerate(mus)}

    fig, axs = plt.subplots(len(speeds), 1, figsize=(8.5, 3.2 * len(speeds)), dpi=130,
                            squeeze=False)
    for ax, v in zip(axs[:, 0], speeds, strict=True):
        rows = [r for r in st.rows if r["speed"] == v and r["kind"] in ("slide",)]
        t0, t1 = rows[0]["window_start"], rows[0]["window_end"]
        ax.axvspan(t0, t1, color="0.92", label="moving phase")
        static = by.get("static_mu0")
        if static is not None:
            d = samples(st.runs["static_mu0"].solution.data)
            ax.plot(d[:, 0], 1e3 * (d[:, 4] - fd), color="0.4", ls=":", lw=1.0,
                    label="static press")
        for r in rows:
            d = samples(st.runs[r["case"]].solution.data)
            ax.plot(d[:, 0], 1e3 * (d[:, 4] - fd), color=col[r["mu"]], lw=1.0,
                    label=f"mu = {r['mu']:g}: band {1e3 * r['force_band_max_n']:.3g} mN")
            b = 1e3 * r["force_band_max_n"]
            ax.axhline(b, color=col[r["mu"]], lw=0.6, ls="--")
            ax.axhline(-b, color=col[r["mu"]], lw=0.6, ls="--")
        lim = 1.6e3 * max(r["force_band_max_n"] for r in rows)
        ax.set_ylim(-lim, lim)
        ax.set_xlim(t0 - 0.5, st.duration)
        ax.set_ylabel(r"$f_c - f_d$ [mN]")
        ax.set_title(f"{v:g} mm/s: normal force while sliding (band = max |fc - fd| while "
                     "moving)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t [s]")
    save(fig, "force.png")

    slides = [r for r in st.rows if r["kind"] == "slide"]
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.2), dpi=130)
    for r in slides:
        lg = st.logs[r["case"]]
        ls = "-" if r["speed"] == speeds[0] else "--"
        if r is slides[0]:
            axs[0].plot(lg[:, 3], lg[:, 4], color="k", lw=3, alpha=0.25, label="reference")
        axs[0].plot(lg[:, 1], lg[:, 2], color=col[r["mu"]], ls=ls, lw=1.0,
                    label=f"{r['speed']:g} mm/s, mu {r['mu']:g}")
        axs[1].plot(1e3 * (lg[:, 1] - lg[:, 3]), 1e3 * (lg[:, 2] - lg[:, 4]),
                    color=col[r["mu"]], ls=ls, lw=0.8)
    axs[0].set_xlabel("t1 [mm]")
    axs[0].set_ylabel("t2 [mm]")
    axs[0].set_title("tangential path of the tip centre (plate frame)", fontsize=9)
    axs[0].axis("equal")
    axs[0].legend(fontsize=7)
    axs[1].set_xlabel(r"actual - reference, t1 [$\mu$m]")
    axs[1].set_ylabel(r"t2 [$\mu$m]")
    axs[1].set_title("tracking error in the tangent plane", fontsize=9)
    axs[1].axis("equal")
    for a in axs:
        a.grid(alpha=0.3)
    save(fig, "path.png")

    fig, ax = plt.subplots(figsize=(8.5, 3.6), dpi=130)
    for r in slides:
        lg = st.logs[r["case"]]
        e = np.hypot(lg[:, 1] - lg[:, 3], lg[:, 2] - lg[:, 4])
        ls = "-" if r["speed"] == speeds[0] else "--"
        ax.plot(lg[:, 0], 1e3 * e, color=col[r["mu"]], ls=ls, lw=0.9,
                label=f"{r['speed']:g} mm/s, mu {r['mu']:g}")
    for v in speeds:
        r0 = next(r for r in slides if r["speed"] == v)
        ax.axvspan(r0["window_start"], r0["window_end"], color="0.85", alpha=0.35)
    ax.set_xlim(min(r["window_start"] for r in slides) - 0.5, st.duration)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"tracking error [$\mu$m]")
    ax.set_title("tangential tracking error |p - p_ref(t)| (moving phases shaded)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    save(fig, "tracking.png")

    ablation = [r for r in st.rows if r["kind"] == "default_rows"]
    if ablation:
        fig, axs = plt.subplots(len(speeds), 1, figsize=(8.5, 3.0 * len(speeds)), dpi=130,
                                squeeze=False)
        for ax, v in zip(axs[:, 0], speeds, strict=True):
            rows = [r for r in ablation if r["speed"] == v]
            if not rows:
                continue
            ax.axvspan(rows[0]["window_start"], rows[0]["window_end"], color="0.92",
                       label="moving phase")
            for r in rows:
                d = samples(st.runs[r["case"]].solution.data)
                ax.plot(d[:, 0], d[:, 4], color=col[r["mu"]], lw=1.0,
                        label=f"default rows, mu = {r['mu']:g}")
                cal = f"v{v:g}_mu{r['mu']:g}"
                if cal in st.runs:
                    d = samples(st.runs[cal].solution.data)
                    ax.plot(d[:, 0], d[:, 4], color=col[r["mu"]], lw=0.8, ls=":",
                            label=f"calibrated rows, mu = {r['mu']:g}")
            ax.axhline(fd, color="tab:green", ls="--", lw=0.8, label="$f_d$")
            ax.set_xlim(rows[0]["window_start"] - 0.5, st.duration)
            ax.set_ylabel("$f_c$ [N]")
            ax.set_title(f"{v:g} mm/s: MuJoCo's default friction rows (b_t = be, impratio 1) "
                         "against the calibrated ones", fontsize=9)
            ax.legend(fontsize=7, loc="lower right")
            ax.grid(alpha=0.3)
        axs[-1, 0].set_xlabel("t [s]")
        save(fig, "default_rows.png")
    return out


#: what ``write`` writes (and ``default_rows.png`` with the ablation's runs)
FILES = ("slide.json", "slide.csv", "slide.md", "force.png", "path.png", "tracking.png")


def write(st: Study, out: str | Path, *, force: bool = False) -> list[Path]:
    """``slide.json``, ``slide.csv``, ``slide.md`` and the figures in ``out``, each whole,
    beside the folder's other files (``outfolder.writing``; others' files: ``force``)."""
    out = Path(out)
    with writing(out, "slide.out", "slide", force=force) as tmp:
        (tmp / "slide.json").write_text(dumps(st.summary()) + "\n")
        (tmp / "slide.csv").write_text(csv(st))
        (tmp / "slide.md").write_text(markdown(st))
        names = [p.name for p in figures(st, tmp)]
    return [out / n for n in ("slide.json", "slide.csv", "slide.md", *names)]
