"""pytest set-up of the benchmarks: ``pytest benchmarks --benchmark-only``.

The normal test run never collects this folder (``testpaths = ["tests"]``). Here every benchmark
ignores :class:`~hybrid_grasp.exceptions.FrictionFallbackWarning` (the synthetic scene's friction
cones cannot all be met, so its optimiser takes the maximum-margin fallback, which is what is
timed), and the report header lists the scenes with their sizes.
"""

from __future__ import annotations

import importlib.util

import pytest
from scenes import SCENES

_IGNORE_FALLBACK = pytest.mark.filterwarnings(
    "ignore::hybrid_grasp.exceptions.FrictionFallbackWarning"
)


def pytest_collection_modifyitems(items):
    for item in items:
        item.add_marker(_IGNORE_FALLBACK)


def pytest_report_header(config):
    peer = "installed" if importlib.util.find_spec("mujoco") else "not installed (peer skipped)"
    lines = [f"hybrid_grasp benchmark scenes: {', '.join(SCENES)}; MuJoCo peer: {peer}"]
    return lines
