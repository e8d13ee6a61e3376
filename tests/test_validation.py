"""Tests of hybrid_grasp.validation: one set of validators for every input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_grasp import validation
from hybrid_grasp.exceptions import ConfigurationError, HybridGraspError


@pytest.mark.parametrize("value", [0.3, 3, np.float32(0.3), np.float64(2.0), np.int64(4)])
def test_real_accepts_python_and_numpy_numbers(value):
    assert validation.real(value, "x") == pytest.approx(float(value))
    assert isinstance(validation.real(value, "x"), float)


@pytest.mark.parametrize("value", [True, np.True_, "0.3", None, [1.0], {}, 1 + 2j,
                                   math.nan, math.inf, -math.inf, 10**400])
def test_real_rejects_non_numbers_and_non_finite(value):
    with pytest.raises(ConfigurationError) as info:
        validation.real(value, "mu")
    assert info.value.name == "mu"
    assert str(info.value).startswith("mu must be a finite number")


@pytest.mark.parametrize(("kwargs", "bad", "good"), [
    ({"positive": True}, 0.0, 1e-300),
    ({"nonnegative": True}, -1e-300, 0.0),
    ({"low": 0.0, "high": 1.0, "low_open": True}, 0.0, 1.0),
    ({"low": 0.0, "high": 1.0, "high_open": True}, 1.0, 0.0),
])
def test_real_bounds(kwargs, bad, good):
    assert validation.real(good, "x", **kwargs) == good
    with pytest.raises(ConfigurationError):
        validation.real(bad, "x", **kwargs)


def test_error_message_names_the_argument_value_and_rule():
    with pytest.raises(ConfigurationError, match=r"^period must be a finite number in "
                                                 r"\(0, 1e\+06\] \[s\], got -1$"):
        validation.duration(-1, "period")


def test_huge_values_are_shortened_in_messages():
    with pytest.raises(ConfigurationError) as info:
        validation.real(10**400, "mass")
    assert len(str(info.value)) < 250
    assert "representable as a float" in str(info.value)


@pytest.mark.parametrize("value", [3, np.int32(3)])
def test_integer_accepts_integers(value):
    assert validation.integer(value, "facets", minimum=3) == 3


@pytest.mark.parametrize("value", [3.0, True, "3", 2])
def test_integer_rejects_floats_bools_strings_and_small_values(value):
    with pytest.raises(ConfigurationError):
        validation.integer(value, "facets", minimum=3)


@pytest.mark.parametrize("value", [1, 0, "true", None])
def test_boolean_rejects_non_booleans(value):
    with pytest.raises(ConfigurationError):
        validation.boolean(value, "fallback")
    assert validation.boolean(np.bool_(True), "fallback") is True


def test_choice_lists_the_alternatives():
    with pytest.raises(ConfigurationError, match="one of 'rk4', 'euler'"):
        validation.choice("rk5", "integrator", ("rk4", "euler"))


@pytest.mark.parametrize("value", [[1.0, 2.0], (1, 2), np.array([1.0, 2.0]),
                                   np.array([1, 2], dtype=np.int32)])
def test_vector_accepts_sequences_and_arrays(value):
    out = validation.vector(value, "point", (2, 3))
    np.testing.assert_array_equal(out, [1.0, 2.0])
    assert out.dtype == float


def test_vector_returns_a_copy():
    a = np.array([1.0, 2.0, 3.0])
    out = validation.vector(a, "v", 3)
    out[0] = 9.0
    assert a[0] == 1.0


@pytest.mark.parametrize("value", [
    "abc", ["1", 2.0], [True, 1.0], [[1.0], [2.0]], [{}, {}], [1.0, 2.0, 3.0, 4.0],
    [1.0, math.nan], [1.0, math.inf], np.array([True, False]), [10**400, 1.0],
    np.array(["a", "b"]), None,
])
def test_vector_rejects_wrong_types_shapes_and_non_finite(value):
    with pytest.raises(ConfigurationError) as info:
        validation.vector(value, "point", (2, 3))
    assert info.value.name == "point"


def test_array_rejects_ragged_nesting():
    with pytest.raises(ConfigurationError):
        validation.array([[1.0, 2.0], [3.0]], "K_I")


@pytest.mark.parametrize("value", [0.0, 1e4, [1.0, 2.0], [[1.0, 0.5], [0.5, 2.0]]])
def test_gain_accepts_numbers_diagonals_and_matrices(value):
    validation.gain(value, "K_P")


@pytest.mark.parametrize("value", [-1.0, [1.0, -2.0], [[1.0, 0.0], [0.0, -1.0]], "1e4", True,
                                   [[1.0, 2.0], [3.0]], [[1.0, 2.0, 3.0]], [], [math.nan]])
def test_gain_rejects_negative_diagonals_and_bad_types(value):
    with pytest.raises(ConfigurationError):
        validation.gain(value, "K_P")


def test_gain_matrix_sizes_a_gain_for_the_grasp():
    np.testing.assert_array_equal(validation.gain_matrix(2.0, 3, "K_P"), 2.0 * np.eye(3))
    np.testing.assert_array_equal(validation.gain_matrix(np.array([1.0, 2.0]), 2, "K_P"),
                                  np.diag([1.0, 2.0]))
    with pytest.raises(ConfigurationError, match="a 3-vector or a 3x3 matrix for this grasp"):
        validation.gain_matrix(np.array([1.0, 2.0]), 3, "K_P")


def test_replace_fields_lists_the_valid_options():
    from hybrid_grasp.internal_forces import InternalForceSettings

    with pytest.raises(ConfigurationError, match="one of criterion, safety"):
        validation.replace_fields(InternalForceSettings(), {"saftey": 0.5})
    changed = validation.replace_fields(InternalForceSettings(), {"safety": 0.5})
    assert changed.safety == 0.5


def test_every_validation_error_is_a_hybrid_grasp_error():
    assert issubclass(ConfigurationError, HybridGraspError)
