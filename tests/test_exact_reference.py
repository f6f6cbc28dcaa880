"""``simulate_exact`` reproduces the trajectories recorded from the code before its event loop
was separated from the output sampling (tests/data/make_exact_reference.py wrote
tests/data/exact_reference.npz from main at c938db6): the same rows, jumps, contacts and
termination, every value within RTOL.

Not bit for bit across machines: the output grid is evaluated with numpy's vectorised exp, sin
and cos, whose last bits depend on the CPU's SIMD set (AVX-512 or not). Measured on an AMD EPYC
without AVX-512 against the recording machine: 10 of the 18 digests differ, by at most 5.9e-15
relative in any value; the recorded rows, jumps and contacts were equal to the bit."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import make_exact_reference as ref  # noqa: E402

REFERENCE = np.load(DATA / "exact_reference.npz")
CASES = ref.cases()


def test_reference_covers_every_case() -> None:
    names = {k.split("/")[0] for k in REFERENCE.files}
    assert names == set(CASES)
    # what the set exercises: each termination, and the vectorised group starts (> 64 groups)
    terms = {str(REFERENCE[f"{n}/termination"]) for n in names}
    assert terms == {"time", "zeno", "jumps", "diverged"}
    assert int(REFERENCE["free_12s_vectorised/n_rows"]) > 64 * 128


RTOL = 1e-12  #: 200x the largest difference measured across CPUs (5.9e-15, module docstring)


@pytest.mark.parametrize("name", sorted(CASES))
def test_matches_the_reference(name: str) -> None:
    got = ref.record(CASES[name])
    step = int(REFERENCE[f"{name}/data_step"])
    assert int(got["n_rows"]) == int(REFERENCE[f"{name}/n_rows"])
    assert int(got["data_step"]) == step
    np.testing.assert_allclose(got["data_rows"], REFERENCE[f"{name}/data_rows"], rtol=RTOL,
                               atol=RTOL)
    np.testing.assert_array_equal(got["termination"], REFERENCE[f"{name}/termination"])
    for key in ("jumps", "contacts"):
        want = REFERENCE[f"{name}/{key}"]
        assert got[key].shape == want.shape, key
        np.testing.assert_allclose(got[key], want, rtol=RTOL, atol=RTOL, err_msg=key)


def test_digest_is_of_the_little_endian_bytes() -> None:
    """The digest is platform independent: it hashes the rows as '<f8'."""
    got = ref.record(CASES["odd_dt"])
    from hyforce_mj.reduced.events import simulate_exact

    data = simulate_exact(*CASES["odd_dt"]).data.astype("<f8")
    assert str(got["data_sha256"]) == hashlib.sha256(data.tobytes()).hexdigest()
