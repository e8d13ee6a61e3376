"""The compiled closure decomposition against the readable reference.

``decompose(..., backend="compiled")`` (``cpp/closure_decomposition.cpp``, Eigen's Jacobi SVD) and
the reference (numpy and LAPACK's divide-and-conquer SVD) apply the same rules to the same J and
G_O, through two independent SVD implementations. What is unique agrees to round-off, held to
1e-12 (relative to the largest entry of the reference's value):

* every dimension, class and rank;
* every rank decision's threshold, smallest kept and largest dropped singular value (the last
  relative to the threshold's scale: below the threshold it is round-off of either SVD);
* every condition number (relative to itself);
* the projector onto every subspace (SAFC, SPFC, ker J, ker J^T, the hyperstatic forces, ker G_O,
  ker G_O^T, Lambda, Lambda_ext), and every basis-free map: G_OJ, (J^T)^+, the passive force map,
  the motion-torque map, the balance pseudo-inverse and E~_P2^T E~_P1 = P_SAFC G_OJ;
* with canonical signs, every basis of a space of dimension 1 entry for entry (a basis of a
  larger space is unique only up to a rotation within it, which differs between SVDs).

On every grasp of the problem registry and on random hands (tests/random_grasps.py, every kind,
planar and spatial).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from hybrid_grasp import decompose
from hybrid_grasp.controller import evaluate_state
from hybrid_grasp.exceptions import ConfigurationError, ShapeError
from hybrid_grasp.problems import PROBLEMS, load_problem
from hybrid_grasp.subspaces import projector
from tests.random_grasps import KINDS, RANK_RTOL, random_grasps
from tests.test_compiled import RTOL, close

COLUMN_BASES = ("Xi", "ker_J_T", "hyperstatic_forces", "ker_G_O", "ker_G_O_T", "Lambda",
                "Lambda_ext", "Phi")
ROW_BASES = ("E_P11", "E_P2_tilde")
MAPS = ("G_OJ", "J_T_pinv", "passive_force_map", "motion_torque_map", "balance_pinv")


def assert_same_decomposition(J: np.ndarray, G_O: np.ndarray, rtol: float) -> None:
    reference = decompose(J, G_O, rtol=rtol, warn=False)
    compiled = decompose(J, G_O, rtol=rtol, warn=False, backend="compiled")
    assert compiled.dims == reference.dims
    assert compiled.classes == reference.classes
    assert compiled.failed_assumptions == reference.failed_assumptions
    assert compiled.safc_fully_driven == reference.safc_fully_driven
    for c, r in zip(compiled.rank_decisions, reference.rank_decisions, strict=True):
        assert (c.name, c.rank) == (r.name, r.rank)
        assert math.isclose(c.threshold, r.threshold, rel_tol=RTOL)
        scale = r.threshold / rtol  # (the norm the decision is relative to)
        assert (math.isnan(c.smallest_kept) and math.isnan(r.smallest_kept)) or \
            abs(c.smallest_kept - r.smallest_kept) <= RTOL * scale, r.name
        assert abs(c.largest_dropped - r.largest_dropped) <= RTOL * scale, r.name
    for name, value in reference.condition_numbers.items():
        other = compiled.condition_numbers[name]
        assert (value is None and other is None) or math.isclose(other, value, rel_tol=RTOL), name
    for name in COLUMN_BASES:
        c, r = getattr(compiled, name), getattr(reference, name)
        assert c.shape == r.shape, name
        assert close(projector(c), projector(r)), name
        if r.shape[1] == 1:  # canonical signs make a basis of a line unique
            assert close(c, r), name
    for name in ROW_BASES:
        c, r = getattr(compiled, name), getattr(reference, name)
        assert c.shape == r.shape, name
        assert close(projector(c.T), projector(r.T)), name
        if r.shape[0] == 1:
            assert close(c, r), name
    for name in MAPS:
        assert close(getattr(compiled, name), getattr(reference, name)), name
    assert close(compiled.E_P2_tilde.T @ compiled.E_P1_tilde,  # (round-off where the SAFC
                  reference.E_P2_tilde.T @ reference.E_P1_tilde,  # has undriven directions)
                  floor=float(np.abs(reference.G_OJ).max(initial=0.0)))
    assert compiled.orthogonality_residual <= 1e-13
    for name in COLUMN_BASES:  # the compiled bases are orthonormal in their own right
        basis = getattr(compiled, name)
        if basis.size:
            assert close(basis.T @ basis, np.eye(basis.shape[1]), 1e-13), name
    assert not compiled.Xi.flags.writeable  # (immutable, as the reference's)


@pytest.mark.parametrize("key", list(PROBLEMS))
def test_the_compiled_decomposition_equals_the_reference_on_every_problem(key):
    kin = load_problem(key).initial_state()
    assert_same_decomposition(kin.J, kin.G_O, 1e-9)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(structure=random_grasps(kinds=KINDS))
def test_the_compiled_decomposition_equals_the_reference_on_random_hands(structure):
    """Every kind (generic, redundant, indeterminate, hyperstatic, pivot, active, power), planar
    and spatial, at the rank tolerance of the random grasps' grey-zone rule."""
    assert_same_decomposition(structure.J, structure.G_O, RANK_RTOL)


def test_without_canonical_signs_the_subspaces_are_the_same():
    kin = load_problem("allegro-8").initial_state()
    reference = decompose(kin.J, kin.G_O, canonical=False, warn=False)
    compiled = decompose(kin.J, kin.G_O, canonical=False, warn=False, backend="compiled")
    for name in COLUMN_BASES:
        assert close(projector(getattr(compiled, name)), projector(getattr(reference, name)))


def test_the_controllers_state_is_the_same_with_either_decomposition():
    """evaluate_state (the controller's decomposition is the compiled one): the law's
    basis-free parts M_W E~_P2 (M, D), Q, and the projector onto Lambda, against the
    reference."""
    grasp = load_problem("paper")
    q, pose = grasp.q0, grasp.object_pose0
    rng = np.random.default_rng(3)
    v, v_O = rng.normal(size=grasp.M), np.zeros(grasp.D)
    states = {backend: evaluate_state(grasp, q, v, pose, v_O, backend=backend)
              for backend in ("python", "compiled")}
    c, r = states["compiled"], states["python"]
    assert close(c.M_W @ c.E_P2, r.M_W @ r.E_P2)
    assert close(c.Q, r.Q)
    assert close(projector(c.Lambda), projector(r.Lambda))


def test_bad_input_is_named_before_the_core_sees_it():
    kin = load_problem("paper").initial_state()
    with pytest.raises(ShapeError, match="J has 5 rows but G_O has 6 columns"):
        decompose(kin.J[:5], kin.G_O, backend="compiled")
    with pytest.raises(ShapeError, match="non-finite entry at"):
        decompose(np.where(kin.J == kin.J[0, 0], np.nan, kin.J), kin.G_O, backend="compiled")
    with pytest.raises(ConfigurationError, match="backend"):
        decompose(kin.J, kin.G_O, backend="fortran")
