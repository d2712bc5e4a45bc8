"""Pose hypotheses for global localization: the support plane found in the data, the clusters standing
on it, and for each cluster every discrete orientation of the model (the 24 axis-aligned turns modulo
the model's symmetries) aligned with the cluster's footprint rectangle and resting on the plane."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import open3d as o3d

from .model import ObjectModel, axis_turns


def distinct_turns(symmetries: np.ndarray) -> np.ndarray:
    """One axis turn per class of turns that the model's symmetries make equivalent (A ~ A S)."""
    keep: list[np.ndarray] = []
    for A in axis_turns():
        if not any(np.allclose(A @ S, B, atol=1e-6) for B in keep for S in symmetries):
            keep.append(A)
    return np.array(keep)


def support_plane(pcd: o3d.geometry.PointCloud, distance: float, up: np.ndarray | None = None,
                  max_tilt_deg: float = 20.0, tries: int = 3,
                  sample: int = 5000) -> tuple[np.ndarray | None, np.ndarray]:
    """The support plane (n, d), n.p + d = 0 with n towards the camera, and its inlier indices:
    the largest plane, or with ``up`` known the largest one within ``max_tilt_deg`` of horizontal.
    RANSAC runs on ``sample`` points drawn with a fixed seed (a plane has thousands; RANSAC's cost
    grows with the points), the least-squares refit on all of them."""
    points = np.asarray(pcd.points)
    rest = np.arange(len(points))
    rng = np.random.default_rng(0)
    for _ in range(tries):
        if rest.size < 50:
            break
        drawn = rest if rest.size <= sample else np.sort(rng.choice(rest, sample, replace=False))
        model, _ = pcd.select_by_index(drawn).segment_plane(distance, 3, 300)
        model, inl = _refit(points[rest], np.asarray(model, dtype=float), distance)
        if up is None or abs(model[:3] @ up) >= np.cos(np.radians(max_tilt_deg)):
            return model, rest[inl]
        rest = np.delete(rest, inl)
    return None, np.zeros(0, dtype=int)


def _refit(points: np.ndarray, model: np.ndarray, distance: float, rounds: int = 3) -> tuple[np.ndarray,
                                                                                         np.ndarray]:
    """A RANSAC plane refined by least squares on its inliers (``rounds`` times, inliers within
    ``distance`` [m] again each time): the plane and inliers no longer depend on which random
    samples RANSAC drew. Normal towards the camera (the origin)."""
    for _ in range(rounds):
        n = model[:3] / np.linalg.norm(model[:3])
        inl = np.flatnonzero(np.abs(points @ n + model[3] / np.linalg.norm(model[:3])) <= distance)
        c = points[inl].mean(axis=0)
        n = np.linalg.svd(points[inl] - c, full_matrices=False)[2][2]
        model = np.append(n, -n @ c)
    if model[3] < 0:
        model = -model
    inl = np.flatnonzero(np.abs(points @ model[:3] + model[3]) <= distance)
    return model, inl


def footprint(points: np.ndarray, plane: np.ndarray, noise: float = 0.0) -> tuple[np.ndarray, np.ndarray,
                                                                               np.ndarray]:
    """The frame R0 (columns: the footprint rectangle's axes on the plane, then the plane's normal),
    the rectangle's centre on the plane (camera frame) and the seen extents (length, width,
    height) [m] of camera-frame ``points`` standing on ``plane``. Points less than ``2 noise`` [m]
    above the plane (where the plane's own noisy points join the cluster) do not count for the
    footprint; extents are robust percentiles (depth noise spreads the points along the rays)."""
    n = plane[:3]
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    height = points @ n + plane[3]
    high = points[height > 2 * noise] if np.count_nonzero(height > 2 * noise) >= 10 else points
    uv = np.column_stack([high @ e1, high @ e2]).astype(np.float32)
    a = np.radians(cv2.minAreaRect(uv)[2])
    a1 = np.cos(a) * e1 + np.sin(a) * e2
    R0 = np.column_stack([a1, np.cross(n, a1), n])
    lo, hi = np.percentile(high @ R0[:, :2], [2, 98], axis=0)
    seen = np.array([*(hi - lo), float(np.percentile(height, 99))])
    return R0, R0[:, :2] @ (0.5 * (lo + hi)) - plane[3] * n, seen


def resting_poses(model: ObjectModel, turns: np.ndarray, points: np.ndarray, plane: np.ndarray,
                  slack: float, noise: float = 0.0, anchor: float = 0.02) -> list[list[np.ndarray]]:
    """T_camera_object for each turn: the model's axes along the footprint rectangle of ``points``
    (camera frame) on the plane and the normal, its bottom on the plane, its footprint centred on
    the rectangle's. Turns whose footprint or height is smaller than what is seen by more than
    ``slack`` [m] are left out. Points less than ``2 noise`` [m] above the plane (where the plane's
    own noisy points join the cluster) do not count for the footprint. One list per turn: the
    centred pose first, then, along a rectangle axis where the model is longer than what is seen by
    more than ``anchor`` [m] (an occluder or the image border hides one end, and ICP cannot slide
    a face along itself), the poses with either end of the model at the rectangle's."""
    R0, centre, seen = footprint(points, plane, noise)
    slack = slack + 2 * noise
    out = []
    V = model.vertices
    for A in turns:
        local = V @ A.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        size = hi - lo
        if np.any(seen[:2] > size[:2] + slack) and np.any(seen[:2][::-1] > size[:2] + slack):
            continue
        if seen[2] > size[2] + slack:
            continue
        mid = 0.5 * (lo + hi)
        base = centre - R0 @ np.array([mid[0], mid[1], lo[2]])
        short = 0.5 * np.maximum(size[:2] - seen[:2], 0.0)
        shifts = [(0.0, s, -s) if 2 * s > anchor else (0.0,) for s in short]
        group = []
        for s1, s2 in itertools.product(*shifts):
            T = np.eye(4)
            T[:3, :3] = R0 @ A
            T[:3, 3] = base + s1 * R0[:, 0] + s2 * R0[:, 1]
            group.append(T)
        out.append(group)
    return out
