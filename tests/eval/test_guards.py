"""cgdsl.eval.guards: expanded sizes, overflow checks, numeric method arguments."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import BudgetError, EvalError
from cgdsl.eval import guards


def _shared(levels: int, width: int = 10) -> tuple:
    value: tuple = tuple(1.0 for _ in range(width))
    for _ in range(levels - 1):
        value = tuple(value for _ in range(width))
    return value


@pytest.mark.parametrize("levels", [1, 2, 3, 5])
def test_expanded_size_counts_every_item_of_every_occurrence(levels: int) -> None:
    # width^1 + width^2 + ... + width^levels items in the fully expanded tree
    expected = sum(10**k for k in range(1, levels + 1))
    assert guards.expanded_size(_shared(levels), 10**12) == expected


def test_expanded_size_stops_early_and_is_cheap_on_sharing() -> None:
    huge = _shared(10)  # 1.1e10 items in a few hundred bytes
    assert guards.expanded_size(huge, 1000) > 1000
    with pytest.raises(BudgetError, match="more than 1,000 list items"):
        guards.check_expanded(huge, 1000, None, "x")
    assert guards.expanded_size(5.0, 10) == 0
    assert guards.expanded_size((), 10) == 0


def test_finite_extent_refuses_coordinates_whose_squares_overflow() -> None:
    guards.finite_extent(np.array([[0.0, 0.0], [1e150, 1.0]]), None, "p")
    for bad in (1e155, 1e200, 1e308):
        with pytest.raises(EvalError, match="coordinates too large"):
            guards.finite_extent(np.array([[0.0, 0.0], [bad, 1.0]]), None, "p")


def test_has_nonfinite() -> None:
    assert guards.has_nonfinite(float("inf"))
    assert guards.has_nonfinite((1.0, (2.0, float("nan"))))
    assert not guards.has_nonfinite((1.0, (2.0, 3.0)))
    assert guards.has_nonfinite(np.array([1.0, np.inf]))
    assert not guards.has_nonfinite("inf")


def test_numpy_fp_warning_texts() -> None:
    assert "overflowed" in guards.numpy_fp_warning("overflow encountered in multiply")
    assert "NaN" in guards.numpy_fp_warning("invalid value encountered in matmul")
    assert guards.numpy_fp_warning("some other warning") is None


def test_numeric_method_checks_arguments_before_the_call() -> None:
    calls = []

    def method(u: object, v: object = 0.0) -> float:
        calls.append((u, v))
        return 1.0

    checked = guards.numeric_method(method)
    assert checked(0.5, v=(1.0, 2.0)) == 1.0
    for bad in (((1.0,), (1.0, 2.0)), (True, 1.0), ("a",), object(), True):
        with pytest.raises(EvalError, match="must be a number or a list of numbers"):
            checked(bad)
    assert calls == [(0.5, (1.0, 2.0))]
