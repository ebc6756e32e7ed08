"""Shared test fixtures."""

import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def rng():
    """A seeded generator; every random test uses it."""
    return np.random.default_rng(12345)
