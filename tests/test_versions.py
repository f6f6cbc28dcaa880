"""Versions, the lock and the tested ranges (hyforce_mj.versions)."""

from __future__ import annotations

import hashlib

import pytest

from hyforce_mj import versions as v


def test_lock_is_a_constraints_file_with_the_arm_stack() -> None:
    pins = v.locked()
    for name in ("mujoco", "pin", "numpy", "matplotlib", "example-robot-data", "cmeel-eigen"):
        assert name in pins, name
    assert all(ver and ver[0].isdigit() for ver in pins.values())
    rec = v.lock_record()
    assert rec["lock_sha256"] == hashlib.sha256(v.LOCK.read_bytes()).hexdigest()


def test_lock_match_lists_each_difference(monkeypatch: pytest.MonkeyPatch) -> None:
    pins = v.locked()
    real = v.installed
    monkeypatch.setattr(v, "installed",
                        lambda name: "9.9.9" if name == "mujoco" else pins.get(name, real(name)))
    v.lock_record.cache_clear()
    try:
        assert v.lock_record()["lock_match"] == [f"mujoco 9.9.9 (locked {pins['mujoco']})"]
    finally:
        v.lock_record.cache_clear()


def test_a_version_outside_the_tested_range_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    real = v.installed
    monkeypatch.setattr(v, "installed", lambda name: "5.0.0" if name == "mujoco" else real(name))
    monkeypatch.setattr(v, "_WARNED", False)
    v.untested.cache_clear()
    try:
        lines = v.untested()
        if not lines:
            pytest.skip("hyforce-mj is not installed (no declared ranges to read)")
        assert lines == ("mujoco 5.0.0 is outside the tested range <5,>=4.0.1 "
                         f"(lock: {v.locked()['mujoco']})",)
        v.warn_untested()
        v.warn_untested()  # once per process
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith("hyforce-mj: warning: mujoco 5.0.0")
    finally:
        v.untested.cache_clear()


def test_results_record_versions_and_the_lock() -> None:
    from hyforce_mj.io.results import versions

    rec = versions()
    for key in ("hyforce_mj", "python", "numpy", "mujoco", "pin", "lock_sha256", "lock_match"):
        assert key in rec


#: what ``pip install -c hyforce_mj/lock.txt -e .`` (no ``[test]``) leaves out of the lock: the
#: test and Dask extras and their own requirements (issue 25 item 6 counted these 35)
OPTIONAL = ("ast-serialize", "click", "cloudpickle", "dask", "distributed", "fsspec", "hypothesis",
            "importlib-metadata", "iniconfig", "jinja2", "lazy-importer", "librt", "locket",
            "markupsafe", "msgpack", "mypy", "mypy-extensions", "partd", "pathspec", "pluggy",
            "psutil", "pygments", "pytest", "pytest-timeout", "pyyaml", "ruff", "scipy",
            "sortedcontainers", "tblib", "tomli-w", "toolz", "tornado", "typing-extensions", "zict",
            "zipp")


def _without(monkeypatch: pytest.MonkeyPatch, absent: set[str],
             version: dict[str, str] | None = None) -> None:
    """Make the metadata lookup see ``absent`` as not installed and ``version`` at those versions;
    every other locked package at its locked version."""
    import importlib.metadata as md

    pins = v.locked()
    real_version, real_requires = md.version, md.requires

    def fake_version(name: str) -> str:
        key = v._canon(name)
        if key in absent:
            raise md.PackageNotFoundError(name)
        return (version or {}).get(key) or pins.get(key) or real_version(name)

    def fake_requires(name: str) -> list[str] | None:
        if v._canon(name) in absent:
            raise md.PackageNotFoundError(name)
        return real_requires(name)

    monkeypatch.setattr(v.md, "version", fake_version)
    monkeypatch.setattr(v.md, "requires", fake_requires)
    v.lock_record.cache_clear()
    v.required.cache_clear()


@pytest.fixture
def fresh_caches():
    yield
    v.lock_record.cache_clear()
    v.required.cache_clear()


def test_absent_test_and_dask_packages_are_no_mismatch(monkeypatch: pytest.MonkeyPatch,
                                                      fresh_caches: None) -> None:
    if not v.required():
        pytest.skip("hyforce-mj is not installed (no declared requirements to read)")
    assert len(OPTIONAL) == 35 and set(OPTIONAL) <= set(v.locked())
    _without(monkeypatch, set(OPTIONAL))
    assert v.lock_record()["lock_match"] is True
    # the runtime closure follows the requirements' own: pin needs cmeel-boost, mujoco needs glfw
    assert {"numpy", "pin", "cmeel-boost", "mujoco", "glfw"} <= v.required()
    assert not set(OPTIONAL) & v.required()


def test_a_runtime_package_absent_or_at_another_version_is_still_reported(
        monkeypatch: pytest.MonkeyPatch, fresh_caches: None) -> None:
    if not v.required():
        pytest.skip("hyforce-mj is not installed (no declared requirements to read)")
    pins = v.locked()
    _without(monkeypatch, set(OPTIONAL), {"numpy": "2.0.0"})
    assert v.lock_record()["lock_match"] == [f"numpy 2.0.0 (locked {pins['numpy']})"]
    _without(monkeypatch, set(OPTIONAL) | {"cmeel-boost"})  # pin's own requirement
    assert v.lock_record()["lock_match"] == [f"cmeel-boost absent (locked {pins['cmeel-boost']})"]
    # an optional package that is installed is compared
    _without(monkeypatch, set(OPTIONAL) - {"pytest"}, {"pytest": "8.0.0"})
    assert v.lock_record()["lock_match"] == [f"pytest 8.0.0 (locked {pins['pytest']})"]
