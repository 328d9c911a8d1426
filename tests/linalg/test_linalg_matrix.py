"""spikecert/_matrix.py, the one matrix-coercion helper (python-control's ``_ssmatrix`` habit,
STYLE.md): shapes, read-only copies, and a SpecError naming the matrix and the expected form
for every input it cannot take.  (Private: its public face is the model, tests/model.)"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from spikecert._matrix import as_matrix, as_vector, frozen
from spikecert.errors import SpecError


def spec_error(message: str):
    return pytest.raises(SpecError, match="^" + re.escape(message) + "$")


# --------------------------------------------------------------------------- frozen


def test_frozen_is_a_read_only_float_copy():
    source = np.array([[1, 2], [3, 4]])
    out = frozen(source)
    assert out.dtype == np.float64 and not out.flags.writeable
    source[0, 0] = 9
    assert out[0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        out[0, 0] = 2.0


def test_frozen_copies_even_a_float_array():
    source = np.ones(3)
    out = frozen(source)
    assert out is not source and not np.shares_memory(out, source)
    assert source.flags.writeable  # the caller's array is left writable


# --------------------------------------------------------------------------- as_matrix


@pytest.mark.parametrize(("value", "shape"), [
    (2.5, (1, 1)),
    ([[1, 2, 3]], (1, 3)),
    ([[1], [2]], (2, 1)),
    ([], (0, 0)),
    (np.zeros((2, 0)), (2, 0)),
    (np.float32(1.5) * np.ones((2, 2), dtype=np.float32), (2, 2)),
])
def test_as_matrix_shapes(value, shape):
    out = as_matrix(value, name="M")
    assert out.shape == shape and out.dtype == np.float64 and not out.flags.writeable


def test_as_matrix_values_and_no_aliasing():
    source = np.array([[1.0, -2.0], [3.5, 4.0]])
    out = as_matrix(source, name="M", square=True, shape=(2, 2))
    np.testing.assert_array_equal(out, source)
    source[1, 1] = 0.0
    assert out[1, 1] == 4.0


@pytest.mark.parametrize(("value", "kwargs", "message"), [
    ("abc", {}, "M: is not a numeric matrix (found 'abc'); expected a nested list of numbers"),
    ([[1, 2], [3]], {}, "M: is not a numeric matrix (found [[1, 2], [3]]); expected a nested list of numbers"),
    ([[1 + 2j]], {}, "M: is not a numeric matrix (found [[(1+2j)]]); expected a nested list of numbers"),
    ([1.0, 2.0], {}, "M: has 1 dimensions; expected a 2-D matrix (list of rows)"),
    (np.zeros((1, 1, 1)), {}, "M: has 3 dimensions; expected a 2-D matrix (list of rows)"),
    ([[math.nan]], {}, "M: has non-finite entries; expected finite numbers"),
    ([[1.0, -math.inf]], {}, "M: has non-finite entries; expected finite numbers"),
    ([[1e308 * 10]], {}, "M: has non-finite entries; expected finite numbers"),
    ([[1, 2, 3], [4, 5, 6]], dict(square=True), "M: is 2x3; expected a square matrix"),
    ([[1, 2, 3], [4, 5, 6]], dict(shape=(2, 2)), "M: is 2x3; expected shape 2x2"),
    ([[1, 2, 3], [4, 5, 6]], dict(shape=(3, None)), "M: is 2x3; expected shape 3x*"),
    ([[1, 2, 3], [4, 5, 6]], dict(shape=(None, 2)), "M: is 2x3; expected shape *x2"),
    ([], dict(shape=(1, None)), "M: is 0x0; expected shape 1x*"),
])
def test_as_matrix_errors_name_the_matrix_and_the_expected_form(value, kwargs, message):
    with spec_error(message) as info:
        as_matrix(value, name="M", **kwargs)
    assert info.value.path == "M"


def test_as_matrix_checks_square_before_shape():
    with spec_error("M: is 1x2; expected a square matrix"):
        as_matrix([[1, 2]], name="M", square=True, shape=(1, 2))


def test_as_matrix_refuses_a_complex_array():
    """Like a list of complex numbers, and without the ComplexWarning of a cast that
    would drop the imaginary part."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with spec_error("M: is not a numeric matrix (found array([[1.+2.j]])); expected a nested list of numbers"):
            as_matrix(np.array([[1.0 + 2.0j]]), name="M")
        with spec_error("M: is not a numeric matrix (found array([[1.+0.j]])); expected a nested list of numbers"):
            as_matrix(np.array([[1.0 + 0.0j]]), name="M")  # refused whatever the imaginary part


def test_as_matrix_refuses_a_huge_integer_with_a_spec_error():
    with pytest.raises(SpecError, match=r"^M: has an entry too large for a float \(\|x\| > 1\.798e\+308\) "
                                        r"\(found \[\[10+\.\.\.\); expected finite numbers$") as info:
        as_matrix([[10**400]], name="M")  # the found value is cut to 80 characters
    assert info.value.path == "M"
    np.testing.assert_array_equal(as_matrix([[10**300]], name="M"), [[1e300]])  # large but a float


def test_as_matrix_none_is_not_a_numeric_matrix():
    with spec_error("M: is not a numeric matrix but None (a missing value); expected a nested list of numbers"):
        as_matrix(None, name="M")
    with spec_error("M: is not a numeric matrix: an entry is None (a missing value) (found [[1.0, None]]); "
                    "expected a nested list of numbers"):
        as_matrix([[1.0, None]], name="M")


# --------------------------------------------------------------------------- as_vector


@pytest.mark.parametrize(("value", "expected"), [
    (3.0, [3.0]),
    ([1, 2, 3], [1.0, 2.0, 3.0]),
    ([[1, 2, 3]], [1.0, 2.0, 3.0]),  # a row
    ([[1], [2], [3]], [1.0, 2.0, 3.0]),  # a column
    ([], []),
])
def test_as_vector_values(value, expected):
    out = as_vector(value, name="v")
    assert out.ndim == 1 and not out.flags.writeable
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize(("value", "kwargs", "message"), [
    ("x", {}, "v: is not a numeric vector (found 'x'); expected a list of numbers"),
    ([[1, 2], [3, 4]], {}, "v: has 2 dimensions; expected a vector"),
    ([[[1.0]]], {}, "v: has 3 dimensions; expected a vector"),
    ([1.0, math.nan], {}, "v: has non-finite entries; expected finite numbers"),
    ([1.0, 2.0], dict(size=3), "v: has length 2; expected length 3"),
    ([], dict(size=1), "v: has length 0; expected length 1"),
])
def test_as_vector_errors_name_the_vector_and_the_expected_form(value, kwargs, message):
    with spec_error(message) as info:
        as_vector(value, name="v", **kwargs)
    assert info.value.path == "v"


def test_as_vector_refuses_a_complex_array():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with spec_error("v: is not a numeric vector (found array([1.+1.j])); expected a list of numbers"):
            as_vector(np.array([1.0 + 1.0j]), name="v")


@pytest.mark.parametrize(("value", "message"), [
    (None, "v: is not a numeric vector but None (a missing value); expected a list of numbers"),
    ([1.0, None], "v: is not a numeric vector: an entry is None (a missing value) (found [1.0, None]); "
                  "expected a list of numbers"),
])
def test_as_vector_refuses_none_naming_it(value, message):
    with spec_error(message) as info:
        as_vector(value, name="v")
    assert info.value.path == "v"


def test_as_vector_refuses_an_integer_too_large_for_a_float():
    with pytest.raises(SpecError, match=r"^v: has an entry too large for a float \(\|x\| > 1\.798e\+308\) "
                                        r"\(found \[0, -17976931348623159\d+\.\.\.\); expected finite numbers$"):
        as_vector([0, -(2**1024)], name="v")  # 2**1024 is the first integer above the largest float
    np.testing.assert_array_equal(as_vector([2**1023], name="v"), [2.0**1023])
