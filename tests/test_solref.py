"""``hyforce solref`` / ``hy.solref_for`` on MJCF models this project did not build: the
solref/solimp the closed form gives (Ahat = 1/m of the bodies), the press test's identified
ke, be (within 1e-4 relative; measured <= 1e-5), the pasted snippet, the JSON keys and the refusals."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import mujoco
import pytest

import hyforce_mj as hy
from hyforce_mj.arm.contact import CONTACT_IMPEDANCE
from hyforce_mj.cli import main
from hyforce_mj.errors import InputError

D = CONTACT_IMPEDANCE
#: a 0.5 kg box on a free joint resting on a plane (4 contact points)
BOX = """<mujoco><option timestep="0.001"/><worldbody>
  <geom name="floor" type="plane" size="1 1 0.1"/>
  <body name="box" pos="0 0 0.05"><freejoint/>
    <geom name="cube" type="box" size="0.05 0.05 0.05" mass="0.5"/></body>
</worldbody></mujoco>"""
#: a 0.3 kg sphere on a slide joint, 1 mm above a 2 kg block on another slide joint
SLIDE = """<mujoco><option timestep="0.0005"/><worldbody>
  <body name="block" pos="0 0 0.1"><joint name="lift" type="slide" axis="0 0 1"/>
    <geom name="block" type="box" size="0.1 0.1 0.02" mass="2"/></body>
  <body name="probe" pos="0 0 0.141"><joint name="press" type="slide" axis="0 0 1"/>
    <geom name="ball" type="sphere" size="0.02" mass="0.3"/></body>
</worldbody></mujoco>"""
#: a sphere at the end of a hinged link touching a fixed table (friction, pyramidal cone)
HINGE = """<mujoco><option timestep="0.0005"/><worldbody>
  <geom name="table" type="box" pos="0 0 -0.01" size="0.3 0.3 0.01"/>
  <body name="link" pos="0 0 0.2"><joint name="shoulder" type="hinge" axis="0 1 0"/>
    <geom name="rod" type="capsule" fromto="0 0 0 0.15 0 -0.15" size="0.01" mass="0.4"
          contype="0" conaffinity="0"/>
    <body name="tip" pos="0.15 0 -0.15"><geom name="tip" type="sphere" size="0.05" mass="0.2"/>
    </body></body>
</worldbody></mujoco>"""
#: (model, geom1, geom2, Ahat closed form [1/kg] or None, contact points)
MODELS = {"box": (BOX, "cube", "floor", 1 / 0.5, 4),
          "slide": (SLIDE, "ball", "block", 1 / 0.3 + 1 / 2.0, 1),
          "hinge": (HINGE, "tip", "table", None, 1)}
#: ke [N/mm], be [N*s/mm], timestep [s] (None: the model's)
CASES = {10.0: (0.3, None), 500.0: (1.0, 1e-4)}


def _write(tmp_path: Path, name: str) -> Path:
    p = tmp_path / f"{name}.xml"
    p.write_text(MODELS[name][0])
    return p


@pytest.mark.parametrize("ke", sorted(CASES))
@pytest.mark.parametrize("name", sorted(MODELS))
def test_press_identifies_ke_be(tmp_path: Path, name: str, ke: float) -> None:
    _, g1, g2, ahat, points = MODELS[name]
    be, dt = CASES[ke]
    r = hy.solref_for(_write(tmp_path, name), g1, g2, ke, be, timestep=dt)
    assert r.contact_points == points
    if ahat is not None:  # a free or slide-jointed body: body_invweight0 = 1/m
        assert r.Ahat == pytest.approx(ahat, rel=1e-9)
    # solref per point = -(ke, be)/points * (1 - d) * Ahat [SI: N/m, N*s/m]
    assert r.solref[0] == pytest.approx(-ke * 1e3 / points * (1 - D) * r.Ahat, rel=1e-12)
    assert r.solref[1] == pytest.approx(-be * 1e3 / points * (1 - D) * r.Ahat, rel=1e-12)
    assert r.solimp == (D, D, 0.001, 0.5, 2.0)
    assert r.samples > 500
    assert abs(r.ke_error) < 1e-4 and abs(r.be_error) < 1e-4, (r.ke_error, r.be_error)  # ~1e-5
    assert r.ke_identified == pytest.approx(ke * (1 + r.ke_error), rel=1e-12)
    assert r.condim == 3 and r.elliptic  # the geoms' friction on a pyramidal model: elliptic


def test_pasted_snippet_and_compiled_model(tmp_path: Path) -> None:
    """The snippet pasted into the model gives the same pair (an existing pair is used), and
    a compiled MjModel (no spec: the geoms carry the values) identifies the same law."""
    first = hy.solref_for(_write(tmp_path, "slide"), "ball", "block", 10.0, 0.3)
    pasted = tmp_path / "pasted.xml"
    pasted.write_text(SLIDE.replace("</mujoco>", first.snippet() + "</mujoco>"))
    m = mujoco.MjModel.from_xml_path(str(pasted))
    assert m.npair == 1 and tuple(m.pair_solref[0]) == pytest.approx(first.solref, rel=1e-8)
    again = hy.solref_for(pasted, "ball", "block", 10.0, 0.3)
    assert again.solref == pytest.approx(first.solref, rel=1e-8)
    assert abs(again.ke_error) < 1e-3 and abs(again.be_error) < 1e-3
    compiled = hy.solref_for(mujoco.MjModel.from_xml_string(BOX), "cube", "floor", 10.0, 0.3)
    assert abs(compiled.ke_error) < 1e-3 and abs(compiled.be_error) < 1e-3


def test_cli_json_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.json"
    assert main(["solref", str(_write(tmp_path, "box")), "--geom1", "cube", "--geom2", "floor",
                 "--ke", "10", "--be", "0.3", "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert json.loads(out.read_text()) == r
    assert {"solref", "solimp", "ke_identified", "be_identified", "ke_error",
            "be_error"} <= set(r)
    assert r["solref"] == pytest.approx([-10e3 / 4 * (1 - D) * 2.0, -0.3e3 / 4 * (1 - D) * 2.0])
    assert abs(r["ke_error"]) < 1e-3 and abs(r["be_error"]) < 1e-3
    assert main(["solref", str(_write(tmp_path, "box")), "--geom1", "cube", "--geom2", "floor",
                 "--ke", "10", "--be", "0.3"]) == 0
    text = capsys.readouterr().out
    assert '<pair geom1="cube" geom2="floor" condim="3" solref="-4995 -149.85"' in text
    assert "Ahat = 2 1/kg" in text


def test_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    box = str(_write(tmp_path, "box"))
    assert main(["solref", box, "--geom1", "cub", "--geom2", "floor", "--ke", "10",
                 "--be", "0.3"]) == 2
    assert capsys.readouterr().err == ("hyforce: error: --geom1: unknown geom 'cub'; "
                                       "did you mean 'cube'?\n")
    # ke 500 N/mm on 0.5 kg at 1 ms: 1/sqrt(ke (1-d) Ahat) = 1.0005 ms < 2 timesteps
    assert main(["solref", box, "--geom1", "cube", "--geom2", "floor", "--ke", "500",
                 "--be", "0.3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyforce: error: --timestep: timestep 0.001 s is too coarse")
    tau = 1 / math.sqrt(500e3 * (1 - D) * 2.0)
    limit = float(re.search(r"needs timestep <= ([\d.e-]+) s", err).group(1))  # type: ignore[union-attr]
    assert limit == pytest.approx(tau / 2, rel=1e-3)
    ke_max = float(re.search(r"ke <= ([\d.e+-]+) N/mm", err).group(1))  # type: ignore[union-attr]
    assert ke_max == pytest.approx(1 / (4e-6 * (1 - D) * 2.0) / 1e3, rel=1e-3)
    assert hy.solref_for(box, "cube", "floor", 500.0, 0.3, timestep=limit).ke_error < 1e-3
    assert main(["solref", str(tmp_path / "none.xml"), "--geom1", "a", "--geom2", "b",
                 "--ke", "10", "--be", "0.3"]) == 2
    assert capsys.readouterr().err.endswith("none.xml: no such file\n")
    with pytest.raises(InputError, match="solref.geom2: geoms 'tip' and 'tip' are on the same"):
        hy.solref_for(_write(tmp_path, "hinge"), "tip", "tip", 10.0, 0.3)
    fixed = tmp_path / "fixed.xml"
    fixed.write_text('<mujoco><worldbody><geom name="a" size="0.1"/><body name="b">'
                     '<geom name="c" size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(InputError, match="solref.geom1: .* both fixed to the world"):
        hy.solref_for(fixed, "a", "c", 10.0, 0.3)
