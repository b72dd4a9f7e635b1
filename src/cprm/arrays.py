"""Small array helpers that numpy lacks or does slowly."""

from __future__ import annotations

import numba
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


def symmetric_csr_arrays(n: int, i: NDArray[np.integer], j: NDArray[np.integer],
                         w: NDArray[np.floating]) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """``(indptr, indices, data)`` of the ``n x n`` CSR matrix holding both directions of
    the undirected edges ``(i[k], j[k], w[k])``.

    A counting sort, linear in the edges: a row lists first the edges where it is ``i``,
    then those where it is ``j``, each in input order (what a stable sort by row gives).
    Every query builds such a matrix over the whole roadmap, and numpy's stable argsort
    of int64 rows (a merge sort) cost several times as much on roadmaps of 10^5-10^6 edges.
    """
    i = np.ascontiguousarray(i, dtype=np.int64)
    j = np.ascontiguousarray(j, dtype=np.int64)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(i, minlength=n) + np.bincount(j, minlength=n), out=indptr[1:])
    indices = np.empty(2 * len(i), dtype=np.int64)
    data = np.empty(2 * len(i), dtype=np.float64)
    _fill_symmetric_rows(i, j, np.ascontiguousarray(w, dtype=np.float64), indptr, indices, data)
    return indptr, indices, data


@numba.njit(cache=True, nogil=True)
def _fill_symmetric_rows(i: np.ndarray, j: np.ndarray, w: np.ndarray, indptr: np.ndarray, indices: np.ndarray,
                         data: np.ndarray) -> None:
    fill = indptr[:-1].copy()
    for k in range(i.shape[0]):
        p = fill[i[k]]
        indices[p] = j[k]
        data[p] = w[k]
        fill[i[k]] = p + 1
    for k in range(j.shape[0]):
        p = fill[j[k]]
        indices[p] = i[k]
        data[p] = w[k]
        fill[j[k]] = p + 1
