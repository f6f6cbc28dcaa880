"""Hunt-Crossley contact on the reduced model (issue 23, item 3): the scenario keys, the
refusals, and the integrator (reduced/hunt_crossley.py: solve_ivp DOP853 with event
location) against three independent references:

* a fixed-step RK4 with event bisection written here (no SciPy): switch and contact times
  within 1e-6 s, states within 1e-7 mm, 1e-6 mm/s;
* the exact Kelvin-Voigt simulator (closed-form flows) at dissipation = 0, be = 0;
* the closed-form first integral of a free Hunt-Crossley impact (Marhefka & Orin, IEEE
  Trans. SMC-A 29(6), 1999, eq. 12): ``(m/d^2)(d v - ln(1 + d v)) + ke x^2/2`` is constant
  in contact, so the exit velocity solves ``d v_o - ln(1 + d v_o) = d v_i - ln(1 + d v_i)``,
  and for small ``d v_i`` the restitution is ``e ~ 1 - (2/3) d v_i`` (Hunt & Crossley 1975).
Units: N, mm, s.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj.core.affine import Affine, AffineController
from hyforce_mj.core.contact import HuntCrossley, KelvinVoigt
from hyforce_mj.errors import ScenarioError
from hyforce_mj.loop.resolve import make_plant
from hyforce_mj.loop.run import run, run_sampled
from hyforce_mj.reduced.events import simulate_exact
from hyforce_mj.reduced.hunt_crossley import HuntCrossleyPlant, simulate_hc
from hyforce_mj.reduced.plant import ReducedPlant
from hyforce_mj.scenario import from_dict, load, to_dict
from hyforce_mj.sim.sensing import Sensor

ROOT = Path(__file__).resolve().parents[1]
FREE, CONTACT, RELEASED = 0, 1, 2


def nominal():
    return load("paper_nominal")


def hc_scenario(d: float, **sections):
    """The nominal design (made for ke = 10, be = 0.3) pressing on Hunt-Crossley ``d``."""
    sc = nominal().replace(environment={"model": "hunt_crossley", "dissipation": d,
                                        "be": None}, controller={"design_be": 0.3})
    return sc.replace(**sections) if sections else sc


# ---------------------------------------------------------------- the independent reference


def rk4_reference(controller, ke: float, d: float, m: float, x1: float, x2: float, q: int,
                  duration: float, h: float = 1e-4):
    """Fixed-step classical RK4 of the closed loop, one cell at a time, every event (cell
    boundary, controller guard) located by bisecting the step from its start (60 halvings).
    Returns (switch times, contacts [(t, kind, v)], final state (x1, x2, q))."""

    def force(y, cell):
        return ke * y[0] * (1.0 + d * y[1]) if cell == CONTACT else 0.0

    def rhs(y, q, cell):
        law = controller.law(q)
        f = force(y, cell)
        return np.array([y[1], (law.kx1 * y[0] + law.kx2 * y[1] + law.kfc * f + law.u0 - f) / m])

    def rk4(y, q, cell, tau):
        k1 = rhs(y, q, cell)
        k2 = rhs(y + 0.5 * tau * k1, q, cell)
        k3 = rhs(y + 0.5 * tau * k2, q, cell)
        k4 = rhs(y + tau * k3, q, cell)
        return y + tau / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    def events(y, q, cell):
        """(value, kind, target): an event when value goes from < 0 to >= 0."""
        if cell == FREE:
            out = [(y[0], "cell", CONTACT)]
        else:
            out = [(-y[0], "cell", FREE)]
            if d > 0:
                s = 1.0 + d * y[1]
                out.append((-s, "cell", RELEASED) if cell == CONTACT else (s, "cell", CONTACT))
        f = force(y, cell)
        for g in controller.guards(q):
            w1, w2, w3, w0 = g.coefficients
            out.append((w1 * y[0] + w2 * y[1] + w3 * f + w0, "jump", g.target))
        return out

    y = np.array([x1, x2], dtype=float)
    cell = FREE if x1 < 0 else (RELEASED if 1 + d * x2 < 0 else CONTACT)
    t, switches, contacts = 0.0, [], []
    for _ in range(4):  # the jumps the start enables (a guard already >= 0)
        g = next((g for g in controller.guards(q) if (ev := next(
            e for e in events(y, q, cell) if e[1] == "jump" and e[2] == g.target))[0] > 0
            or (ev[0] == 0 and not g.strict)), None)
        if g is None:
            break
        switches.append(0.0)
        q = g.target
    while t < duration - 1e-15:
        hh = min(h, duration - t)
        e0 = events(y, q, cell)
        yn = rk4(y, q, cell, hh)
        e1 = events(yn, q, cell)
        crossed = [i for i in range(len(e0)) if e0[i][0] < 0.0 <= e1[i][0]]
        if not crossed:
            y, t = yn, t + hh
            continue
        lo, hi = 0.0, hh
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            em = events(rk4(y, q, cell, mid), q, cell)
            if any(em[i][0] >= 0.0 for i in crossed):
                hi = mid
            else:
                lo = mid
        y, t = rk4(y, q, cell, hi), t + hi
        eh = events(y, q, cell)
        hit = [i for i in crossed if eh[i][0] >= 0.0]
        for i in sorted(hit, key=lambda i: eh[i][1] != "cell"):  # the cell change first
            _, kind, target = eh[i]
            if kind == "cell":
                if target == FREE or cell == FREE:
                    y[0] = 0.0
                    contacts.append((t, "impact" if cell == FREE else "release", y[1]))
                else:
                    y[1] = -1.0 / d
                cell = target
            else:
                switches.append(t)
                q = target
                break
    return switches, contacts, (float(y[0]), float(y[1]), q)


def hold(u: float) -> AffineController:
    """One mode, a constant input ``u`` [N], no guards."""
    return AffineController(("hold",), (Affine(0.0, 0.0, 0.0, u),), ((),), name="hold")


def final_state(sol):
    last = sol.data[-1]
    return last[2], last[3], int(last[6])


# ------------------------------------------------------------------------------ the scenario


def test_default_model_is_kelvin_voigt_and_its_run_is_unchanged_bit_for_bit() -> None:
    sc = nominal()
    assert sc.environment.model == "kelvin_voigt" and sc.environment.dissipation is None
    assert "model" not in to_dict(sc)["environment"]  # the resolved document as before
    raw = copy.deepcopy(sc.raw)
    raw["environment"]["model"] = "kelvin_voigt"
    explicit = from_dict(raw)
    a, b = run(sc.replace(run={"duration": 2.0})), run(explicit.replace(run={"duration": 2.0}))
    assert np.array_equal(a.data, b.data)
    assert a.metrics.switch_times == pytest.approx((0.7303148076816963,), abs=0)


@pytest.mark.parametrize("env, ctrl, field, words", [
    ({"ke": 10.0, "be": 0.3, "dissipation": 0.1}, {}, "environment.dissipation",
     "only with model = 'hunt_crossley'"),
    ({"ke": 10.0, "model": "hunt_crossley"}, {"design_be": 0.3}, "environment.dissipation",
     "required"),
    ({"ke": 10.0, "model": "hunt_crossley", "dissipation": -0.5}, {"design_be": 0.3},
     "environment.dissipation", "must be >= 0"),
    ({"ke": 10.0, "model": "hunt_crossley", "dissipation": 0.1, "be": 0.3}, {"design_be": 0.3},
     "environment.be", "not a parameter of a Hunt-Crossley surface"),
    ({"ke": 10.0, "model": "hunt_crossley", "dissipation": 0.1}, {}, "controller.design_be",
     "required with design = 'auto'"),
    ({"ke": 10.0, "model": "hunt_crossley", "dissipation": 0.1, "step": {"t": 1.0, "ke": 20}},
     {"design_be": 0.3}, "environment.step", "only with model = 'kelvin_voigt'"),
    ({"ke": 10.0, "model": "hydroelastic"}, {}, "environment.model", "the Drake arm"),
    ({"ke": 10.0, "model": "hertz"}, {}, "environment.model", "must be one of"),
])
def test_bad_contact_model_keys_are_refused_in_one_line(env, ctrl, field, words) -> None:
    raw = copy.deepcopy(nominal().raw)
    raw["environment"] = env
    raw["controller"].update(ctrl)
    with pytest.raises(ScenarioError) as e:
        from_dict(raw)
    assert e.value.field == field and words in str(e.value) and "\n" not in str(e.value)


def test_hunt_crossley_scenario_keeps_the_kv_design_and_reloads() -> None:
    sc, kv = hc_scenario(0.2), nominal()
    assert sc.surface == HuntCrossley(10.0, 0.2) and sc.plant.contact == "unilateral"
    for k in ("kf", "x1d", "gamma1", "gamma2"):  # the design made for Kelvin-Voigt (10, 0.3)
        assert getattr(sc.controller, k) == getattr(kv.controller, k)
    doc = to_dict(sc)
    assert doc["environment"] == {"ke": 10.0, "mu": 0.0, "model": "hunt_crossley",
                                  "dissipation": 0.2}
    assert from_dict(doc).surface == sc.surface  # the resolved document loads again
    # the file said contact = "bilateral": one note says it runs unilateral
    assert any(n.startswith("plant.contact: 'bilateral' runs as 'unilateral'") for n in sc.notes)


def test_the_mujoco_arm_refuses_hunt_crossley_and_hydroelastic_naming_the_key() -> None:
    with pytest.raises(ScenarioError) as e:
        run(hc_scenario(0.1), plant="arm")
    assert e.value.field == "environment.model"
    assert "MuJoCo has no Hunt-Crossley contact" in str(e.value)
    raw = copy.deepcopy(load("arm_nominal").raw)
    raw["environment"] = {"ke": 10.0, "model": "hydroelastic", "hydroelastic_modulus": 3.21,
                          "slab_thickness": 10.0}
    raw["controller"]["design_be"] = 0.3
    arm = from_dict(raw)  # an arm scenario may name it (the Drake arm runs it) ...
    with pytest.raises(ScenarioError, match="MuJoCo has no hydroelastic contact.*Drake arm"):
        run(arm)  # ... the MuJoCo arm does not
    with pytest.raises(ScenarioError, match="'hydroelastic' does not run on the reduced model"):
        run(arm, plant="reduced")


# ------------------------------------------------------------------------------ the integrator


@pytest.mark.parametrize("d", [0.06, 0.5, 2.0])
def test_hybrid_run_matches_an_rk4_reference_with_event_bisection(d: float) -> None:
    sc = hc_scenario(d, run={"duration": 2.0})
    ctrl = sc.build_controller()
    sol = simulate_hc(ctrl, sc.surface, 1.0, -1.0, 0.0, 0, 2.0, 1e-3)
    sw, contacts, (x1, x2, q) = rk4_reference(ctrl, 10.0, d, 1.0, -1.0, 0.0, 0, 2.0)
    got = [jp.t for jp in sol.jumps]
    assert len(got) == len(sw) >= 1
    assert np.max(np.abs(np.subtract(got, sw))) < 1e-6
    assert [(c.kind) for c in sol.contacts] == [c[1] for c in contacts]
    assert np.max(np.abs([c.t - r[0] for c, r in zip(sol.contacts, contacts, strict=True)])) < 1e-6
    fx1, fx2, fq = final_state(sol)
    assert fq == q and abs(fx1 - x1) < 1e-7 and abs(fx2 - x2) < 1e-6


@pytest.mark.parametrize("law, x10, kinds", [("hybrid", 0.5, ["release", "impact"]),
                                            ("discontinuous", 0.05, ["release", "impact"]),
                                            ("discontinuous", 0.5, [])])
def test_released_cell_and_bounces_match_the_rk4_reference(law: str, x10: float,
                                                           kinds: list[str]) -> None:
    """Start in the surface moving out fast (1 + d*x2 < 0: the law would pull, fc = 0):
    released (the hybrid law jumps to position mode at t = 0: fc = 0 <= gamma1), free
    flight, impact again; the discontinuous law's guards x1 >= 0, x1 < 0 sit on the contact
    boundary. From 0.5 mm the discontinuous law's force mode (u = kf*fd) turns the tool
    around inside the surface: RELEASED -> CONTACT without a contact event."""
    sc = hc_scenario(1.0, controller={"law": law}, initial={"x1": x10, "x2": -8.0, "q": 1})
    ctrl = sc.build_controller()
    sol = simulate_hc(ctrl, sc.surface, 1.0, x10, -8.0, 1, 3.0, 1e-3)
    sw, contacts, (x1, x2, q) = rk4_reference(ctrl, 10.0, 1.0, 1.0, x10, -8.0, 1, 3.0)
    got = [c.kind for c in sol.contacts]
    assert got == [c[1] for c in contacts] == kinds
    assert sol.data[0, 4] == 0.0 and sol.data[-1, 4] > 4.0  # released at the start, fc > 0
    if kinds:
        assert np.max(np.abs([c.t - r[0] for c, r in zip(sol.contacts, contacts, strict=True)])) < 1e-6
        assert len(sol.jumps) == len(sw) >= 2
        assert np.max(np.abs(np.subtract([jp.t for jp in sol.jumps], sw))) < 1e-6
    else:
        assert sol.jumps == [] and sw == []
    fx1, fx2, fq = final_state(sol)
    assert fq == q and abs(fx1 - x1) < 1e-7 and abs(fx2 - x2) < 1e-6


def test_plant_under_a_held_input_matches_the_rk4_reference() -> None:
    """The sampled loop's plant: a held u = 3 N from 0.2 mm above, released from deep in
    (x2 < -1/d) through the RELEASED cell."""
    hc = HuntCrossley(10.0, 0.8)
    for x1, x2, u in ((-0.2, 1.0, 3.0), (0.4, -4.0, 1.0)):
        plant = HuntCrossleyPlant(hc, 1.0, x1, x2)
        for _ in range(200):
            plant.step(u, 5e-3)
        _, contacts, (rx1, rx2, _) = rk4_reference(hold(u), 10.0, 0.8, 1.0, x1, x2, 0, 1.0)
        ev = plant.drain_events()
        assert [e.kind for e in ev] == [c[1] for c in contacts] and ev
        assert np.max(np.abs([e.t - c[0] for e, c in zip(ev, contacts, strict=True)])) < 1e-6
        assert abs(plant.x1 - rx1) < 1e-7 and abs(plant.x2 - rx2) < 1e-6


@pytest.mark.parametrize("law", ["hybrid", "discontinuous"])
def test_zero_dissipation_is_kelvin_voigt_with_zero_damping(law: str) -> None:
    """d = 0: fc = max(0, ke*x1), the unilateral Kelvin-Voigt law with be = 0, simulated in
    closed form by the exact KV simulator."""
    sc = hc_scenario(0.0, controller={"law": law})
    ctrl = sc.build_controller()
    a = simulate_hc(ctrl, HuntCrossley(10.0, 0.0), 1.0, -1.0, 0.0, 0, 3.0, 1e-3)
    b = simulate_exact(ctrl, KelvinVoigt(10.0, 0.0, "unilateral"), 1.0, -1.0, 0.0, 0, 3.0, 1e-3)
    assert len(a.jumps) == len(b.jumps) >= 1
    assert np.max(np.abs([p.t - r.t for p, r in zip(a.jumps, b.jumps, strict=True)])) < 1e-9
    assert [c.kind for c in a.contacts] == [c.kind for c in b.contacts]
    ta, tb = a.data[:, 0], b.data[:, 0]
    grid = np.arange(1, 3000) * 1e-3
    for col in (2, 3, 4):  # x1, x2, fc on the output grid
        ya = np.interp(grid, ta, a.data[:, col])
        yb = np.interp(grid, tb, b.data[:, col])
        assert np.max(np.abs(ya - yb)) < 1e-8


def test_sampled_zero_dissipation_matches_the_kv_reduced_plant() -> None:
    """The sampled loop (noise.sample_time = 1 ms): HuntCrossleyPlant at d = 0 against the
    exact KV ReducedPlant with be = 0 (unilateral): the same samples within 1e-9."""
    sc = hc_scenario(0.0, noise={"sample_time": 1e-3}, run={"duration": 2.0})
    hc = run(sc)
    assert isinstance(make_plant(sc)[0], HuntCrossleyPlant)
    kv = run_sampled(ReducedPlant(KelvinVoigt(10.0, 0.0, "unilateral"), 1.0, -1.0, 0.0),
                     sc.build_controller(), Sensor(sc.noise, sc.sensor, 1e-3), 0, 2.0, 1e-3)
    assert hc.data.shape == kv.data.shape and len(hc.jumps) >= 1
    assert [j.t for j in hc.jumps] == [j.t for j in kv.jumps]
    assert np.max(np.abs(hc.data[:, 2:5] - kv.data[:, 2:5])) < 1e-9


@pytest.mark.parametrize("d, vi", [(0.5, 3.0), (2.0, 3.0), (0.01, 1.0)])
def test_free_impact_obeys_the_closed_form_first_integral(d: float, vi: float) -> None:
    """u = 0, m = 1, ke = 10: impact at vi, exit velocity from the first integral
    (Marhefka & Orin 1999), the integral constant on every contact row, and for small d*vi
    the restitution of Hunt & Crossley 1975, e = 1 - (2/3) d vi + O((d vi)^2)."""
    from scipy.optimize import brentq

    ke, m = 10.0, 1.0

    def g(v: float) -> float:
        return d * v - math.log1p(d * v)

    vo = brentq(lambda v: g(v) - g(vi), -1.0 / d * (1 - 1e-15), -1e-12, xtol=1e-15)
    sol = simulate_hc(hold(0.0), HuntCrossley(ke, d), m, -0.1, vi, 0, 0.1 / vi + 5.0, 1e-3)
    imp, rel = sol.contacts[0], sol.contacts[1]
    assert imp.kind == "impact" and imp.x2 == pytest.approx(vi, rel=1e-12)
    assert rel.kind == "release" and rel.x2 == pytest.approx(vo, rel=1e-9)
    assert HuntCrossley(ke, d).restitution(vi) == pytest.approx(-vo / vi, rel=1e-12)
    rows = sol.data[(sol.data[:, 0] > imp.t) & (sol.data[:, 0] < rel.t)]
    energy = m / d**2 * (d * rows[:, 3] - np.log1p(d * rows[:, 3])) + 0.5 * ke * rows[:, 2]**2
    assert np.max(np.abs(energy - m / d**2 * g(vi))) < 1e-9 * m / d**2 * g(vi)
    x_max = math.sqrt(2 * m * g(vi) / (ke * d * d))  # the integral at v = 0
    assert np.max(rows[:, 2]) == pytest.approx(x_max, rel=1e-5)  # (the 1 ms grid)
    if d * vi < 0.05:
        e = -vo / vi
        assert abs(e - (1 - 2 / 3 * d * vi)) < (d * vi) ** 2


def test_hyforce_run_on_a_hunt_crossley_scenario_writes_the_usual_results(tmp_path) -> None:
    doc = tmp_path / "hc.toml"
    doc.write_text("\n".join([
        "[environment]", 'model = "hunt_crossley"', "ke = 10.0", "dissipation = 0.06",
        "[controller]", 'law = "hybrid"', 'design = "auto"', "design_be = 0.3", "fd = 5.0",
        "gamma1 = 0.61", "[run]", "duration = 3.0"]) + "\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hyforce_mj.cli", "run", str(doc), "--out",
                        str(out)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    # be: the surface's damping at x1F = fd/ke, dissipation*fd = 0.3 N*s/mm
    assert s["environment"] == {"ke": 10.0, "be": pytest.approx(0.3), "model": "hunt_crossley",
                                "dissipation": 0.06}
    assert s["switches"] == 1 and s["bounces"] == 0
    assert s["final_force"] == pytest.approx(5.0, abs=1e-4)
    assert {"trajectory.csv", "jumps.csv", "timeseries.png", "phase.png"} <= {
        p.name for p in out.iterdir()}


def test_no_kelvin_voigt_certificate_and_the_sampling_check_on_hunt_crossley() -> None:
    """Lemma 5.1's certificate is for Kelvin-Voigt surfaces: none on Hunt-Crossley (basin
    judges those runs by the band, full length); the sampling check uses the surface's
    damping at the deepest penetration of the loop, ke*d*max(fd/ke, x1d)."""
    from hyforce_mj.scenario import loop_rate
    from hyforce_mj.studies.lawset import certificate_of

    assert certificate_of(nominal()) is not None and certificate_of(hc_scenario(0.06)) is None
    sc = hc_scenario(5.0)
    c = sc.controller
    be = 10.0 * 5.0 * max(5.0 / 10.0, float(c.x1d))
    assert loop_rate(c, sc.environment, 1.0) == pytest.approx(max(
        c.kf * be, math.sqrt(c.kf * 10.0), math.sqrt(c.kp + 10.0), c.kd + be))
    with pytest.raises(ScenarioError) as e:
        sc.replace(noise={"sample_time": 1e-3})
    assert e.value.field == "noise.sample_time" and "too coarse" in str(e.value)


def test_hydroelastic_keys_checked_by_name() -> None:
    raw = copy.deepcopy(load("arm_nominal").raw)
    raw["controller"]["design_be"] = 0.3
    raw["environment"] = {"ke": 10.0, "model": "hydroelastic", "slab_thickness": 10.0}
    with pytest.raises(ScenarioError, match=r"^environment\.hydroelastic_modulus: required"):
        from_dict(raw)
    raw["environment"] = {"ke": 10.0, "be": 0.3, "slab_thickness": 10.0}
    with pytest.raises(ScenarioError, match=r"^environment\.slab_thickness: only with model = "
                                            r"'hydroelastic'"):
        from_dict(raw)
    raw["environment"] = {"ke": 10.0, "be": 0.3, "model": "hydroelastic",
                          "hydroelastic_modulus": 3.21, "slab_thickness": 10.0}
    with pytest.raises(ScenarioError, match=r"^environment\.be: not a parameter of a "
                                            r"hydroelastic surface"):
        from_dict(raw)
    raw["environment"] = {"ke": 10.0, "model": "hydroelastic", "hydroelastic_modulus": -1.0,
                          "slab_thickness": 10.0}
    with pytest.raises(ScenarioError, match=r"^environment\.hydroelastic_modulus: must be > 0"):
        from_dict(raw)
