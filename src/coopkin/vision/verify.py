"""Hypothesis verification against the whole depth image.

A pose hypothesis is rendered (ray casting of the model's mesh, Open3D) over the image region where
the object would appear, and every pixel of that region is compared with the measured depth:

- *agree*: the model's surface is there and the sensor saw it (within the noise tolerance);
- *occluded*: something in front of the model's surface (a pad, an arm): neither for nor against,
  unless it is the hypothesis' own segment less than ``reach`` in front (*bulge*: the object there
  is bigger than the model, e.g. the model fitted inside a longer look-alike), which counts against;
- *see-through*: the sensor saw past where the model says its surface is (free-space violation);
- *missing*: the model's surface is there, within the sensor's range, but the sensor returned
  nothing (weak evidence against);
- *unexplained*: outside the rendered silhouette, a measured point off the support plane, not in
  front of the object and within ``reach`` of the model's surface (the rest of a longer box, a
  flipped box's far end, a bigger look-alike).

The score agree / (agree + see-through + unexplained + bulge + ``missing_weight`` missing) is in [0, 1]
(each rendered pixel agrees when any pixel of its 3 x 3 neighbourhood does: lateral noise); the
visible coverage agree / rendered is the fraction of the surface the camera should see that it did
see. The tolerance follows the Kinect noise model: 2.5 sigma_z + half a quantization step.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import open3d as o3d

from .camera import Intrinsics
from .kinect import KinectNoise
from .model import ObjectModel


class Verdict(NamedTuple):
    """Per-hypothesis evidence (pixel counts at the stride used), the derived score/coverage, and
    the pixels rendered at that pixel stride."""

    score: float
    coverage: float
    agree: int
    see_through: int
    missing: int
    occluded: int
    unexplained: int
    bulge: int = 0
    missing_weight: float = 0.3
    rendered: int = 0
    stride: int = 1

    @property
    def against(self) -> float:
        """The evidence against the hypothesis (the score's denominator less agree) [pixels]."""
        return self.see_through + self.unexplained + self.bulge + self.missing_weight * self.missing

    @property
    def shown(self) -> int:
        """The image's pixels (full resolution) where the model's surface is rendered and nothing
        in front of it hides it."""
        return (self.rendered - self.occluded) * self.stride**2


@dataclass(frozen=True)
class VerifyParams:
    """Noise model for the tolerance, its floor [m], the weight of missing returns, the number of
    rays per hypothesis (the stride adapts), the margin around the object's projection [px], how
    far from the model's surface [m] a measured point it leaves unexplained counts against it, and
    the incidence angle [deg] beyond which a missing return is not evidence against (None: always
    is, and the tolerance ignores the incidence; else it grows with the model surface's incidence
    as the noise model's does; the Kinect model returns nothing beyond 80 deg)."""

    noise: KinectNoise = field(default_factory=KinectNoise)
    min_tolerance: float = 0.008
    missing_weight: float = 0.3
    rays: int = 5000
    margin_px: int = 6
    reach: float = 0.07
    grazing_deg: float | None = None

    def tolerance(self, z: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """Depth agreement tolerance [m] at depth z [m] and incidence angle theta [rad] (0 if not
        given)."""
        n = self.noise
        theta = np.zeros_like(z) if theta is None else theta
        return np.maximum(2.5 * n.axial_sigma(z, theta) + 0.5 * n.inv_depth_step * z**2, self.min_tolerance)


class ModelRenderer:
    """Ray casts an :class:`ObjectModel`'s mesh at any pose for any pinhole camera."""

    def __init__(self, model: ObjectModel, params: VerifyParams | None = None) -> None:
        self.model = model
        self.params = params or VerifyParams()
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(np.asarray(model.vertices, dtype=np.float32))
        mesh.triangle.indices = o3d.core.Tensor(np.asarray(model.triangles, dtype=np.int32))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(mesh)
        c = 0.5 * (model.vertices.max(axis=0) + model.vertices.min(axis=0))
        self.centre = c
        self.radius = float(np.linalg.norm(model.vertices - c, axis=1).max())

    def roi(self, T_camera_object: np.ndarray, K: Intrinsics,
            rays: int | None = None) -> tuple[slice, slice, int] | None:
        """Rows, columns and stride of the image region the object can cover (None if off-image)."""
        c = T_camera_object[:3, :3] @ self.centre + T_camera_object[:3, 3]
        if c[2] <= self.radius + 1e-3:
            return None
        u, v = K.fx * c[0] / c[2] + K.cx, K.fy * c[1] / c[2] + K.cy
        half = self.radius / np.sqrt(c[2] ** 2 - self.radius**2)
        hu, hv = K.fx * half + self.params.margin_px, K.fy * half + self.params.margin_px
        r0, r1 = max(int(v - hv), 0), min(int(v + hv) + 1, K.height)
        c0, c1 = max(int(u - hu), 0), min(int(u + hu) + 1, K.width)
        if r1 <= r0 or c1 <= c0:
            return None
        stride = max(1, int(np.ceil(np.sqrt((r1 - r0) * (c1 - c0) / (rays or self.params.rays)))))
        return slice(r0, r1, stride), slice(c0, c1, stride), stride

    def render(self, T_camera_object: np.ndarray, K: Intrinsics, rows: slice, cols: slice) -> np.ndarray:
        """Model depth [m] on the pixel grid rows x cols (inf where the model is not hit)."""
        return self.render_incidence(T_camera_object, K, rows, cols)[0]

    def render_incidence(self, T_camera_object: np.ndarray, K: Intrinsics, rows: slice,
                         cols: slice) -> tuple[np.ndarray, np.ndarray]:
        """Model depth [m] (inf where not hit) and the cosine of the incidence angle of each ray on
        the model's surface (0 where not hit) on the pixel grid rows x cols."""
        vv, uu = np.meshgrid(np.arange(K.height)[rows], np.arange(K.width)[cols], indexing="ij")
        d = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones(uu.shape)], axis=-1).reshape(-1, 3)
        R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
        rays = np.empty((d.shape[0], 6), dtype=np.float32)
        rays[:, :3] = -R.T @ t
        rays[:, 3:] = d @ R
        ans = self.scene.cast_rays(o3d.core.Tensor(rays))
        hit = ans["t_hit"].numpy()
        n = ans["primitive_normals"].numpy()
        cos = np.abs(np.einsum("ij,ij->i", n, rays[:, 3:])) / np.linalg.norm(rays[:, 3:], axis=1)
        cos = np.where(np.isfinite(hit), cos, 0.0)
        return hit.reshape(uu.shape).astype(float), cos.reshape(uu.shape)


def lookalikes(model: ObjectModel, step: float = 0.02,
               params: VerifyParams | None = None) -> list[ModelRenderer]:
    """Renderers of look-alikes: the model ``step`` [m] longer or shorter along one of its axes,
    stretched from either end or about its middle (18 variants; shrinking stops at 10 mm)."""
    V = np.asarray(model.vertices, dtype=float)
    lo, hi = V.min(axis=0), V.max(axis=0)
    out = []
    for k in range(3):
        ext = hi[k] - lo[k]
        for delta in (step, -step):
            if ext + delta < 0.01:
                continue
            for anchor in (lo[k], hi[k], 0.5 * (lo[k] + hi[k])):
                W = V.copy()
                W[:, k] = anchor + (V[:, k] - anchor) * (ext + delta) / ext
                out.append(ModelRenderer(replace(model, vertices=W), params))
    return out


def verify(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
           plane: np.ndarray | None = None, rays: int | None = None,
           segment: np.ndarray | None = None) -> Verdict:
    """Evidence for ``T_camera_object`` in the depth image; ``plane`` (n, d) with n.p + d = 0 in the
    camera frame (n towards the camera) marks the support plane, whose points explain themselves;
    ``rays`` overrides the number of pixels compared; ``segment`` (H, W bool), the pixels of the
    segment the hypothesis came from, limits the unexplained points to that segment (a separate
    object beside it is not this object's business)."""
    p = renderer.params
    roi = renderer.roi(T_camera_object, K, rays)
    if roi is None:
        return Verdict(0.0, 0.0, 0, 0, 0, 0, 0)
    rows, cols, stride = roi
    r, cos = renderer.render_incidence(T_camera_object, K, rows, cols)
    on = np.isfinite(r)
    n_on = int(on.sum())
    if n_on == 0:
        return Verdict(0.0, 0.0, 0, 0, 0, 0, 0)
    m = depth[rows, cols].astype(float)
    # Each rendered pixel is compared with its 3 x 3 neighbourhood (lateral noise at silhouettes).
    theta = np.arccos(np.clip(cos, 0.0, 1.0)) if p.grazing_deg is not None else None
    tol = p.tolerance(np.where(on, r, 1.0), theta)
    agree, behind, front, any_seen = (np.zeros(r.shape, dtype=bool) for _ in range(4))
    for dy, dx in ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)):
        mk = _shifted(depth, rows, cols, dy, dx)
        ok = np.isfinite(mk)
        diff = np.where(ok, mk - r, 0.0)
        agree |= ok & (np.abs(diff) <= tol)
        front |= ok & (diff < -tol)
        behind |= ok & (diff > tol)
        any_seen |= ok
    agree &= on
    occluded = on & ~agree & front
    see_through = on & ~agree & ~front & behind
    missing = on & ~any_seen & ~_beyond_silhouette(~np.isfinite(m) & ~any_seen, on)
    if p.grazing_deg is not None:  # the sensor returns nothing at grazing incidence: not evidence
        missing &= cos > np.cos(np.radians(p.grazing_deg))
    missing &= (r >= K.z_min) & (r <= K.z_max)  # nor nearer or farther than its range
    bulge = np.zeros(r.shape, dtype=bool)
    if segment is not None:
        own = segment[rows, cols]
        bulge = occluded & own & (np.where(np.isfinite(m), r - m, np.inf) <= p.reach)
        m = np.where(own, m, np.nan)
    unexplained = _unexplained(renderer, m, on, rows, cols, K, T_camera_object, r[on].min(), plane)
    a, v, ms, u, b = (int(agree.sum()), int(see_through.sum()), int(missing.sum()), int(unexplained),
                      int(bulge.sum()))
    den = a + v + u + b + p.missing_weight * ms
    return Verdict(a / den if den > 0 else 0.0, a / n_on, a, v, ms, int(occluded.sum()), u, b,
                   p.missing_weight, n_on, stride)


def segment_mask(points: np.ndarray, K: Intrinsics, spacing: float) -> np.ndarray:
    """Pixels (H, W bool) covered by camera-frame ``points`` sampled ``spacing`` [m] apart."""
    import cv2

    mask = np.zeros((K.height, K.width), dtype=np.uint8)
    if points.shape[0] == 0:
        return mask.astype(bool)
    u, v = K.project(points)
    ok = (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
    mask[v[ok].astype(int), u[ok].astype(int)] = 1
    k = int(np.ceil(spacing * K.fx / float(np.median(points[:, 2])))) * 2 + 1
    return cv2.dilate(mask, np.ones((k, k), np.uint8)).astype(bool)


def _beyond_silhouette(blank: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Pixels of the regions without returns that reach outside the rendered silhouette: something
    nearer than the sensor's range, or beyond it, not a hole in the object's surface."""
    import cv2

    n, labels = cv2.connectedComponents(blank.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros(blank.shape, dtype=bool)
    outside = np.zeros(n, dtype=bool)
    outside[np.unique(labels[blank & ~on])] = True
    outside[0] = False
    return outside[labels]


def _shifted(depth: np.ndarray, rows: slice, cols: slice, dy: int, dx: int) -> np.ndarray:
    """depth on the grid rows x cols moved by (dy, dx) pixels, NaN off the image."""
    h, w = depth.shape
    r = np.clip(np.arange(h)[rows] + dy, 0, h - 1)
    c = np.clip(np.arange(w)[cols] + dx, 0, w - 1)
    return depth[np.ix_(r, c)].astype(float)


def _unexplained(renderer: ModelRenderer, m: np.ndarray, on: np.ndarray, rows: slice, cols: slice,
                 K: Intrinsics, T: np.ndarray, z_near: float, plane: np.ndarray | None) -> int:
    """Measured points the object would have to explain but does not: off the rendered silhouette
    (dilated by one grid cell), not in front of the object, off the support plane and within
    ``reach`` of the model's surface."""
    near = on.copy()
    near[1:] |= on[:-1]
    near[:-1] |= on[1:]
    near[:, 1:] |= near[:, :-1].copy()
    near[:, :-1] |= near[:, 1:].copy()
    cand = ~near & np.isfinite(m)
    if not cand.any():
        return 0
    vv, uu = np.meshgrid(np.arange(K.height)[rows], np.arange(K.width)[cols], indexing="ij")
    z = m[cand]
    pts = np.column_stack([(uu[cand] - K.cx) / K.fx * z, (vv[cand] - K.cy) / K.fy * z, z])
    tol = renderer.params.tolerance(z)
    keep = z >= z_near - tol
    if plane is not None:
        keep &= pts @ plane[:3] + plane[3] > tol
    if not keep.any():
        return 0
    local = (pts[keep] - T[:3, 3]) @ T[:3, :3]
    dist = renderer.scene.compute_distance(o3d.core.Tensor(local.astype(np.float32))).numpy()
    return int((dist <= renderer.params.reach).sum())


def segment_explained(renderer: ModelRenderer, points: np.ndarray, K: Intrinsics,
                      T_camera_object: np.ndarray, plane: np.ndarray | None = None,
                      lateral_px: float = 2.0) -> float:
    """Fraction of a segment's measured points (camera frame, (N, 3)) that the model at the pose
    explains, at the camera's full resolution: a point is explained when the model's surface is
    within the depth tolerance of it along its own ray or along a ray ``lateral_px`` pixels beside
    it (lateral noise at silhouettes), or within ``lateral_px`` pixels' width of it. Points farther
    than ``reach`` from the model's surface are another object's and do not count, nor do those
    less than twice the tolerance above the support ``plane`` (n, d) when given (its noisy points).
    A model fitted inside a bigger look-alike leaves the rest of that segment unexplained; the
    object itself explains its whole segment (1 when none count)."""
    if plane is not None:
        points = points[points @ plane[:3] + plane[3] > 2 * renderer.params.tolerance(points[:, 2])]
    if points.shape[0] == 0:
        return 1.0
    R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
    z = points[:, 2]
    d = points / z[:, None]
    shifts = ((0.0, 0.0), (lateral_px / K.fx, 0.0), (-lateral_px / K.fx, 0.0), (0.0, lateral_px / K.fy),
              (0.0, -lateral_px / K.fy))
    rays = np.empty((len(shifts) * d.shape[0], 6), dtype=np.float32)
    rays[:, :3] = -R.T @ t
    rays[:, 3:] = np.concatenate([(d + [dx, dy, 0.0]) @ R for dx, dy in shifts])
    hit = renderer.scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().reshape(len(shifts), -1)
    tol = renderer.params.tolerance(z)
    local = ((points - t) @ R).astype(np.float32)
    dist = renderer.scene.compute_distance(o3d.core.Tensor(local)).numpy()
    # On a face seen at a grazing angle the noise moves a point along its ray, nearly along the
    # face: it stays within the lateral tolerance of the surface.
    explained = (np.abs(hit - z) <= tol).any(axis=0) | (dist <= lateral_px * z / K.fx)
    counted = (dist <= renderer.params.reach) | explained
    return float(explained.sum() / counted.sum()) if counted.any() else 1.0
