"""Where the object's outline lies along a translation a point-to-plane fit leaves weak (a long box
whose end faces the camera sees at a grazing angle, or not at all: every visible normal lies across
its length, so sliding along it costs the fit nothing). On one pixel grid over the object's image
region, the model rendered at the pose covers some pixels and the measured surface near the model
covers others; slid by an offset along the weak direction, the measured set is the rendered one
moved by that offset, so the sum of the measured positions along it exceeds the rendered ones' by
the offset times the number of rendered pixels. Pixels an occluder hides and pixels without a
return are left out of both sums alike (a hole inside the outline cancels; the count keeps them),
the support plane's strip out of both sums and the count."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .camera import Intrinsics
from .track_kernels import ClosestPointGrid
from .verify import ModelRenderer


class OutlineOffset(NamedTuple):
    """The offset [m] of the measured outline from the model's along the weak direction, the
    measured pixels and the rendered ones it was computed from (those hidden or without a return
    included)."""

    offset: float
    measured: int
    rendered: int


def outline_offset(renderer: ModelRenderer, grid: ClosestPointGrid, normals: np.ndarray,
                   points: np.ndarray, depth: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
                   u: np.ndarray, tolerance: float, occlusion_margin: float, rays: int,
                   plane: np.ndarray | None, plane_margin: float, plane_margin_per_m2: float
                   ) -> OutlineOffset | None:
    """The offset along the object-frame unit direction u (see the module docstring): measured
    points count when within ``tolerance`` [m] of the model's surface (point to plane, nearest of
    ``points``/``normals`` by ``grid``); a rendered pixel is left out when the measurement there is
    more than ``occlusion_margin`` [m] in front of it or missing; with the support plane (n, d)
    known, points within ``plane_margin`` + ``plane_margin_per_m2`` z^2 [m] of it are left out of
    both. About ``rays`` pixels are used; None when the object is off the image."""
    roi = renderer.roi(T_camera_object, K, rays)
    if roi is None:
        return None
    rows, cols, stride = roi
    rendered = renderer.render(T_camera_object, K, rows, cols)
    measured = np.ascontiguousarray(depth[rows, cols], dtype=np.float64)
    R, p = T_camera_object[:3, :3], T_camera_object[:3, 3]
    known = plane is not None
    seen, n_seen, model, n_model, n_all = _sums(
        measured, np.ascontiguousarray(rendered), rows.start, cols.start, stride, K.fx, K.fy, K.cx, K.cy,
        np.ascontiguousarray(R), np.ascontiguousarray(p), np.ascontiguousarray(u, dtype=np.float64), known,
        np.asarray(plane if known else np.zeros(4), dtype=np.float64), plane_margin, plane_margin_per_m2,
        grid.index, grid.origin, grid.cell, points, normals, tolerance, occlusion_margin)
    if n_model < 20 or n_seen < 20:
        return None
    return OutlineOffset(float((seen - model) / n_all), n_seen, n_all)


@njit(cache=True)
def _sums(measured, rendered, r0, c0, stride, fx, fy, cx, cy, R, p, u, known, plane, pm, pm2, index, lo,
          cell, points, normals, tol, occ):  # pragma: no cover - compiled
    """Over the pixel grid: the sum of u . q (q: object frame) of the measured points near the
    model's surface and their count, the same of the rendered points not hidden and seen, and the
    count of all rendered points; points within the plane margin left out (when ``known``)."""
    seen = 0.0
    model = 0.0
    n_seen = 0
    n_model = 0
    n_all = 0
    nx, ny, nz = index.shape
    q = np.empty(3)
    for i in range(measured.shape[0]):
        for j in range(measured.shape[1]):
            rx = (c0 + j * stride - cx) / fx
            ry = (r0 + i * stride - cy) / fy
            zm = measured[i, j]
            zr = rendered[i, j]
            for which in range(2):
                z = zr if which == 0 else zm
                if not np.isfinite(z):
                    continue
                x, y = rx * z, ry * z
                if known and x * plane[0] + y * plane[1] + z * plane[2] + plane[3] <= pm + pm2 * z * z:
                    continue
                for r in range(3):
                    q[r] = R[0, r] * (x - p[0]) + R[1, r] * (y - p[1]) + R[2, r] * (z - p[2])
                s = q[0] * u[0] + q[1] * u[1] + q[2] * u[2]
                if which == 0:
                    n_all += 1
                    if np.isfinite(zm) and not zm < zr - occ:
                        model += s
                        n_model += 1
                    continue
                ix = int(np.floor((q[0] - lo[0]) / cell))
                iy = int(np.floor((q[1] - lo[1]) / cell))
                iz = int(np.floor((q[2] - lo[2]) / cell))
                if ix < 0 or iy < 0 or iz < 0 or ix >= nx or iy >= ny or iz >= nz:
                    continue
                k = index[ix, iy, iz]
                if k < 0:
                    continue
                d = (normals[k, 0] * (q[0] - points[k, 0]) + normals[k, 1] * (q[1] - points[k, 1])
                     + normals[k, 2] * (q[2] - points[k, 2]))
                if abs(d) < tol:
                    seen += s
                    n_seen += 1
    return seen, n_seen, model, n_model, n_all
