"""Tests of hybrid_grasp.problems: the registry every test and benchmark draws from."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_grasp import Grasp, decompose
from hybrid_grasp.exceptions import ConfigurationError
from hybrid_grasp.problems import PROBLEMS, load_problem

#: (M, L, a~, p) of each problem at its initial state, measured.
EXPECTED = {
    "paper": (4, 3, 1, 2),
    "allegro-envelope": (16, 4, 2, 4),
    "allegro-4": (16, 4, 3, 3),
    "allegro-8": (16, 8, 2, 4),
    "allegro-12": (16, 12, 2, 4),
    "allegro-hybrid": (16, 4, 4, 2),
    "allegro-active": (16, 3, 6, 0),
    "spatial-30x40": (30, 40, 0, 6),
    "three-link-planar": (6, 3, 2, 1),
}


@pytest.mark.parametrize("key", sorted(PROBLEMS))
def test_every_problem_builds_a_grasp(key):
    grasp = load_problem(key)
    assert isinstance(grasp, Grasp)
    s = grasp.initial_state()
    assert np.all(np.isfinite(s.J)) and np.all(np.isfinite(s.G_O))
    assert s.separation().max() < 1e-12  # the contacts are on the object at q0


@pytest.mark.parametrize(("key", "expected"), sorted(EXPECTED.items()))
def test_problem_sizes(key, expected):
    grasp = load_problem(key)
    s = grasp.initial_state()
    dims = decompose(s.J, s.G_O, warn=False).dims
    assert (grasp.M, grasp.L, dims["a_tilde"], dims["p"]) == expected


def test_options_and_gravity():
    assert load_problem("allegro-links", contacts=5).L == 5
    assert load_problem("single-joint", mode="spatial").mode == "spatial"
    assert not load_problem("paper", gravity=False).hand.gravity.any()
    assert load_problem("paper").hand.gravity[1] == pytest.approx(-9.81)


def test_unknown_problem_lists_the_known_ones():
    with pytest.raises(ConfigurationError, match="one of paper, allegro-envelope"):
        load_problem("papre")


def test_each_load_is_a_new_grasp():
    assert load_problem("paper") is not load_problem("paper")
