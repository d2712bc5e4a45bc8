"""Which of two poses of one object the depth image prefers, from the depth residuals where their
renders differ.

Two poses of one object (a flip, or the L block's near symmetry: a half turn that swaps its legs,
0.10 and 0.08 m thick) may differ by only 20 mm on a few faces. Far from a Kinect that lies inside
the verifier's agreement tolerance (28 mm at 2.3 m: 2.5 sigma plus half a quantization step), so
counting agreeing pixels cannot tell them apart; the residuals can. On the pixels where the two
renders differ, each pose costs the squared residual in noise standard deviations (axial noise
and quantization of the noise model), clipped at ``clip``; a pose that renders nothing where the
other does explains a return behind the other's surface or on the support plane (the background)
at no cost, and one at the object's depth at the full clipped cost. A return far in front of a
pose's surface is an occluder's (no cost) unless it lies in the object's own segment. The paired
test sum(d) / sqrt(sum(d^2)), d the per-pixel cost difference, says how decisively the data prefer
one pose, whatever the noise's correlation between neighbouring pixels."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .camera import Intrinsics
from .verify import ModelRenderer


def pose_z(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_a: np.ndarray, T_b: np.ndarray,
           plane: np.ndarray | None = None, segment: np.ndarray | None = None, rays: int = 20000,
           clip: float = 3.0) -> float:
    """How decisively the depth image [m] (NaN: no return) prefers T_camera_object ``T_a`` to
    ``T_b`` (positive) or ``T_b`` to ``T_a`` (negative), as a paired z (see the module docstring);
    ``plane`` (n, d): the support plane in the camera frame, ``segment`` (H, W bool): the object's
    own pixels, ``rays``: about how many pixels of the two poses' common image region are compared.
    0 when the renders do not differ anywhere a return was measured."""
    grid = _common_grid([renderer.roi(T_a, K, rays), renderer.roi(T_b, K, rays)], rays)
    if grid is None:
        return 0.0
    seen = _Measured(renderer, depth, K, *grid, plane, segment)
    return seen.z(renderer.render_incidence(T_a, K, *grid), renderer.render_incidence(T_b, K, *grid), clip)


def shape_z(renderer: ModelRenderer, lookalikes: Sequence[ModelRenderer], depth: np.ndarray, K: Intrinsics,
            T_camera_object: np.ndarray, plane: np.ndarray | None = None, segment: np.ndarray | None = None,
            rays: int = 5000, clip: float = 3.0) -> float:
    """How decisively the depth image prefers the best of ``lookalikes`` (other shapes: the model
    20 mm longer or shorter in one dimension) at the pose to ``renderer``'s model at the same pose,
    as the largest paired z of :func:`pose_z`'s test (negative: the model explains the place better
    than every look-alike); arguments as :func:`pose_z`'s, 0 without look-alikes or off the image."""
    rois = [r.roi(T_camera_object, K, rays) for r in (renderer, *lookalikes)]
    grid = _common_grid(rois, rays) if lookalikes else None
    if grid is None:
        return 0.0
    seen = _Measured(renderer, depth, K, *grid, plane, segment)
    model = renderer.render_incidence(T_camera_object, K, *grid)
    return max(seen.z(r.render_incidence(T_camera_object, K, *grid), model, clip) for r in lookalikes)


def _common_grid(rois: Sequence[tuple[slice, slice, int] | None], rays: int) -> tuple[slice, slice] | None:
    """Rows and columns (one stride, about ``rays`` pixels) covering all the image regions ``rois``
    (:meth:`ModelRenderer.roi`; None: off the image)."""
    rois = [r for r in rois if r is not None]
    if not rois:
        return None
    r0, r1 = min(r[0].start for r in rois), max(r[0].stop for r in rois)
    c0, c1 = min(r[1].start for r in rois), max(r[1].stop for r in rois)
    stride = max(1, int(np.ceil(np.sqrt((r1 - r0) * (c1 - c0) / rays))))
    return slice(r0, r1, stride), slice(c0, c1, stride)


class _Measured:
    """The measured depth on a pixel grid, the object's own pixels there and those on the support
    plane (the background), to compare renders with (:meth:`z`)."""

    def __init__(self, renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, rows: slice, cols: slice,
                 plane: np.ndarray | None, segment: np.ndarray | None) -> None:
        self.renderer = renderer
        m = np.asarray(depth[rows, cols], dtype=float)
        self.m = m
        self.own = np.ones(m.shape, dtype=bool) if segment is None else segment[rows, cols]
        self.background = np.zeros(m.shape, dtype=bool)
        if plane is not None:
            vv, uu = np.meshgrid(np.arange(K.height)[rows], np.arange(K.width)[cols], indexing="ij")
            p = np.stack([(uu - K.cx) / K.fx * m, (vv - K.cy) / K.fy * m, m], axis=-1)
            tol = renderer.params.tolerance(np.where(np.isfinite(m), m, 1.0))
            self.background = np.abs(p @ plane[:3] + plane[3]) <= tol

    def z(self, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], clip: float) -> float:
        """The paired z for render ``a`` against render ``b`` (each depth [m], inf where not hit, and
        incidence cosine on the grid): positive when the data prefer ``a``."""
        (ra, ca), (rb, cb) = a, b
        fa, fb = np.isfinite(ra), np.isfinite(rb)
        sa, sb = noise_sigma(self.renderer, ra, ca), noise_sigma(self.renderer, rb, cb)
        gap = np.abs(np.where(fa, ra, 0.0) - np.where(fb, rb, 0.0))
        differ = (fa != fb) | (fa & fb & (gap > 0.5 * np.minimum(sa, sb)))
        sel = differ & np.isfinite(self.m)
        if not sel.any():
            return 0.0
        m, own, background = self.m[sel], self.own[sel], self.background[sel]
        ra, rb, sa, sb, fa, fb = ra[sel], rb[sel], sa[sel], sb[sel], fa[sel], fb[sel]
        cost_a = _cost(m, ra, sa, fa, rb, sb, own, background, clip)
        cost_b = _cost(m, rb, sb, fb, ra, sa, own, background, clip)
        d = cost_b - cost_a
        return float(d.sum() / np.sqrt((d**2).sum() + 1.0))


def noise_sigma(renderer: ModelRenderer, r: np.ndarray, cos: np.ndarray) -> np.ndarray:
    """The noise model's standard deviation [m] of a return at the rendered depth ``r`` and
    incidence cosine ``cos``: axial noise and the 1/z quantization's (step / sqrt(12)); 1 where
    nothing is rendered."""
    n = renderer.params.noise
    z = np.where(np.isfinite(r), r, 1.0)
    theta = np.arccos(np.clip(cos, 0.0, 1.0))
    s = np.sqrt(n.axial_sigma(z, theta) ** 2 + (n.inv_depth_step * z**2) ** 2 / 12.0)
    return np.where(np.isfinite(r), s, 1.0)


def _cost(m: np.ndarray, r: np.ndarray, s: np.ndarray, hit: np.ndarray, r_other: np.ndarray,
          s_other: np.ndarray, own: np.ndarray, background: np.ndarray, clip: float) -> np.ndarray:
    """Per pixel, the clipped squared residual of the measured depth ``m`` for a pose that renders
    ``r`` (noise ``s``) where ``hit``; where it renders nothing, the other pose's render
    (``r_other``, ``s_other``) tells background (behind it, or on the support plane: no cost) from a
    surface at the object's depth (the full cost); returns far in front are an occluder's (no cost)
    unless ``own`` (the object's segment)."""
    e = np.where(hit, (m - r) / s, (m - r_other) / s_other)
    occluder = (e < -clip) & ~own
    full = np.minimum(e**2, clip**2)
    missing = np.where((e > clip) | background, 0.0, clip**2)
    return np.where(occluder, 0.0, np.where(hit, full, missing))
