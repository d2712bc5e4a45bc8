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
    rows, cols, _ = roi
    rendered = renderer.render(T_camera_object, K, rows, cols)
    measured = depth[rows, cols].astype(float)
    vv, uu = np.meshgrid(np.arange(K.height)[rows], np.arange(K.width)[cols], indexing="ij")
    ray = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones(uu.shape)], axis=-1)
    seen = np.isfinite(measured)
    on_model = np.isfinite(rendered) & seen & ~(measured < rendered - occlusion_margin)
    hit = np.isfinite(rendered)
    P_model = ray[hit] * rendered[hit, None]
    used = on_model[hit]
    P_seen = ray[seen] * measured[seen, None]
    if plane is not None:
        up = _off_plane(P_model, plane, plane_margin, plane_margin_per_m2)
        P_model, used = P_model[up], used[up]
        P_seen = P_seen[_off_plane(P_seen, plane, plane_margin, plane_margin_per_m2)]
    R, p = T_camera_object[:3, :3], T_camera_object[:3, 3]
    q_model = (P_model[used] - p) @ R
    q_seen = (P_seen - p) @ R
    q_seen = q_seen[_near_surface(q_seen, grid, points, normals, tolerance)]
    if q_model.shape[0] < 20 or q_seen.shape[0] < 20:
        return None
    offset = (np.sum(q_seen @ u) - np.sum(q_model @ u)) / P_model.shape[0]
    return OutlineOffset(float(offset), q_seen.shape[0], P_model.shape[0])


def _off_plane(P: np.ndarray, plane: np.ndarray, margin: float, per_m2: float) -> np.ndarray:
    """Points (camera frame) farther above the support plane than its noise margin."""
    return P @ plane[:3] + plane[3] > margin + per_m2 * P[:, 2] ** 2


def _near_surface(q: np.ndarray, grid: ClosestPointGrid, points: np.ndarray, normals: np.ndarray,
                  tolerance: float) -> np.ndarray:
    """Object-frame points within ``tolerance`` [m] of the plane of their nearest model point."""
    cell = np.floor((q - grid.origin) / grid.cell).astype(np.int64)
    shape = np.array(grid.index.shape)
    inside = np.all((cell >= 0) & (cell < shape), axis=1)
    j = np.full(q.shape[0], -1)
    j[inside] = grid.index[cell[inside, 0], cell[inside, 1], cell[inside, 2]]
    near = j >= 0
    k = j[near]
    dist = np.abs(np.einsum("ij,ij->i", q[near] - points[k], normals[k]))
    out = np.zeros(q.shape[0], bool)
    out[np.nonzero(near)[0][dist < tolerance]] = True
    return out
