"""Typed variants (issue 21 item 2): ``Scenario.replace`` (and ``with_values``, now the same)
gives exactly the scenario the whole document gives (``from_dict`` of the changed document:
the independent reference), checks only what changed, and designs again only when one of
the design's inputs changed; a run, a comparison and a Monte Carlo design once."""

from __future__ import annotations

import pytest

import hyforce_mj as hy
from hyforce_mj.core import design as design_mod
from hyforce_mj.core import robust as robust_mod
from hyforce_mj.scenario import controller as controller_mod
from hyforce_mj.scenario.model import _raw_with, from_dict

#: (scenario, changes, designs expected): the document semantics, case by case
CASES = [
    ("paper_nominal", {"initial": {"x1": -2.0, "x2": 1.0}}, 0),
    ("paper_nominal", {"run": {"duration": 3.0, "output_dt": 2e-3}}, 0),
    ("paper_nominal", {"noise": {"force_std": 0.5, "sample_time": 1e-3, "seed": 3}}, 0),
    ("paper_nominal", {"environment": {"ke": 10.5}}, 1),  # the belief follows the truth
    ("paper_nominal", {"environment": {"ke": 20.0}, "controller": {"gamma1": None}}, 1),
    ("paper_nominal", {"controller": {"fd": 8.0}}, 1),
    ("paper_nominal", {"controller": {"law": "threshold"}}, 1),
    ("paper_nominal", {"plant": {"mass": 2.0}}, 1),
    ("paper_nominal", {"environment": {"mu": 0.5}}, 0),
    ("mismatch_ke25", {"environment": {"ke": 30.0}}, 0),  # design_ke given: the design stays
    ("mismatch_ke25", {"controller": {"design_ke": None}}, 1),
    ("robust_box", {"environment": {"ke": 7.0, "be": 0.35}}, 0),  # one design for the box
    ("robust_box", {"noise": {"seed": 9}}, 0),
    ("surface_step", {"environment": {"ke": 10.5}}, 1),  # the step's ke defaults to it
    ("surface_step", {"run": {"duration": 6.0}}, 0),
    ("surface_step", {"environment": {"step": None}}, 0),  # the design knows no step
    ("affine_hybrid", {"initial": {"q": "force", "x1": 0.1}}, 0),
    ("affine_hybrid", {"environment": {"ke": 15.0}}, 0),
    ("law_guarded", {"noise": {"force_std": 0.2, "sample_time": 1e-3}}, 0),
    ("arm_nominal", {"initial": {"x1": -2.0}}, 0),
    ("arm_nominal", {"environment": {"mu": 0.3}}, 0),
    ("arm_nominal", {"environment": {"be": 0.35}, "run": {"duration": 2.0}}, 1),
    ("arm_noisy", {"noise": {"seed": 11}}, 0),
    ("paper_nominal", {"plant": {"kind": "arm"}}, 1),  # another plant: the document path
    ("paper_nominal", {"sensor": {"lowpass_hz": 50.0}, "noise": {"sample_time": 1e-3}}, 1),
]


@pytest.fixture
def designs(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Counts the calls of design() and robust_design() (where the scenario calls them)."""
    calls = {"design": 0, "robust": 0}
    real_d, real_r = controller_mod.design, controller_mod.robust_design

    def d(*a, **k):  # noqa: ANN002, ANN003, ANN202
        calls["design"] += 1
        return real_d(*a, **k)

    def r(*a, **k):  # noqa: ANN002, ANN003, ANN202
        calls["robust"] += 1
        return real_r(*a, **k)

    monkeypatch.setattr(controller_mod, "design", d)
    monkeypatch.setattr(controller_mod, "robust_design", r)
    assert design_mod.design is real_d and robust_mod.robust_design is real_r
    return calls


@pytest.mark.parametrize(("name", "changes", "expected"), CASES,
                         ids=[f"{n}-{'+'.join(c)}" for n, c, _ in CASES])
def test_replace_is_the_changed_document(name: str, changes: dict, expected: int,
                                         designs: dict[str, int]) -> None:
    sc = hy.load(name)
    designs.update(design=0, robust=0)
    typed = sc.replace(**changes)
    done = designs["design"] + designs["robust"]
    reference = from_dict(_raw_with(sc.raw, changes), name=sc.name, source_hash=sc.source_hash)
    assert typed == reference  # every field: sections, design, notes, raw, arm, law
    assert hy.scenario.to_dict(typed) == hy.scenario.to_dict(reference)
    assert done == expected
    assert sc.with_values(**changes) == typed


@pytest.mark.parametrize(("name", "changes", "field"), [
    ("paper_nominal", {"environment": {"ke": -1.0}}, "environment.ke"),
    ("paper_nominal", {"environment": {"kee": 1.0}}, "environment.kee"),
    ("paper_nominal", {"initial": {"q": 2}}, "initial.q"),
    ("paper_nominal", {"environment": {"ke": 20.0}}, "controller.gamma1"),  # 0.61 N given
    ("paper_nominal", {"noise": {"force_std": 0.5}}, "noise.sample_time"),
    ("paper_nominal", {"noise": {"sample_time": 0.05}}, "noise.sample_time"),
    ("surface_step", {"run": {"duration": 1.0}}, "environment.step.t"),
    ("affine_hybrid", {"initial": {"q": "nowhere"}}, "initial.q"),
    ("arm_nominal", {"environment": {"mu": 20.0}}, "environment.mu"),
])
def test_a_bad_change_is_refused_as_the_document_refuses_it(name: str, changes: dict,
                                                            field: str) -> None:
    sc = hy.load(name)
    with pytest.raises(hy.InputError) as typed:
        sc.replace(**changes)
    with pytest.raises(hy.InputError) as reference:
        from_dict(_raw_with(sc.raw, changes), name=sc.name)
    assert typed.value.field == reference.value.field == field
    assert typed.value.message == reference.value.message


@pytest.mark.slow
def test_one_design_per_run_and_per_compare(designs: dict[str, int]) -> None:
    """hy.run("arm_nominal"), hy.run("robust_box") and hy.compare("arm_nominal") (load
    included) each design once; a 20-run Monte Carlo of robust_box designs once."""
    for name in ("arm_nominal", "robust_box"):
        designs.update(design=0, robust=0)
        hy.run(hy.load(name).replace(run={"duration": 0.3}))
        assert designs["design"] + designs["robust"] == 1, (name, designs)
    designs.update(design=0, robust=0)
    hy.compare("arm_nominal", duration=0.3)
    assert designs == {"design": 1, "robust": 0}
    designs.update(design=0, robust=0)
    hy.montecarlo("robust_box", hy.MCParams(sigma=(0.5,), runs=20, laws=("hybrid",)),
                  workers=1)
    assert designs == {"design": 0, "robust": 1}


@pytest.mark.parametrize("law", ["hybrid", "threshold", "discontinuous", "guarded"])
def test_a_sweep_case_is_the_document_case(law: str) -> None:
    """A sweep's case as a typed variant of its law's scenario equals the case made from the
    document (the previous path: with_law, the designed gains dropped, ke set, from_dict; it
    dropped the file's hash, which the variant keeps as with_values always has)."""
    import dataclasses

    from hyforce_mj.studies.lawset import law_scenario
    from hyforce_mj.studies.sweep_case import case_scenario

    sc = hy.load("paper_nominal")
    base = law_scenario(sc, law, "sweep.laws")
    for ke in (5.0, 20.0, 50.0):
        ref = dataclasses.replace(case_scenario(sc.raw, ke, law), source_hash=sc.source_hash)
        assert case_scenario(sc.raw, ke, law, base) == ref


def test_a_monte_carlo_run_is_the_document_run() -> None:
    """A Monte Carlo run's scenario (the law's, with its seed, sigma and a drawn surface) as a
    typed variant equals the document's (the previous path: the noise and the drawn surface
    written into the document, the belief pinned to the scenario's surface, from_dict)."""
    from hyforce_mj.studies.lawset import law_scenario, with_law
    from hyforce_mj.studies.montecarlo import MCTask, run_seed, surface, task_scenario

    sc = hy.load("paper_nominal")
    params = hy.MCParams(sigma=(0.5, 2.0), runs=3, laws=("hybrid", "threshold"), seed=4,
                         ke_range=(8.0, 12.0), be_range=(0.25, 0.35))
    for law in params.laws:
        base = law_scenario(sc, law, "montecarlo.laws")
        for si in range(2):
            for i in range(3):
                r = with_law(sc.raw, law)
                r["environment"]["ke"], r["environment"]["be"] = surface(params, sc, si, i)
                r["controller"].update(design_ke=sc.environment.ke, design_be=sc.environment.be)
                r.setdefault("noise", {}).update(force_std=params.sigma[si],
                                                 sample_time=params.sample_time,
                                                 seed=run_seed(4, si, i))
                ref = from_dict(r, name=sc.name, source_hash=sc.source_hash)
                assert task_scenario(MCTask(base, law, si, i, params)) == ref
