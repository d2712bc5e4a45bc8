"""Fragments of one surface put back together under a size bound.

A segment too big for the object (two objects touching) is split at a finer distance, but a far
surface's points lie farther apart than that (the pixel spacing and the depth quantization grow
with the range): the finer split shatters it into stripes, and no stripe alone gets the object's
pose. Stripes of one surface touch along long edges, objects touching each other at a few points:
the fragments are merged back, the pair with the most points in contact first, for as long as
the union can still be the object."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree


def contacts(points: np.ndarray, labels: np.ndarray, eps: float) -> dict[tuple[int, int], int]:
    """For each pair of fragments (i < j, by ``labels`` >= 0 of camera-frame ``points``), the
    number of point pairs closer than ``eps`` [m] that join them."""
    pairs = cKDTree(points).query_pairs(eps, output_type="ndarray")
    a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
    ok = (a >= 0) & (b >= 0) & (a != b)
    lo, hi = np.minimum(a[ok], b[ok]), np.maximum(a[ok], b[ok])
    keys, counts = np.unique(np.column_stack([lo, hi]), axis=0, return_counts=True)
    return {(int(i), int(j)): int(c) for (i, j), c in zip(keys, counts, strict=True)}


def regroup(points: np.ndarray, labels: np.ndarray, eps: float, fits: Callable[[np.ndarray], bool],
            min_contact: int = 3) -> list[np.ndarray]:
    """Merge fragments (``labels`` >= 0 of ``points``): repeatedly the two groups with the most
    point pairs within ``eps`` [m] between them (at least ``min_contact``) whose union ``fits``
    (a callback on the union's points: could it be the object?). Returns the groups' point
    indices, the fragments that merged with none included."""
    if points.shape[0] != labels.shape[0]:
        raise ValueError(f"regroup: {points.shape[0]} points but {labels.shape[0]} labels")
    touch = {k: c for k, c in contacts(points, labels, eps).items() if c >= min_contact}
    index = {int(k): np.flatnonzero(labels == k) for k in np.unique(labels[labels >= 0])}
    failed: set[tuple[int, int]] = set()  # groups only grow: a union that did not fit never will
    while touch:
        (i, j), _ = max(touch.items(), key=lambda kv: (kv[1], -kv[0][0], -kv[0][1]))
        union = np.concatenate([index[i], index[j]])
        del touch[(i, j)]
        if not fits(points[union]):
            failed.add((i, j))
            continue
        index[i] = union
        del index[j]
        failed = {_renamed(key, j, i) for key in failed}
        merged: dict[tuple[int, int], int] = {}
        for key, c in touch.items():
            key = _renamed(key, j, i)
            if key[0] != key[1] and key not in failed:
                merged[key] = merged.get(key, 0) + c
        touch = merged
    return [index[k] for k in sorted(index)]


def _renamed(key: tuple[int, int], old: int, new: int) -> tuple[int, int]:
    """The pair ``key`` once group ``old`` is part of group ``new`` (smaller label first)."""
    a, b = (new if k == old else k for k in key)
    return min(a, b), max(a, b)
