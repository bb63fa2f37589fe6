"""Shared fixtures. Kernels compile into a per-session cache folder so tests never depend on
(or pollute) the user's cache."""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering where available
_CACHE = tempfile.mkdtemp(prefix="rehabctl-test-cache-")
os.environ.setdefault("REHABCTL_CACHE_DIR", _CACHE)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _close_figures():
    """Experiments return open matplotlib figures (written and closed by results.write); tests
    that only inspect them must not accumulate them."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
