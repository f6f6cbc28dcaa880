"""The study "a design made for Kelvin-Voigt on other surfaces" (studies/contact_models.py,
studies/contact_map.py, ``hyforce contact-models``) on the reduced model. References: the
design procedure (Lemma 5.1 and Sec. V, held to the paper's numbers in test_design.py), the
runs themselves (each row against its own ``run``), the free-impact closed form. Units: N,
mm, s."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.core.contact import HuntCrossley
from hyforce_mj.core.design import design
from hyforce_mj.errors import InputError
from hyforce_mj.loop.run import run
from hyforce_mj.scenario import load
from hyforce_mj.studies.contact_map import no_bounce_map
from hyforce_mj.studies.contact_models import (
    ContactModelsParams,
    _start,
    hunt_crossley_variant,
    lemma_conditions,
    study,
)

ROOT = Path(__file__).resolve().parents[1]


def test_lemma_conditions_on_the_design_surface_are_the_designs_own() -> None:
    sc = load("paper_nominal")
    ref = design(ke=10.0, be=0.3, fd=5.0, kp=2.0, kd=0.5)
    got = lemma_conditions(sc, 10.0, 0.3, 2.5477)
    assert got["kf_range"] == pytest.approx(ref.kf_range, rel=1e-12)
    assert got["gamma1_max"] == pytest.approx(ref.gamma1_range[1], rel=1e-12)  # 0.7087 N
    assert got["v_star"] == pytest.approx(ref.v_max, rel=1e-12)  # 4.4007 mm/s
    assert got["kf_ok"] and got["cond13"] and got["gamma1_ok"] and got["v_ok"]
    # a Hunt-Crossley surface linearised at x1F = fd/ke: be_lin = d*fd; d = 0.01 gives
    # 0.05 N*s/mm, where gamma1 = 0.61 N lies above gamma1_max
    lin = lemma_conditions(sc, 10.0, HuntCrossley(10.0, 0.01).linearized_be(0.5), None)
    assert lin["gamma1_max"] < 0.61 and lin["gamma1_ok"] is False and lin["v_ok"] is None
    assert all(v is None for v in lemma_conditions(sc, 10.0, 0.0, 1.0).values())


def test_the_variant_keeps_the_design_and_changes_only_the_surface() -> None:
    for name in ("paper_nominal", "robust_box"):
        sc = load(name)
        hc = hunt_crossley_variant(sc, 0.2)
        assert hc.surface == HuntCrossley(sc.environment.ke, 0.2)
        for k in ("kf", "x1d", "gamma1", "gamma2", "kp", "kd", "fd"):
            assert getattr(hc.controller, k) == getattr(sc.controller, k)


def test_study_rows_are_their_runs_and_the_bounce_boundary_is_bracketed() -> None:
    """From 3 v* (impact 13.2 mm/s) the nominal design bounces on an undamped and a barely
    damped Hunt-Crossley surface and not on d = 0.03; the bisected boundary brackets it."""
    sc = load("paper_nominal")
    res = study([sc], ContactModelsParams(dissipation=(0.0, 0.01, 0.03), starts=("3v*",)))
    rows = list(res.table)
    assert [r["model"] for r in rows] == ["kelvin_voigt"] + ["hunt_crossley"] * 3
    kv, d0, d1, d3 = rows
    assert kv["impact_velocity"] == pytest.approx(3 * sc.design.v_max, rel=1e-9)
    assert kv["bounces"] == 0 and d0["bounces"] > 0 and d1["bounces"] > 0 and d3["bounces"] == 0
    assert d0["restitution"] == 1.0 and d0["be_lin"] == 0.0 and d0["kf_ok"] is None
    e = HuntCrossley(10.0, 0.03).restitution(d3["impact_velocity"])
    assert d3["restitution"] == pytest.approx(e) and 0.78 < e < 0.8
    direct = run(_start(hunt_crossley_variant(sc, 0.01), "3v*", sc.design.v_max))
    assert direct.metrics.bounces == d1["bounces"] and direct.metrics.switches == d1["switches"]
    assert float(np.max(direct.fc)) == d1["peak_force"]
    b = res.bounce[0]
    assert b["min_d_bounce"] == 0.0 and b["max_d_bounce"] == 0.01
    lo, hi = b["boundary"]
    assert 0.01 <= lo < hi <= 0.03 and hi - lo <= 0.02 / 2**10 * 1.0001
    for d, bounced in ((lo, True), (hi, False)):
        r = study([sc], ContactModelsParams(dissipation=(d,), starts=("3v*",))).table
        assert (list(r)[1]["bounces"] > 0) is bounced


def test_params_refuse_bad_values_naming_the_field() -> None:
    with pytest.raises(InputError, match="contact_models.dissipation"):
        ContactModelsParams(dissipation=(-0.1,))
    with pytest.raises(InputError, match="contact_models.starts"):
        ContactModelsParams(starts=("near",))
    hc = hunt_crossley_variant(load("paper_nominal"), 0.1)
    with pytest.raises(InputError, match="must be a reduced Kelvin-Voigt scenario"):
        study([hc])


def test_no_bounce_map_statuses_are_the_runs() -> None:
    sc = load("paper_nominal")
    m = no_bounce_map(sc, (0.01,), x1=(-5.0, 0.0, 2), x2=(0.0, 20.0, 2), duration=4.0)
    kv, hc = m.status["Kelvin-Voigt"], m.status["HC d = 0.01"]
    assert kv.shape == hc.shape == (2, 2)
    # the fast start (x1_0 = -1.25 mm, x2_0 = 15 mm/s) bounces on the barely damped surface
    r = run(hunt_crossley_variant(sc, 0.01).replace(initial={"x1": -1.25, "x2": 15.0},
                                                    run={"duration": 4.0}))
    assert (hc[1, 1] == "bounce") == (r.metrics.bounces > 0) and r.metrics.bounces > 0
    assert np.all(kv == "clean")
    assert m.summary()["Kelvin-Voigt"]["clean_fraction"] == 1.0


def test_cli_writes_the_study_and_refuses_bad_flags(tmp_path) -> None:
    out = tmp_path / "cm"
    cmd = [sys.executable, "-m", "hyforce_mj.cli", "contact-models", "paper_nominal",
           "--dissipation", "0.06", "--starts", "scenario", "--out", str(out), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert {p.name for p in out.iterdir()} >= {"contact_models.csv", "contact_models.md",
                                              "contact_models.json", "contact_models.png"}
    assert json.loads((out / "contact_models.json").read_text())["rows"] == doc["rows"]
    kv, hc = doc["rows"]
    # d = 0.06 = be/fd: the linearisation is the design's surface, Lemma 5.1 holds there
    assert hc["be_lin"] == pytest.approx(0.3) and hc["kf_ok"] and hc["gamma1_ok"]
    assert kv["switches"] == hc["switches"] == 1 and hc["bounces"] == 0
    bad = subprocess.run(cmd[:5] + ["--dissipation", "0,-1"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("hyforce: error: --dissipation")
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("mine")
    refused = subprocess.run(cmd[:5] + ["--out", str(tmp_path / "theirs")], capture_output=True,
                             text=True, cwd=ROOT, timeout=120)
    assert refused.returncode == 2 and "--out" in refused.stderr
    assert (tmp_path / "theirs" / "notes.txt").read_text() == "mine"
