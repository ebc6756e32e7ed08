"""acsr.memo: the bounded memo the controllers and plants keep per-frequency results in."""

from __future__ import annotations

import numpy as np
import pytest

from acsr.memo import Memo, array_key


def test_memo_computes_once_and_hands_out_independent_copies():
    calls = []
    memo = Memo(2)

    def compute():
        calls.append(1)
        return np.arange(3.0), np.ones(2)

    a, b = memo.get(array_key(np.array([1.0, 2.0])), compute)
    a[:] = -1.0  # the caller's copy; the kept result is untouched
    a2, _ = memo.get(array_key(np.array([1.0, 2.0])), compute)
    assert len(calls) == 1
    np.testing.assert_array_equal(a2, [0.0, 1.0, 2.0])
    memo.get(array_key(np.array([3.0])), compute)
    memo.get(array_key(np.array([4.0])), compute)  # full: the memo starts again
    assert len(memo) == 1 and len(calls) == 3


def test_array_key_tells_values_shapes_and_dtypes_apart():
    assert array_key(np.zeros(2), 1.0) == array_key(np.zeros(2), 1.0)
    assert array_key(np.zeros(2)) != array_key(np.zeros((2, 1)))
    assert array_key(np.zeros(2)) != array_key(np.zeros(2, dtype=complex))
    assert array_key(None, 3) == (None, 3)
    with pytest.raises(ValueError, match="size"):
        Memo(0)
