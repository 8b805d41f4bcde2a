"""Tests of cgdsl.eval.values helpers."""

from __future__ import annotations

import math

import numpy as np

from cgdsl.eval.values import is_whole


def test_is_whole_accepts_indices_and_refuses_what_int_or_numpy_cannot_take() -> None:
    assert is_whole(3.0) and is_whole(0.0) and is_whole(-7.0) and is_whole(np.int64(5))
    assert not is_whole(2.5)
    assert not is_whole(math.inf) and not is_whole(-math.inf) and not is_whole(math.nan)
    assert not is_whole(1e300)  # whole in float, but over int64
    assert not is_whole(True) and not is_whole("3") and not is_whole((1.0,))
    big = float(2**62)
    assert not is_whole(big) and is_whole(big / 2)
    np.array([int(big / 2)], dtype=np.int64)  # what is_whole lets through fits an index array
