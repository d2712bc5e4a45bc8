"""Pose hypotheses for global localization: the support plane found in the data, the clusters standing
on it, and for each cluster every discrete orientation of the model (the 24 axis-aligned turns modulo
the model's symmetries) aligned with the cluster's footprint rectangle and resting on the plane."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import open3d as o3d

from .camera import Intrinsics
from .model import ObjectModel, axis_turns


def distinct_turns(symmetries: np.ndarray) -> np.ndarray:
    """One axis turn per class of turns that the model's symmetries make equivalent (A ~ A S)."""
    keep: list[np.ndarray] = []
    for A in axis_turns():
        if not any(np.allclose(A @ S, B, atol=1e-6) for B in keep for S in symmetries):
            keep.append(A)
    return np.array(keep)


def support_plane(pcd: o3d.geometry.PointCloud, distance: float, up: np.ndarray | None = None,
                  max_tilt_deg: float = 20.0, tries: int = 3, sample: int = 5000, iterations: int = 300,
                  below: float = 0.25, min_rise: float = 0.0) -> tuple[np.ndarray | None, np.ndarray]:
    """The support plane (n, d), n.p + d = 0 with n towards the camera, and its inlier indices:
    the largest plane, or with ``up`` known the highest of the (up to ``tries``) largest planes
    within ``max_tilt_deg`` of horizontal that has at least ``below`` times the largest one's
    inliers (a table seen from far and low down shows about as much floor beside it; the objects
    stand on the table) and lies at least ``min_rise`` [m] above the largest (nearer: the tops of
    boxes as tall as the object standing on it, which look like a plane together). RANSAC
    (``iterations`` seeded draws, the same answer every time) runs on ``sample`` points, the
    least-squares refit on all of them."""
    points = np.asarray(pcd.points)
    rest = np.arange(len(points))
    rng = np.random.default_rng(0)
    level = None if up is None else np.cos(np.radians(max_tilt_deg))
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(tries if up is not None else 1):
        if rest.size < 50:
            break
        drawn = rest if rest.size <= sample else rng.choice(rest, sample, replace=False)
        model = _ransac(points[drawn], distance, iterations, rng, up, level)
        if model is None:
            break
        model, inl = _refit(points[rest], model, distance)
        if level is not None and abs(model[:3] @ up) < level:
            break
        if found and inl.size < below * found[0][1].size:
            break
        if found and found[0][0][:3] @ points[rest[inl]].mean(axis=0) + found[0][0][3] < min_rise:
            rest = np.delete(rest, inl)
            continue
        found.append((model, rest[inl]))
        rest = np.delete(rest, inl)
    if not found:
        return None, np.zeros(0, dtype=int)
    return min(found, key=lambda f: f[0][3])  # the highest: nearest the camera above it


def _ransac(points: np.ndarray, distance: float, iterations: int, rng: np.random.Generator,
            up: np.ndarray | None = None, level: float | None = None) -> np.ndarray | None:
    """The plane (n, d) through three of ``points`` with the most within ``distance`` [m], over
    ``iterations`` random triples; with ``up``, only planes whose normal is within ``level``
    (a cosine) of it count. None when no triple gives one."""
    a, b, c = (points[i] for i in rng.integers(0, len(points), size=(3, iterations)))
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-12
    n[ok] /= norm[ok, None]
    if up is not None:
        ok &= np.abs(n @ up) >= level
    if not ok.any():
        return None
    n, a = n[ok], a[ok]
    d = -np.einsum("ij,ij->i", n, a)
    counts = np.concatenate([np.count_nonzero(np.abs(points @ n[k:k + 64].T + d[k:k + 64]) <= distance,
                                              axis=0) for k in range(0, len(n), 64)])
    k = int(np.argmax(counts))
    return np.append(n[k], d[k])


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


def _plane_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes spanning the plane of normal ``n``."""
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def face_yaw(normals: np.ndarray, plane: np.ndarray, min_faces: int = 10) -> tuple[float, float] | None:
    """The direction [rad, from :func:`_plane_axes`' first axis, modulo 90 deg] of the vertical
    faces seen, from the points' ``normals`` (either sign) within 37 deg of horizontal, each
    weighted by its horizontal length, and how well they agree on it (the mean resultant length
    of the angles times four, in [0, 1]): a box's side faces give its axes directly, where the
    footprint of a segment cut by an occluder or seen from low down does not. None with fewer than
    ``min_faces`` such normals."""
    e1, e2 = _plane_axes(plane[:3])
    h1, h2 = normals @ e1, normals @ e2
    w = np.hypot(h1, h2)
    side = w > 0.8
    if np.count_nonzero(side) < min_faces:
        return None
    z = np.sum(w[side] * np.exp(4j * np.arctan2(h2[side], h1[side])))
    return float(np.angle(z)) / 4, float(abs(z) / w[side].sum())


def footprint(points: np.ndarray, plane: np.ndarray, noise: float = 0.0,
              yaw: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frame R0 (columns: the footprint rectangle's axes on the plane, then the plane's normal),
    the rectangle's centre on the plane (camera frame) and the seen extents (length, width,
    height) [m] of camera-frame ``points`` standing on ``plane``; the rectangle is the least-area
    one, or the one at ``yaw`` (:func:`face_yaw`) when given. Points less than ``2 noise`` [m]
    above the plane (where the plane's own noisy points join the cluster) do not count for the
    footprint; extents are robust percentiles (depth noise spreads the points along the rays)."""
    n = plane[:3]
    e1, e2 = _plane_axes(n)
    height = points @ n + plane[3]
    high = points[height > 2 * noise] if np.count_nonzero(height > 2 * noise) >= 10 else points
    if yaw is None:
        uv = np.column_stack([high @ e1, high @ e2]).astype(np.float32)
        yaw = np.radians(cv2.minAreaRect(uv)[2])
    a1 = np.cos(yaw) * e1 + np.sin(yaw) * e2
    R0 = np.column_stack([a1, np.cross(n, a1), n])
    lo, hi = np.percentile(high @ R0[:, :2], [2, 98], axis=0)
    seen = np.array([*(hi - lo), float(np.percentile(height, 99))])
    return R0, R0[:, :2] @ (0.5 * (lo + hi)) - plane[3] * n, seen


def resting_poses(model: ObjectModel, turns: np.ndarray, points: np.ndarray, plane: np.ndarray,
                  slack: float, noise: float = 0.0, anchor: float = 0.02, normals: np.ndarray | None = None,
                  yaw_deg: float = 3.0, sure: float = 0.6,
                  view: tuple[np.ndarray, Intrinsics] | None = None) -> list[list[np.ndarray]]:
    """T_camera_object for each turn: the model's axes along the footprint rectangle of ``points``
    (camera frame) on the plane and the normal, its bottom on the plane, its footprint centred on
    the rectangle's; with the points' ``normals`` along the rectangle at the side faces' yaw
    (:func:`face_yaw`) instead when they agree on it by at least ``sure``, else also when it differs
    from the least-area one's by more than ``yaw_deg``. Turns
    whose footprint or height is smaller than what is seen by more than ``slack`` [m] are left out.
    Points less than ``2 noise`` [m] above the plane (where the plane's own noisy points join the
    cluster) do not count for the footprint. One list per turn and rectangle: the centred pose
    first, then, along a rectangle axis where the model is longer than what is seen by more than
    ``anchor`` [m] (an occluder or the image border hides one end, and ICP cannot slide a face
    along itself), the poses with either end of the model at the rectangle's; with the ``view``
    (depth image [m], intrinsics) an end that the image shows the object ends at
    (:func:`open_ends`) anchors the first pose there instead, and the other end is not tried."""
    rects = [footprint(points, plane, noise)]
    faces = face_yaw(normals, plane) if normals is not None else None
    if faces is not None and faces[1] >= sure:
        rects = [footprint(points, plane, noise, faces[0])]
    elif faces is not None:
        e1, e2 = _plane_axes(plane[:3])
        a = rects[0][0][:, 0]
        d = (faces[0] - np.arctan2(a @ e2, a @ e1)) % (np.pi / 2)
        if np.degrees(min(d, np.pi / 2 - d)) > yaw_deg:
            rects.append(footprint(points, plane, noise, faces[0]))
    ends = {R0.tobytes(): np.ones((2, 2), dtype=bool) if view is None
            else open_ends(points, R0, plane, *view, max(noise, 0.01)) for R0, _, _ in rects}
    slack = slack + 2 * noise
    out = []
    V = model.vertices
    for (R0, centre, seen), A in itertools.product(rects, turns):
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
        # A seen end where the object ends (open False) anchors it; two ends that may hide more
        # give the centred pose first, then either end.
        first, more = [], []
        for s, (lo_open, hi_open) in zip(short, ends[R0.tobytes()], strict=True):
            if 2 * s <= anchor or not (lo_open or hi_open):
                first.append(0.0)
                more.append((0.0,))
            elif lo_open and hi_open:
                first.append(0.0)
                more.append((0.0, s, -s))
            else:
                first.append(-s if lo_open else s)
                more.append((first[-1],))
        group = []
        for s1, s2 in [tuple(first)] + [m for m in itertools.product(*more) if m != tuple(first)]:
            T = np.eye(4)
            T[:3, :3] = R0 @ A
            T[:3, 3] = base + s1 * R0[:, 0] + s2 * R0[:, 1]
            group.append(T)
        out.append(group)
    return out


def level(T_camera_object: np.ndarray, plane: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The pose turned about the model's ``centre`` (model frame) by the least rotation that makes
    its axis nearest the plane's normal parallel to it: an object resting on the plane."""
    R = T_camera_object[:3, :3]
    n = plane[:3]
    dots = R.T @ n
    i = int(np.argmax(np.abs(dots)))
    a = np.sign(dots[i]) * R[:, i]
    k = np.cross(a, n)
    s, c = float(np.linalg.norm(k)), float(a @ n)
    if s < 1e-12:
        return T_camera_object.copy()
    k /= s
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    turn = np.eye(3) + s * Kx + (1.0 - c) * Kx @ Kx
    out = np.eye(4)
    out[:3, :3] = turn @ R
    c_camera = R @ centre + T_camera_object[:3, 3]
    out[:3, 3] = c_camera - out[:3, :3] @ centre
    return out


def open_ends(points: np.ndarray, R0: np.ndarray, plane: np.ndarray, depth: np.ndarray, K: Intrinsics,
              tol: float, step: float = 0.02, edge: float = 0.01) -> np.ndarray:
    """(2, 2) bool: whether the low and the high end of camera-frame ``points`` along each of the
    rectangle axes R0[:, 0] and R0[:, 1] may hide more of the object. Each point within ``edge``
    [m] of an end looks ``step`` [m] beyond it in the depth image: no return, the image border or
    something nearer than the object would be there, off the support ``plane``, may hide it; the
    support plane, or something behind where the object would be (beyond ``tol`` [m]), shows that
    it ends. An end is open when most of its points say so."""
    out = np.zeros((2, 2), dtype=bool)
    h, w = depth.shape
    for i in range(2):
        c = points @ R0[:, i]
        lo, hi = np.percentile(c, [2, 98])
        for j, (sel, sign) in enumerate(((c <= lo + edge, -1.0), (c >= hi - edge, 1.0))):
            q = points[sel] + sign * step * R0[:, i]
            u, v = K.project(q)
            inside = (u >= 0) & (u < w) & (v >= 0) & (v < h) & (q[:, 2] > 0)
            m = np.full(q.shape[0], np.nan)
            m[inside] = depth[v[inside].astype(int), u[inside].astype(int)]
            seen = q * (m / q[:, 2])[:, None]
            on_plane = np.abs(seen @ plane[:3] + plane[3]) <= tol
            ends_here = np.isfinite(m) & (on_plane | (m > q[:, 2] + tol))
            out[i, j] = np.mean(~ends_here) > 0.5
    return out
