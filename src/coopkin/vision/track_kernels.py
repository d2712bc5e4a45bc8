"""The tracker's per-frame path in compiled code (numba): the measured points of a region of the
organized depth image (no full-cloud conversion), a closest-model-point grid built once per model,
robust point-to-plane ICP on that grid, the model points a pose shows the camera, the particles'
depth likelihood and their Gaussian distance to the ICP measurement."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from .._small_linalg import cholesky_solve
from .camera import Intrinsics
from .se3 import log_into, rodrigues

#: Cell size of the closest-point grid [m]: the nearest model point is looked up per cell, and a
#: point-to-plane residual does not depend on where on the same face that model point lies.
GRID_CELL = 0.004


@dataclass(frozen=True)
class ClosestPointGrid:
    """For each cell of a grid around the model (object frame), the index of the nearest model
    point, or -1 where none is within ``margin`` [m] of the cell."""

    index: np.ndarray
    origin: np.ndarray
    cell: float
    margin: float

    @classmethod
    def build(cls, points: np.ndarray, margin: float, cell: float = GRID_CELL) -> ClosestPointGrid:
        """The grid of ``points`` (N, 3) extended by ``margin`` on every side."""
        lo = points.min(axis=0) - margin - cell
        shape = np.ceil((points.max(axis=0) + margin + cell - lo) / cell).astype(int)
        axes = [lo[i] + cell * (np.arange(shape[i]) + 0.5) for i in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        d, idx = cKDTree(points).query(centres, distance_upper_bound=margin + cell)
        idx = np.where(np.isfinite(d), idx, -1).astype(np.int32)
        return cls(np.ascontiguousarray(idx.reshape(shape)), lo, cell, margin)


def roi_points(depth: np.ndarray, K: Intrinsics, centre: np.ndarray, radius: float, stride: int,
               plane: np.ndarray | None = None, margin: float = 0.0,
               margin_per_m2: float = 0.0) -> np.ndarray:
    """Camera-frame points (N, 3) of the valid pixels (every ``stride``-th row and column) within
    ``radius`` [m] of ``centre`` (camera frame, in front of the camera); with a ``plane`` (n, d),
    only those more than ``margin`` + ``margin_per_m2`` z^2 [m] above it (z: the point's depth)."""
    c = np.asarray(centre, dtype=np.float64)
    u, v = K.fx * c[0] / c[2] + K.cx, K.fy * c[1] / c[2] + K.cy
    hu, hv = K.fx * radius / c[2], K.fy * radius / c[2]
    r0, r1 = max(int(v - hv), 0), min(int(v + hv) + 1, K.height)
    c0, c1 = max(int(u - hu), 0), min(int(u + hu) + 1, K.width)
    pl = np.zeros(4) if plane is None else np.asarray(plane, dtype=np.float64)
    return _roi_kernel(depth, K.fx, K.fy, K.cx, K.cy, r0, r1, c0, c1, stride, c, radius,
                       plane is not None, pl, margin, margin_per_m2)


@njit(cache=True)
def _roi_kernel(depth, fx, fy, cx, cy, r0, r1, c0, c1, stride, c, radius, use_plane, pl, m0,
                m2):  # pragma: no cover - compiled
    n = ((r1 - r0 + stride - 1) // stride) * ((c1 - c0 + stride - 1) // stride)
    out = np.empty((max(n, 0), 3))
    k = 0
    r2 = radius * radius
    for i in range(r0, r1, stride):
        for j in range(c0, c1, stride):
            z = depth[i, j]
            if not np.isfinite(z):
                continue
            x = (j - cx) / fx * z
            y = (i - cy) / fy * z
            if (x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2 >= r2:
                continue
            if use_plane and not x * pl[0] + y * pl[1] + z * pl[2] + pl[3] > m0 + m2 * z * z:
                continue
            out[k, 0], out[k, 1], out[k, 2] = x, y, z
            k += 1
    return out[:k]


class IcpFit(NamedTuple):
    """An ICP result: T_object_camera, the weighted Gauss-Newton matrix sum w a a^T of its last
    iteration (6x6, for a step (rotation vector, translation) applied on the left as R, then + t),
    the sum of the weights and the weighted mean squared residual [m^2]."""

    T_object_camera: np.ndarray
    hessian: np.ndarray
    weight: float
    residual_ms: float


def icp_grid(source: np.ndarray, grid: ClosestPointGrid, points: np.ndarray, normals: np.ndarray,
             T0: np.ndarray, distance: float, iterations: int, tukey: float, tol: float) -> IcpFit:
    """The fit mapping ``source`` (camera frame) onto the model surface (``points``, ``normals``,
    object frame), refined from ``T0`` (T_object_camera): point-to-plane Gauss-Newton on SE(3),
    pairs from ``grid`` kept within ``distance`` [m], each weighted by Tukey's biweight (``tukey``
    [m]) of its residual; it stops when a step is below ``tol``."""
    T, H, sw, swr = _icp_kernel(np.ascontiguousarray(source, dtype=np.float64), grid.index, grid.origin,
                                grid.cell, points, normals, np.asarray(T0, dtype=np.float64), distance,
                                iterations, tukey, tol)
    return IcpFit(T, H, float(sw), float(swr / sw) if sw > 0 else float("nan"))


@njit(cache=True)
def _apply_step(x, T):  # pragma: no cover - compiled
    """[exp(x[:3]), x[3:]] T: the step (rotation vector, translation) as the ICP applies it (R,
    then + t), on the left of the 4x4 transform T."""
    R = np.empty((3, 3))
    rodrigues(x[0], x[1], x[2], R)
    out = np.zeros((4, 4))
    out[3, 3] = 1.0
    for i in range(3):
        for j in range(4):
            out[i, j] = R[i, 0] * T[0, j] + R[i, 1] * T[1, j] + R[i, 2] * T[2, j]
        out[i, 3] += x[3 + i]
    return out


@njit(cache=True)
def _solve_spd(H, g):  # pragma: no cover - compiled
    """x solving (H + 1e-9 I) x = g for a symmetric positive semi-definite 6x6 H (Cholesky)."""
    n = g.size
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = H[i, j] + (1e-9 if i == j else 0.0)
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = np.sqrt(max(acc, 1e-300)) if i == j else acc / L[j, j]
    return cholesky_solve(L, g)


@njit(cache=True)
def _icp_kernel(src, grid, lo, cell, mp, mn, T0, dist, iterations, c, tol):  # pragma: no cover
    T = T0.copy()
    nx, ny, nz = grid.shape
    d2max = dist * dist
    H = np.zeros((6, 6))
    sw = 0.0
    swr = 0.0
    for _ in range(iterations):
        H = np.zeros((6, 6))
        g = np.zeros(6)
        used = 0
        sw = 0.0
        swr = 0.0
        a = np.empty(6)
        for i in range(src.shape[0]):
            s0, s1, s2 = src[i, 0], src[i, 1], src[i, 2]
            p0 = T[0, 0] * s0 + T[0, 1] * s1 + T[0, 2] * s2 + T[0, 3]
            p1 = T[1, 0] * s0 + T[1, 1] * s1 + T[1, 2] * s2 + T[1, 3]
            p2 = T[2, 0] * s0 + T[2, 1] * s1 + T[2, 2] * s2 + T[2, 3]
            ix = int((p0 - lo[0]) / cell)
            iy = int((p1 - lo[1]) / cell)
            iz = int((p2 - lo[2]) / cell)
            if ix < 0 or iy < 0 or iz < 0 or ix >= nx or iy >= ny or iz >= nz:
                continue
            j = grid[ix, iy, iz]
            if j < 0:
                continue
            q0, q1, q2 = mp[j, 0], mp[j, 1], mp[j, 2]
            n0, n1, n2 = mn[j, 0], mn[j, 1], mn[j, 2]
            if (p0 - q0) ** 2 + (p1 - q1) ** 2 + (p2 - q2) ** 2 > d2max:
                continue
            b = n0 * (q0 - p0) + n1 * (q1 - p1) + n2 * (q2 - p2)
            if abs(b) >= c:
                continue
            w = (1.0 - (b / c) ** 2) ** 2
            a[0] = p1 * n2 - p2 * n1
            a[1] = p2 * n0 - p0 * n2
            a[2] = p0 * n1 - p1 * n0
            a[3], a[4], a[5] = n0, n1, n2
            for r in range(6):
                wa = w * a[r]
                g[r] += wa * b
                for s in range(r, 6):
                    H[r, s] += wa * a[s]
            used += 1
            sw += w
            swr += w * b * b
        for r in range(6):
            for s in range(r):
                H[r, s] = H[s, r]
        if used < 6:
            break
        x = _solve_spd(H, g)
        T = _apply_step(x, T)
        if np.sqrt((x**2).sum()) < tol:
            break
    return T, H, sw, swr


def depth_log_likelihood(depth: np.ndarray, K: Intrinsics, R: np.ndarray, p: np.ndarray, pts: np.ndarray,
                         sigma: float, occlusion_margin: float, ll_miss: float,
                         ll_hidden: float) -> tuple[np.ndarray, np.ndarray]:
    """Per particle (rotations R (n, 3, 3), positions p (n, 3)) the summed log-likelihood of the
    model points ``pts`` (object frame) against the measured depth, and the fraction of the points
    the image can judge that match within 2 ``sigma``: a point whose pixel is more than
    ``occlusion_margin`` in front, or has no depth, is hidden (``ll_hidden``; not judged, so an
    occluder does not lower the fraction), one outside the image, or behind something far off,
    scores at most ``ll_miss`` (outside the image: not judged either)."""
    return _ll_kernel(depth, K.fx, K.fy, K.cx, K.cy, np.ascontiguousarray(R, dtype=np.float64),
                      np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(pts, dtype=np.float64),
                      sigma, occlusion_margin, ll_miss, ll_hidden)


@njit(cache=True)
def _ll_kernel(depth, fx, fy, cx, cy, R, p, pts, s, margin, ll_miss, ll_hidden):  # pragma: no cover
    h, w = depth.shape
    n, m = R.shape[0], pts.shape[0]
    ll = np.zeros(n)
    match = np.zeros(n)
    for k in range(n):
        judged = 0
        good = 0
        total = 0.0
        for i in range(m):
            x = R[k, 0, 0] * pts[i, 0] + R[k, 0, 1] * pts[i, 1] + R[k, 0, 2] * pts[i, 2] + p[k, 0]
            y = R[k, 1, 0] * pts[i, 0] + R[k, 1, 1] * pts[i, 1] + R[k, 1, 2] * pts[i, 2] + p[k, 1]
            z = R[k, 2, 0] * pts[i, 0] + R[k, 2, 1] * pts[i, 1] + R[k, 2, 2] * pts[i, 2] + p[k, 2]
            if z <= 0:
                total += ll_miss
                continue
            u = int(np.rint(fx * x / z + cx))
            v = int(np.rint(fy * y / z + cy))
            if u < 0 or u >= w or v < 0 or v >= h:
                total += ll_miss
                continue
            r = depth[v, u] - z
            if not np.isfinite(r) or r < -margin:
                total += ll_hidden
                continue
            judged += 1
            total += max(-0.5 * (r / s) ** 2, ll_miss)
            if abs(r) < 2 * s:
                good += 1
        ll[k] = total
        match[k] = good / max(judged, 1)
    return ll, match


def facing_points(points: np.ndarray, normals: np.ndarray, R: np.ndarray, p: np.ndarray,
                  cell: float) -> np.ndarray:
    """Indices of the model ``points`` (object frame, ``normals``) that face the camera at the pose
    (R, p), thinned by a z-buffer of ``cell`` [rad] (tangent-plane) cells: the nearest point per
    cell, in the cells' order (u, then v)."""
    return _facing_kernel(points, normals, np.ascontiguousarray(R, dtype=np.float64),
                          np.ascontiguousarray(p, dtype=np.float64), cell)


@njit(cache=True)
def _facing_kernel(points, normals, R, p, cell):  # pragma: no cover - compiled
    m = points.shape[0]
    idx = np.empty(m, np.int64)
    key = np.empty(m, np.int64)
    z = np.empty(m)
    k = 0
    for i in range(m):
        c0 = R[0, 0] * points[i, 0] + R[0, 1] * points[i, 1] + R[0, 2] * points[i, 2] + p[0]
        c1 = R[1, 0] * points[i, 0] + R[1, 1] * points[i, 1] + R[1, 2] * points[i, 2] + p[1]
        c2 = R[2, 0] * points[i, 0] + R[2, 1] * points[i, 1] + R[2, 2] * points[i, 2] + p[2]
        n0 = R[0, 0] * normals[i, 0] + R[0, 1] * normals[i, 1] + R[0, 2] * normals[i, 2]
        n1 = R[1, 0] * normals[i, 0] + R[1, 1] * normals[i, 1] + R[1, 2] * normals[i, 2]
        n2 = R[2, 0] * normals[i, 0] + R[2, 1] * normals[i, 1] + R[2, 2] * normals[i, 2]
        if -(n0 * c0 + n1 * c1 + n2 * c2) <= 0:
            continue
        idx[k] = i
        key[k] = np.int64(np.floor(c0 / c2 / cell)) * 1_000_003 + np.int64(np.floor(c1 / c2 / cell))
        z[k] = c2
        k += 1
    order = np.argsort(key[:k])
    keep = np.empty(k, np.int64)
    n = 0
    j = 0
    while j < k:
        best = order[j]
        e = j + 1
        while e < k and key[order[e]] == key[best]:
            if z[order[e]] < z[best]:
                best = order[e]
            e += 1
        keep[n] = idx[best]
        n += 1
        j = e
    return keep[:n]


def measurement_distance(R: np.ndarray, p: np.ndarray, R_m: np.ndarray, p_m: np.ndarray,
                         info: np.ndarray) -> np.ndarray:
    """Per particle (rotations R (n, 3, 3), positions p (n, 3); T_camera_object) the squared
    Mahalanobis distance d^T info d of its step d = (rotation vector, translation) from the
    measurement (R_m, p_m): T_object_camera(particle) T_camera_object(measurement)."""
    f = np.float64
    return _distance_kernel(np.ascontiguousarray(R, dtype=f), np.ascontiguousarray(p, dtype=f),
                            np.ascontiguousarray(R_m, dtype=f), np.ascontiguousarray(p_m, dtype=f),
                            np.ascontiguousarray(info, dtype=f))


@njit(cache=True)
def _distance_kernel(R, p, R_m, p_m, info):  # pragma: no cover - compiled
    n = R.shape[0]
    out = np.empty(n)
    D = np.empty((3, 3))
    q = np.empty(4)
    d = np.empty(6)
    for k in range(n):
        r = R[k]
        for i in range(3):
            for j in range(3):
                D[i, j] = r[0, i] * R_m[0, j] + r[1, i] * R_m[1, j] + r[2, i] * R_m[2, j]
            d[3 + i] = (r[0, i] * (p_m[0] - p[k, 0]) + r[1, i] * (p_m[1] - p[k, 1])
                        + r[2, i] * (p_m[2] - p[k, 2]))
        log_into(D, q, d[:3])
        acc = 0.0
        for i in range(6):
            for j in range(6):
                acc += d[i] * info[i, j] * d[j]
        out[k] = acc
    return out
