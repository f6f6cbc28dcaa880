"""Sampled, noisy measurement (Fig. 9): hysteresis cuts switching; no run bounces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy


@pytest.fixture(scope="module")
def nominal() -> object:
    return hy.load(Path(__file__).resolve().parents[1] / "scenarios/paper_nominal.toml")


def _switches(sc, law: str, seed: int, sigma: float = 0.5) -> tuple[int, int, float]:
    s = hy.run(sc.with_values(controller={"law": law}, run={"duration": 6.0},
                              noise={"force_std": sigma, "sample_time": 1e-3, "seed": seed})).summary
    return s.switches, s.bounces, s.final_position


@pytest.mark.slow
def test_hysteresis_switches_far_less_than_threshold(nominal) -> None:
    hyb = [_switches(nominal, "hybrid", k) for k in range(5)]
    thr = [_switches(nominal, "threshold", k) for k in range(5)]
    assert all(b == 0 for _, b, _ in hyb)
    assert all(b == 0 for _, b, _ in thr)
    mh, mt = np.mean([s for s, _, _ in hyb]), np.mean([s for s, _, _ in thr])
    # measured: hybrid ~3 switches per run, threshold ~18 (sigma 0.5 N, 1 ms sensor)
    assert mt >= 3.0 * mh
    for _, _, x in hyb:
        assert x == pytest.approx(0.5, abs=0.05)  # regulated to fd/ke within noise


def test_noise_free_sampled_run_converges_to_exact(nominal) -> None:
    """At 1 ms zero-order hold and no noise, the sampled loop stays close to the exact one."""
    exact = hy.run(nominal).summary
    samp = hy.run(nominal.with_values(noise={"sample_time": 1e-3})).summary
    assert samp.switches == exact.switches == 1
    assert samp.bounces == 0
    assert abs(samp.switch_times[0] - exact.switch_times[0]) <= 1e-3
    # ZOH of the PD law at 1 ms: measured 0.04 % faster impact than continuous
    assert samp.impact_velocity == pytest.approx(exact.impact_velocity, rel=2e-3)
    assert samp.final_position == pytest.approx(0.5, abs=1e-6)


def test_seed_reproduces_and_changes(nominal) -> None:
    a = hy.run(nominal.with_values(noise={"force_std": 1.0, "sample_time": 1e-3, "seed": 7},
                                   run={"duration": 2.0}))
    b = hy.run(nominal.with_values(noise={"force_std": 1.0, "sample_time": 1e-3, "seed": 7},
                                   run={"duration": 2.0}))
    c = hy.run(nominal.with_values(noise={"force_std": 1.0, "sample_time": 1e-3, "seed": 8},
                                   run={"duration": 2.0}))
    assert np.array_equal(a.solution.data, b.solution.data)
    assert not np.array_equal(a.solution.data[:, 5], c.solution.data[:, 5])
    fm_minus_fc = a.fm - a.fc  # the named arrays are the data's columns
    assert np.array_equal(a.fm, a.solution.data[:, 5]) and np.array_equal(a.fc, a.data[:, 4])
    assert np.std(fm_minus_fc) == pytest.approx(1.0, rel=0.1)
