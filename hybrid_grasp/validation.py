"""Validators for the library's inputs: one small set, used wherever input enters.

Every settings dataclass checks its fields in ``__post_init__`` with these functions, and the
public entry points (constructors, loaders) check their arrays with them. Each raises a
:class:`~hybrid_grasp.exceptions.ConfigurationError` that names the argument, shows the value and
says what is allowed.

Numbers are :class:`numbers.Real` values: Python ``int`` and ``float`` and numpy's scalars
(``np.float32(0.3)`` is accepted); ``bool`` and ``np.bool_`` are rejected (``mu=True`` is not
mu = 1); integers too large for a float are rejected rather than overflowing.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import ConfigurationError

#: Longest time span accepted for durations and periods [s]: keeps every derived count and time
#: finite (1e6 s is eleven days of simulated time).
MAX_TIME = 1e6
#: Shortest time step accepted [s]: a nanosecond (shorter steps only accumulate round-off).
MIN_TIME_STEP = 1e-9
#: Most time steps in one run (a run of MAX_TIME at MIN_TIME_STEP would never end).
MAX_STEPS = 10**9
#: Largest distance accepted for positions and sizes [m]: a hand and its object fit in a metre,
#: and a kilometre keeps every product of lengths far from overflow.
MAX_LENGTH = 1e3
#: Largest mass [kg] and moment of inertia [kg m^2] accepted.
MAX_MASS = 1e6
#: Largest gravity accepted [m/s^2] (a hundred times the Earth's).
MAX_GRAVITY = 1e3
#: Largest integer option accepted (counts of iterations, facets, steps): fits a C int.
MAX_INTEGER = 2**31 - 1
#: Numeric dtype kinds of arrays accepted as vectors: signed, unsigned integers and floats.
_NUMERIC_KINDS = "iuf"


def is_real(value) -> bool:
    """Whether ``value`` is a real number (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def real(value, name: str, *, positive: bool = False, nonnegative: bool = False,
         low: float | None = None, high: float | None = None, low_open: bool = False,
         high_open: bool = False, finite: bool = True, unit: str = "") -> float:
    """A finite real number as a float, optionally bounded.

    Args:
        value: the input.
        name: the argument's name in the error message (e.g. ``"period"``).
        positive: require > 0.
        nonnegative: require >= 0.
        low: lower bound (``low_open``: strict).
        high: upper bound (``high_open``: strict).
        low_open: whether ``low`` itself is excluded.
        high_open: whether ``high`` itself is excluded.
        finite: reject inf and NaN (NaN is always rejected).
        unit: shown in the message, e.g. ``"[s]"``.
    """

    def allowed() -> str:
        parts = ["a finite number" if finite else "a number"]
        lo, left = (low, "(" if low_open else "[") if low is not None else (None, "(")
        if lo is None and (positive or nonnegative):
            lo, left = 0.0, ("(" if positive else "[")
        if high is None and lo is not None and low is None:
            parts.append("> 0" if positive else ">= 0")
        elif low is not None or high is not None:
            right = ")" if high_open or high is None else "]"
            parts.append(f"in {left}{'-inf' if lo is None else format(lo, 'g')}, "
                         f"{'inf' if high is None else format(high, 'g')}{right}")
        return " ".join(parts) + (f" {unit}" if unit else "")

    if not is_real(value):
        raise ConfigurationError(name, value, allowed())
    try:
        x = float(value)
    except (OverflowError, ValueError) as exc:  # an int beyond the float range
        raise ConfigurationError(name, value, allowed() + " (representable as a float)") from exc
    ok = not math.isnan(x) and (not finite or math.isfinite(x))
    ok = ok and not (positive and not x > 0.0) and not (nonnegative and not x >= 0.0)
    ok = ok and not (low is not None and (x < low or (low_open and x == low)))
    ok = ok and not (high is not None and (x > high or (high_open and x == high)))
    if not ok:
        raise ConfigurationError(name, value, allowed())
    return x


def duration(value, name: str) -> float:
    """A time span [s]: a finite number in (0, MAX_TIME]."""
    return real(value, name, positive=True, high=MAX_TIME, unit="[s]")


def time_step(value, name: str) -> float:
    """A time step [s]: a finite number in [MIN_TIME_STEP, 1]."""
    return real(value, name, low=MIN_TIME_STEP, high=1.0, unit="[s]")


def integer(value, name: str, *, minimum: int | None = None,
            maximum: int = MAX_INTEGER) -> int:
    """An integer (Python or numpy; bool rejected, ``3.0`` rejected) in [minimum, maximum]."""
    allowed = "an integer" + (f" <= {maximum}" if minimum is None
                              else f" in [{minimum}, {maximum}]")
    if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
        raise ConfigurationError(name, value, allowed)
    if (minimum is not None and int(value) < minimum) or int(value) > maximum:
        raise ConfigurationError(name, value, allowed)
    return int(value)


def boolean(value, name: str) -> bool:
    """``True`` or ``False`` (Python or numpy bools only: 0 and 1 are not booleans here)."""
    if not isinstance(value, bool | np.bool_):
        raise ConfigurationError(name, value, "true or false")
    return bool(value)


def choice(value, name: str, choices: Sequence[str]) -> str:
    """One of a set of strings."""
    if not isinstance(value, str) or value not in choices:
        raise ConfigurationError(name, value, "one of " + ", ".join(repr(c) for c in choices))
    return value


def array(value, name: str, *, shape: tuple[int | None, ...] | None = None,
          shapes: Sequence[tuple[int, ...]] | None = None, finite: bool = True,
          bound: float | None = None, what: str = "") -> np.ndarray:
    """A real array as a new float64 numpy array, checked element by element.

    Args:
        value: a number, a (nested) sequence of numbers or a numpy array.
        name: the argument's name in messages.
        shape: the required shape; ``None`` entries match any size.
        shapes: alternatively, a list of allowed shapes.
        finite: reject NaN and inf.
        bound: if given, every entry's magnitude must be at most this.
        what: a description of what is expected, for the message (default from the shape).
    Raises:
        ConfigurationError: wrong types (strings, booleans, mappings), ragged nesting, a number
            too large for a float, non-finite entries, entries beyond ``bound``, or the wrong
            shape.
    """
    expected = what or _shape_text(shape, shapes)
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _NUMERIC_KINDS:
            raise ConfigurationError(name, value, expected)
        out = np.array(value, dtype=float)
    else:
        _check_nested_reals(value, name, expected)
        try:
            out = np.array(value, dtype=float)
        except (ValueError, OverflowError, TypeError) as exc:  # ragged or unrepresentable
            raise ConfigurationError(name, value, expected) from exc
    if finite and not np.all(np.isfinite(out)):
        raise ConfigurationError(name, value, expected + ", finite")
    if bound is not None and out.size and float(np.abs(out).max()) > bound:
        raise ConfigurationError(name, value, f"{expected}, with entries within +-{bound:g}")
    if shape is not None and not _matches(out.shape, shape):
        raise ConfigurationError(name, value, expected)
    if shapes is not None and not any(_matches(out.shape, s) for s in shapes):
        raise ConfigurationError(name, value, expected)
    return out


def vector(value, name: str, size: int | Sequence[int], *, finite: bool = True,
           bound: float | None = None, what: str = "") -> np.ndarray:
    """A 1-D real array of one of the given sizes (``bound``: see :func:`array`)."""
    if (bound is None and type(value) is np.ndarray and value.dtype == np.float64
            and value.ndim == 1
            and (value.shape[0] == size if isinstance(size, int) else value.shape[0] in size)
            and (not finite or math.isfinite(value.dot(value)))):
        return value.copy()  # the common case on hot paths (an overflowing dot falls through)
    sizes = (size,) if isinstance(size, int) else tuple(size)
    text = what or ("a " + " or ".join(str(s) for s in sizes) + "-vector of numbers")
    return array(value, name, shapes=[(s,) for s in sizes], finite=finite, bound=bound,
                 what=text)


def gain(value, name: str) -> float | np.ndarray:
    """A feedback gain: a number, a vector (the diagonal) or a square matrix; finite, with a
    non-negative diagonal. Its size is checked against the grasp where the decomposition is
    computed (:func:`gain_matrix`)."""
    allowed = ("a number, a vector (diagonal) or a square matrix, finite, with a non-negative "
               "diagonal")
    if is_real(value):
        return real(value, name, nonnegative=True)
    a = array(value, name, what=allowed)
    if a.ndim not in (1, 2) or (a.ndim == 2 and a.shape[0] != a.shape[1]) or a.size == 0:
        raise ConfigurationError(name, value, allowed)
    diagonal = a if a.ndim == 1 else np.diag(a)
    if np.any(diagonal < 0.0):
        raise ConfigurationError(name, value, allowed)
    a.setflags(write=False)
    return a


def gain_matrix(value: float | np.ndarray, n: int, name: str) -> np.ndarray:
    """A validated gain (see :func:`gain`) as an (n, n) matrix for a grasp whose space has n
    dimensions."""
    a = np.asarray(value, float)
    if a.ndim == 0:
        return float(a) * np.eye(n)
    if a.shape == (n,):
        return np.diag(a)
    if a.shape == (n, n):
        return a.copy()
    raise ConfigurationError(name, value, f"a number, a {n}-vector or a {n}x{n} matrix for this "
                             f"grasp (got shape {a.shape})")


def replace_fields(settings, options: Mapping[str, object]):
    """``dataclasses.replace(settings, **options)`` for a settings dataclass, with an error that
    lists the valid field names when an option is unknown (the new instance validates itself)."""
    fields = type(settings).__dataclass_fields__
    unknown = sorted(set(options) - set(fields))
    if unknown:
        raise ConfigurationError(unknown[0], options[unknown[0]],
                                 f"an option of {type(settings).__name__} (one of "
                                 f"{', '.join(fields)})")
    return dataclasses.replace(settings, **options) if options else settings


def _check_nested_reals(value, name: str, expected: str) -> None:
    """Reject anything but numbers and (nested) lists or tuples of numbers."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list | tuple):
            stack.extend(item)
        elif isinstance(item, np.ndarray):
            if item.dtype.kind not in _NUMERIC_KINDS:
                raise ConfigurationError(name, value, expected)
        elif not is_real(item):
            raise ConfigurationError(name, value, expected)


def _matches(actual: tuple[int, ...], wanted: tuple[int | None, ...]) -> bool:
    return len(actual) == len(wanted) and all(w is None or a == w for a, w in zip(actual, wanted,
                                                                                 strict=True))


def _shape_text(shape, shapes) -> str:
    def one(s) -> str:
        if len(s) == 0:
            return "a number"
        dims = "x".join("n" if k is None else str(k) for k in s)
        return f"a {dims} array" if len(s) > 1 else f"a {dims}-vector"

    if shape is not None:
        return one(shape) + " of numbers"
    if shapes:
        return " or ".join(one(s) for s in shapes) + " of numbers"
    return "numbers"
