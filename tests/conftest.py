"""Shared fixtures: paths and the nominal design."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def nominal_path() -> Path:
    return SCENARIOS / "paper_nominal.toml"
