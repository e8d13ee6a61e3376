"""Shared fixtures of the test suite.

The grasps come from the package's registry, :func:`hybrid_grasp.problems.load_problem` (each
fixture builds a new grasp: a grasp's data are updated by every ``grasp.state(...)``; modules that
parametrise over problems call ``load_problem`` themselves). The hand-derived answers they are
checked against live in :mod:`tests.reference_problems`, the independent reference dynamics in
:mod:`tests.spatial_grasps`, the random grasps of the property tests in :mod:`tests.random_grasps`.
"""

from __future__ import annotations

import pytest

from hybrid_grasp import Grasp
from hybrid_grasp.problems import load_problem


@pytest.fixture
def paper_grasp() -> Grasp:
    """The two-finger planar grasp of the paper's Sec. VIII (``load_problem("paper")``)."""
    return load_problem("paper")


@pytest.fixture
def allegro_links() -> Grasp:
    """The Allegro hand with all 13 kinematic test points (``load_problem("allegro-links")``)."""
    return load_problem("allegro-links", contacts=13)


@pytest.fixture
def allegro_active() -> Grasp:
    """Allegro: three fingertips (``load_problem("allegro-active")``: a~ = 6, p = 0)."""
    return load_problem("allegro-active")
