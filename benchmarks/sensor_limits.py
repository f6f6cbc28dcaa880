"""What the [sensor] stages do to detection: thresholds by bisection (issue 14 item 4).

    python -m benchmarks.sensor_limits        # one JSON object, then a markdown table

* bias: the smallest constant bias [N] at which the hybrid law makes a false detection
  (a switch q 0 -> 1 while the true x1 < 0), to 1e-6 N; noise-free it is gamma2 (the
  free-flight reading is the bias itself); with the seeded sigma = 0.5 N noise of Fig. 9 lower;
* delay: the smallest delay [whole samples] at which the run bounces, with every delay below
  it run to check that none bounces (``violations``);
* low-pass: the lowest first-order cutoff [Hz] without a bounce (to 0.1 %).

Not a timing benchmark: the numbers are properties of the closed loop (deterministic).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hyforce_mj.scenario import load
from hyforce_mj.studies.sensor_limits import bias_threshold, delay_threshold, lowpass_threshold

SCEN = Path(__file__).resolve().parents[1] / "scenarios"

CASES = (  # (label, scenario, extra values, plant)
    ("reduced, ideal sensor (1 ms)", "paper_nominal", {}, None),
    ("reduced, sigma = 0.5 N (seed 0)", "fig9_sigma0p5", {}, None),
    ("arm (Panda), contact force", "arm_nominal", {}, None),
    ("arm (Panda), wrist sensor, tare", "arm_nominal", {"source": "wrist", "tare": True}, None),
)


def rows() -> list[dict[str, Any]]:
    """Every case's thresholds (the JSON that ``main`` prints)."""
    out = []
    for label, name, sensor, plant in CASES:
        sc = load(SCEN / f"{name}.toml")
        if sensor:
            sc = sc.with_values(sensor=sensor)
        bt = bias_threshold(sc, lo=0.0, hi=5.0, tol=1e-6, plant=plant)
        dt = delay_threshold(sc, hi=100, plant=plant)
        lp = lowpass_threshold(sc, plant=plant)
        out.append({"case": label, "scenario": name, "sensor": sensor,
                    "gamma2": sc.controller.gamma2, "bias": asdict(bt), "delay": asdict(dt),
                    "lowpass": asdict(lp)})
    return out


def table(rows: list[dict[str, Any]]) -> str:
    """The full markdown table (gamma2, the delay in ms, the delays below that bounce)."""
    md = ["| case | gamma2 [N] | first false detection at bias [N] | first bounce at delay "
          "[samples] (ms) | delays below that bounce | lowest low-pass cutoff without a bounce "
          "[Hz] |", "|---|---|---|---|---|---|"]
    for r in rows:
        b, d = r["bias"], r["delay"]
        md.append(f"| {r['case']} | {r['gamma2']:.6g} | {b['hi']:.6f} | {d['delay']} "
                  f"({1e3 * d['delay'] * d['sample_time']:g} ms) | "
                  f"{', '.join(map(str, d['violations'])) or 'none'} | "
                  f"{r['lowpass']['hi']:.4g} |")
    return "\n".join(md) + "\n"


def readme_table(rows: list[dict[str, Any]]) -> str:
    """The README's table: per case the bias of the first false detection [N] (annotated
    when it is gamma2, or gamma2 minus the wrist reading's tool inertia), the delay of the
    first bounce [samples] and the lowest first-order cutoff without a bounce [Hz]."""
    ms = {1e3 * r["delay"]["sample_time"] for r in rows}
    unit = f"samples of {ms.pop():g} ms" if len(ms) == 1 else "samples"
    md = ["| case | first false detection at bias [N] | first bounce at delay "
          f"[{unit}] | lowest first-order cutoff without a bounce [Hz] |", "|---|---|---|---|"]
    for r in rows:
        b, g2 = r["bias"]["hi"], r["gamma2"]
        note = ""
        if abs(b - g2) <= 2e-6:
            note = " (= gamma2: the free-flight reading is the bias)"
        elif r["sensor"].get("source") == "wrist":
            note = (f" (gamma2 minus the tool's inertia m_tool u/m = {1e3 * (g2 - b):.2g} mN)")
        d = r["delay"]
        delay = str(d["delay"]) if unit != "samples" else (
            f"{d['delay']} ({1e3 * d['delay'] * d['sample_time']:g} ms)")
        md.append(f"| {r['case'].replace(' (1 ms)', '')} | {b:.6f}{note} | {delay} | "
                  f"{r['lowpass']['hi']:.4g} |")
    return "\n".join(md) + "\n"


def main() -> None:
    found = rows()
    print(json.dumps(found, indent=1))
    print("\n" + table(found), end="")


if __name__ == "__main__":
    main()
