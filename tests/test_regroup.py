"""Fragments of one surface merged back under a size bound (coopkin.vision.regroup)."""

import numpy as np
import pytest

from coopkin.vision.regroup import contacts, regroup


def _stripes(n: int = 6, gap: float = 0.015) -> tuple[np.ndarray, np.ndarray]:
    """A 0.3 m square face as ``n`` stripes of points 5 mm apart, one label each, the stripes
    ``gap`` [m] apart (a finer split than the gap cut them)."""
    xs = np.arange(0.0, 0.3, 0.005)
    pts, lab = [], []
    width = 0.3 / n
    for k in range(n):
        ys = k * width + np.arange(0.0, width - gap + 1e-6, 0.005)
        X, Y = np.meshgrid(xs, ys)
        pts.append(np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, 2.0)]))
        lab.append(np.full(X.size, k))
    return np.vstack(pts), np.concatenate(lab)


def _span(P: np.ndarray) -> float:
    return float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))


def test_stripes_of_one_face_merge_and_a_touching_object_stays_apart():
    P, lab = _stripes()
    # Another object (a 0.2 m bar) that touches the face's corner at one point.
    bar = np.column_stack([np.arange(0.305, 0.5, 0.005), np.full(39, 0.31), np.full(39, 2.0)])
    P = np.vstack([P, bar])
    lab = np.concatenate([lab, np.full(len(bar), 6)])
    groups = regroup(P, lab, 0.02, lambda Q: _span(Q) <= 0.45)
    sizes = sorted(len(g) for g in groups)
    assert sizes == [len(bar), int(np.count_nonzero(lab < 6))]
    face = max(groups, key=len)
    assert set(lab[face]) == set(range(6))


def test_nothing_merges_when_no_union_fits_or_fragments_are_apart():
    P, lab = _stripes()
    assert len(regroup(P, lab, 0.02, lambda Q: False)) == 6
    assert len(regroup(P, lab, 0.004, lambda Q: True)) == 6  # stripes 15 mm apart: no contact
    assert len(regroup(P, lab, 0.02, lambda Q: True)) == 1


def test_contacts_count_point_pairs_between_fragments_only():
    P = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.5, 0, 0]])
    lab = np.array([0, 0, 1, 2])
    assert contacts(P, lab, 0.015) == {(0, 1): 1}
    assert contacts(P, np.array([0, -1, 1, 2]), 0.025) == {(0, 1): 1}


def test_mismatched_labels_are_refused():
    with pytest.raises(ValueError, match="labels"):
        regroup(np.zeros((3, 3)), np.zeros(2, dtype=int), 0.02, lambda Q: True)
