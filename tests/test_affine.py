"""Affine hybrid controllers as data (issue 13, item 1).

* the paper's Hc written in TOML (scenarios/affine_hybrid.toml) runs as the built-in law:
  switch times, impact velocity, final state equal to 1e-12 on the exact reduced model (and
  the same trace, sampled and on the arm);
* every built-in law as an ``AffineController`` (``from_switched``) gives the same trajectory
  bit for bit (one guard code path);
* a three-mode controller of our own (mixed x1/x2 and fc/x2 guards, a strict one) against an
  independent reference: scipy ``solve_ivp`` (DOP853, rtol 1e-12) with terminal events on
  the raw coefficients, switch times within 1e-8;
* validation: one line naming the field, exit 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hyforce_mj as hy
from hyforce_mj.core.affine import AffineController, from_switched
from hyforce_mj.reduced.events import simulate_exact

ROOT = Path(__file__).resolve().parents[1]

THREE_MODE = """
[plant]
mass = 1.0
contact = "bilateral"
[environment]
ke = 10.0
be = 0.3
[controller]
law = "affine"
fd = 3.0
[[controller.mode]]      # PD towards x1d = 2 mm: u = -4*(x1 - 2) - 3*x2
name = "approach"
u = { x1 = -4.0, x2 = -3.0, const = 8.0 }
[[controller.mode]]      # slow press at 0.5 mm/s, force fed forward
name = "press"
u = { fc = 1.0, x2 = -20.0, const = 10.0 }
[[controller.mode]]      # force law kf = 2, fd = 3: u = fc + 2*(3 - fc)
name = "force"
u = { fc = -1.0, const = 6.0 }
[[controller.guard]]     # predicted position: x1 + 0.1*x2 + 0.05 >= 0
from = "approach"
to = "press"
when = { x1 = 1.0, x2 = 0.1, const = 0.05 }
[[controller.guard]]     # fc + 0.05*x2 >= 2
from = "press"
to = "force"
when = { fc = 1.0, x2 = 0.05, const = -2.0 }
[[controller.guard]]     # fc < 0.2 (strict)
from = "force"
to = "approach"
when = { fc = -1.0, const = 0.2 }
strict = true
[initial]
x1 = -2.0
x2 = 0.0
q = "approach"
[run]
duration = 6.0
output_dt = 0.001
"""


def _three_mode(tmp_path: Path, text: str = THREE_MODE) -> hy.Scenario:
    p = tmp_path / "three.toml"
    p.write_text(text)
    return hy.load(p)


def test_hybrid_as_data_equals_the_built_in_law() -> None:
    data = hy.run(ROOT / "scenarios" / "affine_hybrid.toml")
    built = hy.run(ROOT / "scenarios" / "paper_nominal.toml")
    a, b = data.summary, built.summary
    assert a.law == "affine" and b.law == "hybrid"
    assert a.switches == b.switches == 1 and len(a.switch_times) == 1
    assert a.switch_times[0] == pytest.approx(b.switch_times[0], abs=1e-12)
    assert a.impact_velocity == pytest.approx(b.impact_velocity, abs=1e-12)
    for k in ("final_position", "final_velocity", "final_force", "impact_time"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), abs=1e-12), k
    # and the whole trajectory: bit for bit (same guard path, same coefficients)
    np.testing.assert_array_equal(data.data, built.data)
    assert b.impact_velocity == pytest.approx(2.5476816, abs=1e-6)  # README: 2.548 mm/s
    # the phase portrait's switching lines: the force-only guards' levels, gamma1 and gamma2
    assert (a.design["gamma1"], a.design["gamma2"]) == (b.design["gamma1"], b.design["gamma2"])


@pytest.mark.slow
def test_hybrid_as_data_sampled_and_on_the_arm_same_trace() -> None:
    for plant, extra in (("reduced", {"noise": {"sample_time": 1e-3}}), ("arm", {})):
        d = hy.load(ROOT / "scenarios" / "affine_hybrid.toml").with_values(
            run={"duration": 1.2}, **extra)
        b = hy.load(ROOT / "scenarios" / "paper_nominal.toml").with_values(
            run={"duration": 1.2}, **extra)
        rd, rb = hy.run(d, plant=plant), hy.run(b, plant=plant)
        assert rd.summary.switches == rb.summary.switches == 1
        np.testing.assert_array_equal(rd.data, rb.data)  # the same trace
        assert rd.summary.switch_times[0] == pytest.approx(0.731, abs=1.5e-3)


@pytest.mark.parametrize("law", ["hybrid", "discontinuous", "threshold"])
def test_built_in_laws_are_affine_instances(law: str) -> None:
    """Each built-in law as data: the same trajectory bit for bit, on the bouncing case
    (5 switches, 2 bounces for the discontinuous law) and the nominal one."""
    for name in ("discontinuous_bounce", "paper_nominal"):
        sc = hy.load(ROOT / "scenarios" / f"{name}.toml").with_values(
            controller={"law": law}, run={"duration": 4.0})
        c = sc.build_controller()
        a = from_switched(c)
        assert isinstance(a, AffineController) and a.modes == ("position", "force")
        for q in (0, 1):  # each guard is its threshold spec's coefficients
            for g, spec in zip(c.guards(q), c.guard_specs(q), strict=True):
                assert g.coefficients == spec.coefficients and g.target == spec.target
                assert (g.signal, g.sense, g.strict) == (spec.signal, spec.sense, spec.strict)
                assert g.level == pytest.approx(spec.threshold, abs=0.0)
        args = (sc.env, sc.plant.mass, sc.initial.x1, sc.initial.x2, 0, 4.0, 1e-3)
        s1, s2 = simulate_exact(c, *args), simulate_exact(a, *args)
        np.testing.assert_array_equal(s1.data, s2.data)
        assert s1.jumps == s2.jumps and s1.contacts == s2.contacts


def _reference(sc: hy.Scenario) -> tuple[list[float], list[tuple[float, float]], np.ndarray]:
    """An independent solution: solve_ivp between events, on the file's raw numbers.

    Returns (switch times, impacts (t, x2), final (x1, x2)). fc = ke*x1 + be*x2 for x1 >= 0
    (bilateral), 0 otherwise; each segment integrates one (mode, contact) piece and stops at
    the first of x1 = 0 or a guard of the mode reaching >= 0 (> 0 strict)."""
    ke, be, m = sc.environment.ke, sc.environment.be, sc.plant.mass
    ctrl = sc.raw["controller"]
    names = [md["name"] for md in ctrl["mode"]]
    U = [tuple(md["u"].get(k, 0.0) for k in ("x1", "x2", "fc", "const")) for md in ctrl["mode"]]
    G = [(names.index(g["from"]), names.index(g["to"]),
          tuple(g["when"].get(k, 0.0) for k in ("x1", "x2", "fc", "const")),
          bool(g.get("strict", False))) for g in ctrl["guard"]]
    t, x, q = 0.0, np.array([sc.initial.x1, sc.initial.x2]), names.index(sc.raw["initial"]["q"])
    T = sc.run.duration
    switches: list[float] = []
    impacts: list[tuple[float, float]] = []

    def fc(y: np.ndarray, contact: bool) -> float:
        return ke * y[0] + be * y[1] if contact else 0.0

    def gval(w: tuple, y: np.ndarray, contact: bool) -> float:
        return w[0] * y[0] + w[1] * y[1] + w[2] * fc(y, contact) + w[3]

    while t < T:
        contact = x[0] >= 0.0
        mine = [(to, w, st) for fr, to, w, st in G if fr == q]
        fired = next((to for to, w, st in mine
                      if (gval(w, x, contact) > 0 if st else gval(w, x, contact) >= 0)), None)
        if fired is not None:
            switches.append(t)
            q = fired
            continue
        a, b, c, d = U[q]

        def rhs(_t: float, y: np.ndarray, a=a, b=b, c=c, d=d, contact=contact) -> list[float]:
            f = fc(y, contact)
            return [y[1], (a * y[0] + b * y[1] + c * f + d - f) / m]

        events = []
        surf = (lambda _t, y: y[0])  # noqa: E731
        surf.terminal, surf.direction = True, (-1 if contact else 1)  # type: ignore[attr-defined]
        events.append(surf)
        for _to, w, _st in mine:
            ev = (lambda _t, y, w=w, contact=contact: gval(w, y, contact))  # noqa: E731
            ev.terminal, ev.direction = True, 1  # type: ignore[attr-defined]
            events.append(ev)
        sol = solve_ivp(rhs, (t, T), x, method="DOP853", rtol=1e-12, atol=1e-12,
                        events=events)
        if sol.status == 1:
            hit = min((te[0], i) for i, te in enumerate(sol.t_events) if len(te))
            i = hit[1]
            t, x = hit[0], sol.y_events[i][0].copy()
            if i == 0:
                x[0] = 0.0
                if not contact:
                    impacts.append((t, x[1]))
                    x[0] = 0.0  # into the contact cell (x1 >= 0)
                else:
                    x[0] = -1e-300  # out of it
            else:
                to = mine[i - 1][0]
                switches.append(t)
                q = to
        else:
            t, x = T, sol.y[:, -1]
    return switches, impacts, x


def test_three_mode_controller_against_solve_ivp(tmp_path: Path) -> None:
    sc = _three_mode(tmp_path)
    res = hy.run(sc)
    s = res.summary
    ref_sw, ref_imp, ref_x = _reference(sc)
    assert len(ref_sw) == 2 and s.switches == 2  # approach -> press -> force, no return
    assert [(j.q_from, j.q_to) for j in res.jumps] == [(0, 1), (1, 2)]
    assert res.jumps[0].signal == "affine" and res.jumps[1].signal == "affine"
    for got, want in zip(s.switch_times, ref_sw, strict=True):
        assert abs(got - want) < 1e-8
    assert res.jumps[0].t < s.impact_time  # the predictive guard fires before contact
    assert s.contacts == len(ref_imp) == 1
    assert abs(s.impact_time - ref_imp[0][0]) < 1e-8
    assert abs(s.impact_velocity - ref_imp[0][1]) < 1e-8
    assert abs(s.final_position - ref_x[0]) < 1e-8 and abs(s.final_velocity - ref_x[1]) < 1e-8
    # towards the force law's equilibrium (kf = 2, fd = 3; decay kf*be/2 = 0.3 1/s)
    assert abs(s.final_force - 3.0) < 0.5


def test_three_mode_strict_guard_returns_and_matches(tmp_path: Path) -> None:
    """The same controller pulled off the surface: force -> approach by the strict guard
    (fc < 0.2) when the force law's set-point is negative; each jump against solve_ivp."""
    text = THREE_MODE.replace('u = { fc = -1.0, const = 6.0 }', 'u = { fc = -1.0, const = -2.0 }')
    text = text.replace("duration = 6.0", "duration = 3.0")
    sc = _three_mode(tmp_path, text)
    res = hy.run(sc)
    ref_sw, _, ref_x = _reference(sc)
    assert res.summary.switches == len(ref_sw) >= 3
    assert (res.jumps[2].q_from, res.jumps[2].q_to) == (2, 0)
    np.testing.assert_allclose(res.summary.switch_times, ref_sw, rtol=0, atol=1e-8)
    assert abs(res.summary.final_position - ref_x[0]) < 1e-7


@pytest.mark.slow
def test_jumps_csv_names_the_modes(tmp_path: Path) -> None:
    sc = _three_mode(tmp_path)
    res = hy.run(sc)
    hy.write_run(res, tmp_path / "out")
    lines = (tmp_path / "out" / "jumps.csv").read_text().splitlines()
    assert lines[0] == "t,j,q_from,q_to,signal,value,from_mode,to_mode"
    assert [ln.split(",")[-2:] for ln in lines[1:]] == [["approach", "press"], ["press", "force"]]
    built = hy.run(ROOT / "scenarios" / "paper_nominal.toml")
    hy.write_run(built, tmp_path / "nom")
    row = (tmp_path / "nom" / "jumps.csv").read_text().splitlines()[1].split(",")
    assert row[2:5] == ["0", "1", "fc"] and row[-2:] == ["position", "force"]
    assert float(row[5]) == pytest.approx(1.9803308823529424, abs=1e-12)  # fc at gamma2


def test_resolved_document_reloads(tmp_path: Path) -> None:
    from hyforce_mj.scenario import from_dict, to_dict

    sc = _three_mode(tmp_path)
    doc = to_dict(sc)
    assert doc["controller"]["law"] == "affine" and len(doc["controller"]["mode"]) == 3
    again = from_dict(doc)
    assert again.affine == sc.affine and again.initial.q == 0
    np.testing.assert_array_equal(hy.run(again).data, hy.run(sc).data)


def test_initial_mode_by_name_or_index(tmp_path: Path) -> None:
    sc = _three_mode(tmp_path)
    assert sc.initial.q == 0
    assert sc.with_values(initial={"q": "force"}).initial.q == 2
    assert sc.with_values(initial={"q": 1}).initial.q == 1


@pytest.mark.parametrize(("edit", "field"), [
    (('to = "press"', 'to = "pres"'), "controller.guard[0].to"),
    (('from = "force"', 'from = "nowhere"'), "controller.guard[2].from"),
    (('to = "approach"', 'to = "force"'), "controller.guard[2].to"),  # self-loop: Zeno
    (("x1 = -4.0, x2 = -3.0", "x1 = -4.0, x2 = nan"), "controller.mode[0].u.x2"),
    (("x1 = 1.0, x2 = 0.1", "x1 = inf, x2 = 0.1"), "controller.guard[0].when.x1"),
    (("x1 = -4.0,", "x9 = -4.0,"), "controller.mode[0].u.x9"),
    (('q = "approach"', 'q = "landing"'), "initial.q"),
    (('q = "approach"', "q = 3"), "initial.q"),
    (('name = "press"', 'name = "approach"'), "controller.mode[1].name"),
    (('fd = 3.0', 'fd = 3.0\nkf = 2.0'), "controller.kf"),
    (('fd = 3.0', 'fd = 3.0\ndesign = "auto"'), "controller.design"),
    (('fd = 3.0', ''), "controller.fd"),
])
def test_validation_names_the_field(tmp_path: Path, edit: tuple[str, str], field: str) -> None:
    assert edit[0] in THREE_MODE
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, THREE_MODE.replace(edit[0], edit[1], 1))
    assert e.value.field == field, str(e.value)


def test_missing_tables_and_tables_without_affine(tmp_path: Path) -> None:
    head = THREE_MODE.split("[[controller.mode]]")[0]
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, head + "[initial]\nx1 = -1.0\n")
    assert e.value.field == "controller.mode"
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, THREE_MODE.replace('law = "affine"', 'law = "hybrid"\ndesign = "auto"')
                    .replace('q = "approach"', "q = 0"))
    assert e.value.field in ("controller.mode", "controller.guard")
    # an always-true self-loop is named as such
    bad = THREE_MODE.replace('to = "press"\nwhen = { x1 = 1.0, x2 = 0.1, const = 0.05 }',
                             'to = "approach"\nwhen = { const = 1.0 }')
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, bad)
    assert e.value.field == "controller.guard[0].to" and "always true" in e.value.message


def test_cli_refuses_a_bad_affine_file_with_exit_2(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from hyforce_mj.cli import main

    p = tmp_path / "bad.toml"
    p.write_text(THREE_MODE.replace('to = "press"', 'to = "pres"', 1))
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.guard[0].to" in err[0] and "'pres'" in err[0]


def test_loop_rate_matches_the_built_in_bound() -> None:
    """The affine sampling check uses the same rate as scenario.loop_rate for Hc."""
    from hyforce_mj.scenario import loop_rate

    sc = hy.load(ROOT / "scenarios" / "paper_nominal.toml")
    a = from_switched(sc.build_controller())
    env = sc.environment
    assert a.loop_rate(env.ke, env.be, 1.0) == pytest.approx(
        loop_rate(sc.controller, env, 1.0), rel=1e-12)
    assert math.isfinite(a.loop_rate(env.ke, env.be, 1.0))


def test_an_unknown_coefficient_gets_a_did_you_mean(tmp_path: Path) -> None:
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, THREE_MODE.replace("u = { fc = -1.0,", "u = { f = -1.0,", 1))
    assert (e.value.field, e.value.message) == ("controller.mode[2].u.f",
                                                "unknown coefficient; did you mean 'fc'?")
    with pytest.raises(hy.ScenarioError) as e:  # nothing close: the valid ones
        _three_mode(tmp_path, THREE_MODE.replace("when = { fc = -1.0,", "when = { zz = -1.0,", 1))
    assert (e.value.field, e.value.message) == ("controller.guard[2].when.zz",
                                                "unknown coefficient; valid: x1, x2, fc, const")


@pytest.mark.parametrize(("when", "strict"), [("{ const = -1.0 }", "false"),
                                              ("{ const = 0.0 }", "true"),
                                              ("{ fc = 0.0, const = -0.5 }", "false")])
def test_a_constant_never_true_guard_is_refused(tmp_path: Path, when: str, strict: str) -> None:
    """-1 >= 0, 0 > 0: a guard that can never fire is refused naming its condition (as a
    self-loop that always holds is)."""
    bad = THREE_MODE.replace("when = { fc = -1.0, const = 0.2 }\nstrict = true",
                             f"when = {when}\nstrict = {strict}")
    assert bad != THREE_MODE
    with pytest.raises(hy.ScenarioError) as e:
        _three_mode(tmp_path, bad)
    assert e.value.field == "controller.guard[2].when"
    assert "never true" in e.value.message and "can never fire" in e.value.message
    # a constant condition that always holds, to another mode, is still a valid guard
    ok = THREE_MODE.replace("when = { fc = -1.0, const = 0.2 }\nstrict = true",
                            "when = { const = 0.0 }\nstrict = false")
    assert _three_mode(tmp_path, ok).affine is not None


RETRACT = """
[[controller.mode]]      # no guard leads here
name = "retract"
u = { x1 = -4.0, x2 = -3.0, const = -8.0 }
[[controller.guard]]
from = "retract"
to = "approach"
when = { x1 = -1.0, const = -1.0 }
"""


def test_summary_lists_the_modes_never_entered_and_the_guards_never_fired(
        tmp_path: Path) -> None:
    """The three-mode law enters approach, press, force (2 jumps: approach -> press -> force)
    and stays in force mode (its fc oscillates towards 3 N, u = -fc + 6 = fc, above its way
    back at 0.2 N); a fourth mode no guard leads to is never entered, its guard never fires."""
    head, tail = THREE_MODE.split("[initial]")
    sc = _three_mode(tmp_path, head + RETRACT + "[initial]" + tail)
    res = hy.run(sc)
    s = res.summary
    assert [(j.q_from, j.q_to) for j in res.jumps] == [(0, 1), (1, 2)]
    after = res.t > res.jumps[1].t
    assert res.fc[after].min() > 0.2  # force -> approach (fc < 0.2) never held
    assert s.modes_never_entered == ("retract",)
    assert s.guards_never_fired == ("force -> approach", "retract -> approach")
    d = s.to_dict()
    assert d["modes_never_entered"] == ["retract"] and hy.Summary.from_dict(d) == s
    # started in retract: it is entered, and its guard fires at x1 <= -1 mm (x1(0) = -2 mm)
    s2 = hy.run(sc.with_values(initial={"q": "retract"})).summary
    assert s2.modes_never_entered == () and "retract -> approach" not in s2.guards_never_fired


def test_which_of_two_guards_to_one_mode_fired() -> None:
    """Hc as data with a second position -> force guard first in file order, fc >= 50 N (the
    run never gets there): the jump at fc = gamma2 is the second guard's; both are named
    with their index among the mode's guards."""
    text = (ROOT / "scenarios" / "affine_hybrid.toml").read_text()
    first = '[[controller.guard]]          # fc >= gamma2'
    extra = ('[[controller.guard]]\nfrom = "position"\nto = "force"\n'
             'when = { fc = 1.0, const = -50.0 }\n\n')
    sc = hy.scenario.from_dict(__import__("tomllib").loads(text.replace(first, extra + first)))
    s = hy.run(sc.with_values(run={"duration": 3.0})).summary
    assert s.switches == 1
    assert s.guards_never_fired == ("position -> force [0]", "force -> position")
    assert s.modes_never_entered == ()


def test_the_built_in_laws_report_their_guards() -> None:
    """The built-in laws: guards named position -> force and force -> position; the
    discontinuous law's bounce run takes both, the nominal Hc run only the first."""
    s = hy.run(ROOT / "scenarios" / "discontinuous_bounce.toml").summary
    assert s.switches >= 2 and s.guards_never_fired == () and s.modes_never_entered == ()
    n = hy.run(hy.load(ROOT / "scenarios" / "paper_nominal.toml")
               .with_values(run={"duration": 2.0})).summary
    assert n.switches == 1 and n.guards_never_fired == ("force -> position",)
    # a controller given to run() without the scenario's structure: not claimed
    s3 = hy.run(ROOT / "scenarios" / "paper_nominal.toml",
                controller=_Named(hy.load(ROOT / "scenarios" / "paper_nominal.toml")
                                  .build_controller()))
    assert s3.summary.modes_never_entered is None and s3.summary.guards_never_fired is None


class _Named:
    """A controller of the user's, named "mine" (its structure unknown to the summary)."""

    name = "mine"

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def output(self, q: int, y: hy.Measurement) -> float:
        return float(self.inner.output(q, y))  # type: ignore[attr-defined]

    def settle(self, q: int, y: hy.Measurement) -> int:
        return int(self.inner.settle(q, y))  # type: ignore[attr-defined]
