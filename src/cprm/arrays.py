"""Small array helpers that numpy lacks or does slowly."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def unique_ints(keys: NDArray[np.integer]) -> NDArray[np.integer]:
    """Sorted unique integers; sorting is many times faster than ``np.unique``'s hashing here."""
    s = np.sort(keys)
    if s.size == 0:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def pair_keys(i: NDArray[np.integer], j: NDArray[np.integer], n: int) -> NDArray[np.int64]:
    """One int64 per pair, ``i * n + j``, so pairs can be sorted, deduplicated and looked up."""
    return i.astype(np.int64) * n + j


def unique_pairs(i: NDArray[np.integer], j: NDArray[np.integer], n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Deduplicated ``(i, j)`` pairs, sorted by ``i`` then ``j``."""
    key = unique_ints(pair_keys(i, j, n))
    return (key // n).astype(np.intp), (key % n).astype(np.intp)
