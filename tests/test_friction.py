"""Tests of hybrid_grasp.friction: the cones, against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_grasp.contacts import tangent_basis
from hybrid_grasp.friction import (
    friction_margins,
    pyramid_constraints,
    second_order_cones,
    split_forces,
)


def _frames(normals: np.ndarray, d: int):
    normals = np.asarray(normals, float)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, tangent_basis(normals, d)


def test_split_and_margins_by_hand_in_2d():
    """n = (0, 1): f = (0.3, 2) has n = 2, t = -0.3 (t = z x n = (-1, 0)); margin 0.5*2 - 0.3."""
    normals, tangents = _frames([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], 2)
    f = np.array([0.3, 2.0, -1.0, 0.5])  # second: pulls (n = -1), t = 0.5
    normal, tangential = split_forces(normals, tangents, f)
    np.testing.assert_allclose(normal, [2.0, -1.0])
    np.testing.assert_allclose(tangential[:, 0], [-0.3, 0.5])
    np.testing.assert_allclose(friction_margins(normals, tangents, f, np.array([0.5, 0.5])),
                               [0.7, -1.0])


def test_margins_accept_stacks_of_states():
    rng = np.random.default_rng(0)
    normals, tangents = _frames(rng.normal(size=(3, 3)), 3)
    f = rng.normal(size=(5, 9))
    mu = np.array([0.3, 0.5, 0.8])
    stacked = friction_margins(np.broadcast_to(normals, (5, 3, 3)),
                               np.broadcast_to(tangents, (5, 3, 2, 3)), f, mu)
    for k in range(5):
        np.testing.assert_allclose(stacked[k], friction_margins(normals, tangents, f[k], mu))
    # the exact margin: mu n - |f - n n|
    fc = f[0].reshape(3, 3)
    n = np.sum(fc * normals, axis=1)
    np.testing.assert_allclose(stacked[0], mu * n - np.linalg.norm(fc - n[:, None] * normals,
                                                                   axis=1), atol=1e-14)


@pytest.mark.parametrize("facets", [3, 4, 8, 17])
def test_pyramid_faces_touch_the_cone_at_their_middle(facets):
    """A force along the middle of facet j, at the apothem mu cos(pi/k): that row is zero and
    the others are positive; the inscribed pyramid lies inside the exact cone."""
    normals, tangents = _frames([[0.2, -0.3, 1.0]], 3)
    mu = np.array([0.6])
    cones = pyramid_constraints(normals, tangents, mu, facets=facets)
    j = 1
    angle = 2.0 * np.pi * j / facets
    direction = np.cos(angle) * tangents[0, 0] + np.sin(angle) * tangents[0, 1]
    f = normals[0] + mu[0] * np.cos(np.pi / facets) * direction
    rows = cones.C @ f - cones.l
    assert rows.shape == (facets + 1,)
    assert abs(rows[j]) < 1e-14
    assert np.delete(rows[:facets], j).min() > 0.0
    assert friction_margins(normals, tangents, f, mu)[0] > 0.0  # inside the exact cone


def test_pyramid_rows_are_block_diagonal_with_the_normal_bound_last():
    normals, tangents = _frames(np.eye(3), 3)
    cones = pyramid_constraints(normals, tangents, np.full(3, 0.5), min_normal_force=0.2,
                                facets=4, safety=0.8)
    assert cones.C.shape == (15, 9)
    np.testing.assert_array_equal(cones.contact, np.repeat(np.arange(3), 5))
    np.testing.assert_array_equal(np.flatnonzero(cones.is_normal_bound), [4, 9, 14])
    np.testing.assert_allclose(cones.l[cones.is_normal_bound], 0.2)
    for i in range(3):
        block = cones.C[5 * i:5 * i + 5]
        outside = np.delete(block, np.s_[3 * i:3 * i + 3], axis=1)
        assert not outside.any()
    # the safety factor scales mu: a force at 0.5 * 0.8 * cos(pi/4) on facet 0 is on the boundary
    f = np.zeros(9)
    f[:3] = normals[0] + 0.4 * np.cos(np.pi / 4) * tangents[0, 0]
    assert abs((cones.C @ f - cones.l)[0]) < 1e-14


def test_second_order_cones_give_the_exact_margins():
    rng = np.random.default_rng(1)
    normals, tangents = _frames(rng.normal(size=(4, 3)), 3)
    mu = np.array([0.2, 0.4, 0.6, 0.8])
    cones = second_order_cones(normals, tangents, mu, safety=0.5, min_normal_force=0.1)
    f = rng.normal(size=12)
    np.testing.assert_allclose(cones.margins(f), friction_margins(normals, tangents, f, 0.5 * mu),
                               atol=1e-14)
    normal, _ = split_forces(normals, tangents, f)
    np.testing.assert_allclose(cones.margins_per_contact(f, 4),
                               np.minimum(cones.margins(f), normal - 0.1), atol=1e-14)


def test_2d_pyramid_is_the_exact_cone():
    rng = np.random.default_rng(2)
    normals, tangents = _frames(np.c_[rng.normal(size=(3, 2)), np.zeros(3)], 2)
    mu = np.array([0.3, 0.5, 0.9])
    cones = pyramid_constraints(normals, tangents, mu)
    for f in rng.normal(size=(50, 6)):
        inside_rows = (cones.C @ f - cones.l).reshape(3, 3)[:, :2].min(axis=1) >= 0.0
        inside_exact = friction_margins(normals, tangents, f, mu) >= 0.0
        np.testing.assert_array_equal(inside_rows, inside_exact)
