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
one pose, whatever the noise's correlation between neighbouring pixels: :func:`shape_z` (a
look-alike at one pose).

That test caps at sqrt(pixels), and the half turn's 20 mm far away differ mostly on a silhouette a
few pixels wide, whose edge the Kinect's lateral jitter blurs: 4-6 sigma for a right pose (seeds 7,
42, 282 ...). :func:`pose_z` (two poses of the model) weighs each pixel by its likelihood instead,
the jitter, the support plane beside the object and occluders in the noise model (:func:`_loglik`):
a surface put where the data see the table is free space violated, tens of nats over a strip."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.special import erf

from .camera import Intrinsics
from .verify import ModelRenderer


def pose_z(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_a: np.ndarray, T_b: np.ndarray,
           plane: np.ndarray | None = None, rays: int = 20000, outlier: float = 0.05,
           min_gap: float = 1.0) -> float:
    """How decisively the depth image [m] (NaN: no return) prefers T_camera_object ``T_a`` to
    ``T_b`` (positive) or ``T_b`` to ``T_a`` (negative): the log-likelihood ratio of the two poses
    (:func:`_loglik`) on about ``rays`` pixels of their common image region, those within the
    lateral jitter's reach of a pixel where the two expect depths ``min_gap`` noise standard
    deviations apart or more (the model's surface, else the support plane ``plane`` (n, d) in the
    camera frame, else nothing), as the signed z = sqrt(2 |log ratio|). Elsewhere the two refined
    poses differ by less than the noise and their small, correlated misfits would add up to
    evidence that is not there. 0 when the two expect the same everywhere a return was measured."""
    if not (0.0 < outlier < 1.0 and min_gap >= 0.0):
        raise ValueError(f"pose_z: outlier must lie in (0, 1) and min_gap not be negative, "
                         f"got {outlier}, {min_gap}")
    grid = _common_grid([renderer.roi(T_a, K, rays), renderer.roi(T_b, K, rays)], rays)
    if grid is None:
        return 0.0
    rows, cols = grid
    reach = LATERAL_REACH_PX
    window = (slice(max(rows.start - reach, 0), min(rows.stop + reach, K.height)),
              slice(max(cols.start - reach, 0), min(cols.stop + reach, K.width)))
    (ca, sa), (cb, sb) = (_expected(renderer, K, T, window, plane) for T in (T_a, T_b))
    gap = np.abs(np.where(np.isfinite(ca), ca, 0.0) - np.where(np.isfinite(cb), cb, 0.0))
    differ = (np.isfinite(ca) != np.isfinite(cb)) | (gap >= min_gap * np.minimum(sa, sb))
    near = maximum_filter(differ, size=2 * reach + 1)
    vv, uu = np.meshgrid(np.arange(K.height)[rows], np.arange(K.width)[cols], indexing="ij")
    m = np.asarray(depth[rows, cols], dtype=float)
    sel = np.isfinite(m) & near[vv - window[0].start, uu - window[1].start]
    if not sel.any():
        return 0.0
    vi, ui, m = vv[sel] - window[0].start, uu[sel] - window[1].start, m[sel]
    llr = float(np.sum(_loglik(renderer, m, vi, ui, ca, sa, outlier)
                       - _loglik(renderer, m, vi, ui, cb, sb, outlier)))
    return float(np.sign(llr) * np.sqrt(2.0 * abs(llr)))


def _expected(renderer: ModelRenderer, K: Intrinsics, T_camera_object: np.ndarray,
              window: tuple[slice, slice], plane: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """On the full-resolution ``window`` (rows, columns) of the image, the depth [m] a pixel sees
    with the object at ``T_camera_object`` (its surface, else the support plane ``plane`` where a
    Kinect returns it, else inf) and that return's noise standard deviation [m] (:func:`noise_sigma`)."""
    r, cos = renderer.render_incidence(T_camera_object, K, *window)
    if plane is not None:  # beside the object the ray meets the plane (its depth along the optical axis)
        vv, uu = np.meshgrid(np.arange(K.height)[window[0]], np.arange(K.width)[window[1]], indexing="ij")
        ray = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones(uu.shape)], axis=-1)
        along = ray @ plane[:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -plane[3] / along
        cos_plane = np.abs(along) / np.linalg.norm(ray, axis=-1)
        returned = (t > 0) & (cos_plane >= np.cos(np.radians(renderer.params.noise.max_incidence_deg)))
        hit = np.isfinite(r)
        r, cos = np.where(hit, r, np.where(returned, t, np.inf)), np.where(hit, cos, cos_plane)
    return r, noise_sigma(renderer, r, cos)


def _loglik(renderer: ModelRenderer, m: np.ndarray, vi: np.ndarray, ui: np.ndarray, expected: np.ndarray,
            sigma: np.ndarray, outlier: float) -> np.ndarray:
    """Per measured depth ``m`` [m] at the pixels (``vi``, ``ui``) of the window of ``expected`` and
    ``sigma`` (:func:`_expected`), its log-likelihood under the noise model: the Kinect takes each
    pixel's depth from a neighbour (lateral noise, its spread at normal incidence, at most
    ``LATERAL_REACH_PX``) and adds axial noise and quantization, so a return is a mixture over the
    neighbours of a normal about what each expects; with weight ``outlier`` it is anything else (an
    occluder, another object: uniform over the sensor's range). A surface where the data see the
    table behind it (a free-space violation), or the table where they see the object, thus costs
    about log(1 / outlier) and more; a pixel by a silhouette that the jitter explains either way
    tells little."""
    reach = LATERAL_REACH_PX
    k = np.arange(-reach, reach + 1)
    w = _rounded_normal(k, float(renderer.params.noise.lateral_sigma_px(np.zeros(1))[0]))
    h, wd = expected.shape
    like = np.zeros(m.shape)
    for dy, wy in zip(k, w, strict=True):
        ii = np.clip(vi + dy, 0, h - 1)
        for dx, wx in zip(k, w, strict=True):
            jj = np.clip(ui + dx, 0, wd - 1)
            c, s = expected[ii, jj], sigma[ii, jj]
            e = (m - np.where(np.isfinite(c), c, np.inf)) / s
            like += wy * wx * np.exp(-0.5 * e**2) / (np.sqrt(2 * np.pi) * s)
    return np.log((1.0 - outlier) * like + outlier / SENSOR_RANGE_M)


#: The farthest lateral jitter of a return [px] the likelihood sums over: the Kinect model's
#: 0.8 px standard deviation rounded to whole pixels reaches 3 px with probability 0.2 %.
LATERAL_REACH_PX = 2
#: The depth range [m] over which a return not from the object or the plane (an occluder, another
#: object) is spread uniformly (Kinect v1: about 0.5-3.5 m).
SENSOR_RANGE_M = 3.0


def _rounded_normal(k: np.ndarray, sigma: float) -> np.ndarray:
    """P(round(N(0, sigma)) = k) for the integers ``k``, renormalized over them."""
    edges = np.asarray(k, dtype=float)[:, None] + np.array([-0.5, 0.5])
    cdf = 0.5 * (1.0 + erf(edges / (sigma * np.sqrt(2.0))))
    w = cdf[:, 1] - cdf[:, 0]
    return w / w.sum()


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
