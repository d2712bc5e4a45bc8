"""Particle-filter tracking of a modelled object in depth images.

Particles are poses on SE(3) (rotation matrix + position), perturbed by exponential-map noise and
averaged with quaternion eigen-averaging. The likelihood compares the predicted depth of the
object's visible surface points with the measured depth at their pixels: a point whose pixel shows
something in front of it (a pad, an arm) is occluded and neither helps nor hurts; one whose pixel
shows something behind it counts against the particle. Robust point-to-plane ICP on the pixels
around the predicted mean (then, along a translation the fit leaves weak, the outline of the
object's image: :mod:`coopkin.vision.outline`) is a measurement of the filter: a Gaussian factor
on every particle's weight and the proposal of a few of them (one exactly at it). The particles
carry the estimate (their weighted mean); the motion model carries a velocity and an angular
rate, and with a small motion noise the prior smooths the measurement over frames (on the
recorded frames of the two-arm carry: 1.5 against 2.1 mm median for the proposal-dominated filter
before, ``benchmarks/bench_carry_tracking.py``). With one particle the filter is the ICP tracker
(the ablation). A low fraction of matching points, or a pose the verification of the whole depth
image rejects and a global localization does not confirm, declares the object lost, and the
tracker then re-localizes globally."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..spatial import matrix_to_rotvec, rotvec_to_matrix, transform_inverse
from .camera import DepthFrame, backproject
from .cloud import frame_cloud, to_o3d
from .hypotheses import support_plane
from .localize import Localizer
from .model import ObjectModel, rotation_error_deg
from .outline import outline_offset
from .se3 import mean_rotation, so3_exp, so3_log
from .track_kernels import ClosestPointGrid, depth_log_likelihood, icp_grid, roi_points
from .verified import VerifiedLocalizer
from .verify import ModelRenderer, verify

#: Log-likelihood of a point whose pixel shows nothing there (or outside the image), and of one that
#: is hidden behind an occluder or has no depth (a neutral value close to a good match's).
LL_MISS = -4.5
LL_HIDDEN = -1.0
#: The points of one particle are correlated; their summed log-likelihood is scaled to this many
#: independent measurements.
TEMPERATURE_POINTS = 30.0


@dataclass(frozen=True)
class TrackerParams:
    """Particles, motion noise per frame ([m], [rad]), likelihood widths [m] (depth and occlusion
    margin, both widened where ``sigma_depth_per_m2`` z^2 exceeds ``sigma_depth``), visible points used,
    the ICP measurement (its information: the ICP's Gauss-Newton matrix scaled to ``icp_points``
    independent points with the fit's residual, at least ``icp_noise_floor`` [m], plus the widest
    noise ``icp_sigma_position`` / ``icp_sigma_rotation`` ([m], [rad]) in every direction; a
    particle beyond ``icp_gate`` standard deviations gets the gate's weight, so a wrong fit cannot
    outvote the depth image) and the fraction of particles drawn around it,
    loss threshold (fraction of matching points) and frames before declaring loss; every
    ``verify_every`` frames (every frame for the first ``probation_frames`` after a start or a
    re-localization) the estimate is verified against the whole depth image
    (:func:`coopkin.vision.verify.verify`, ``verify_rays`` pixels) and ``verify_frames`` checks in a
    row scoring below ``verify_score`` (the localizer's score scale) call a global localization
    near it: a pose more than ``distinct_mm`` / ``distinct_deg`` away replaces it (a consistent but
    wrong pose: a flip, an offset, a look-alike), the same pose confirms it and lowers the
    rejection threshold to ``confirm_margin`` below the confirmed score (something touching the
    object, such as the gripper's pads, that the verification cannot explain), none declares it
    lost unless at least ``keep_match`` of the visible model points still match (then the
    localization is asked again after the next ``verify_frames`` failing checks). The ICP is robust
    (a pass within ``refine_coarse``, then within ``refine_distance`` [m]),
    on at most ``refine_points`` measured points, none of them within ``plane_margin`` +
    ``plane_margin_per_m2`` z^2 [m] of the support plane (z: the point's depth [m]). With ``outline``,
    a translation whose ICP information is below ``weak_ratio`` of the strongest is set by the
    outline of the object's image (``outline_rays`` pixels; an offset beyond ``search_range`` [m] is
    not trusted), which adds ``outline_sigma`` [m] of information along it. A score in between and
    ``confident_score`` runs a global localization every ``recheck_every`` checks: a distinct pose
    found "ok" with a higher score replaces the estimate (a look-alike that fits almost as well)."""

    particles: int = 200
    sigma_position: float = 0.001
    sigma_rotation: float = 0.004
    sigma_depth: float = 0.006
    sigma_depth_per_m2: float = 0.0025
    occlusion_margin: float = 0.015
    model_points: int = 120
    velocity_gain: float = 0.3
    icp_sigma_position: float = 0.0015
    icp_sigma_rotation: float = 0.01
    icp_inject: float = 0.05
    icp_points: float = 30.0
    icp_noise_floor: float = 0.001
    icp_gate: float = 4.0
    outline: bool = True
    weak_ratio: float = 0.15
    search_range: float = 0.008
    outline_rays: int = 3000
    outline_sigma: float = 0.001
    refine: bool = True
    refine_iterations: int = 8
    refine_distance: float = 0.012
    refine_coarse: float = 0.025
    plane_margin: float = 0.003
    plane_margin_per_m2: float = 0.0025
    roi_stride: int = 2
    refine_points: int = 2000
    refine_tolerance: float = 2e-5
    lost_fraction: float = 0.35
    keep_match: float = 0.6
    lost_frames: int = 3
    max_speed: float = 0.5
    verify_every: int = 3
    probation_frames: int = 15
    verify_score: float = 0.92
    verify_frames: int = 3
    verify_rays: int = 1500
    confident_score: float = 0.97
    recheck_every: int = 5
    confirm_margin: float = 0.05
    distinct_mm: float = 10.0
    distinct_deg: float = 5.0
    seed: int = 0


class TrackResult(NamedTuple):
    """Per-frame output: status "tracking", "lost" or "relocalized", the pose (None when lost),
    the fraction of visible model points that matched, the processing time [s], and the latest
    verification score in [0, 1] (the localizer's scale; NaN before the first check)."""

    status: str
    T_camera_object: np.ndarray | None
    match_fraction: float
    time_s: float
    score: float = float("nan")


class LocalFix(NamedTuple):
    """A pose re-acquired near the last one seen (the fields the tracker reads of a localization)."""

    status: str
    T_camera_object: np.ndarray
    score: float
    plane: np.ndarray | None


class ParticleTracker:
    """Tracks one :class:`ObjectModel`; call :meth:`update` once per frame. With
    ``use_camera_pose`` False the frames' T_world_camera is not trusted to say which way is up."""

    def __init__(self, model: ObjectModel, localizer: Localizer | VerifiedLocalizer,
                 params: TrackerParams | None = None, use_camera_pose: bool = True) -> None:
        self.model = model
        self.localizer = localizer
        self.params = params or TrackerParams()
        self.rng = np.random.default_rng(self.params.seed)
        self._grid = ClosestPointGrid.build(model.points, max(self.params.refine_distance,
                                                               self.params.refine_coarse))
        self.R: np.ndarray | None = None
        self.p: np.ndarray | None = None
        self.velocity = np.zeros(3)
        self.rate = np.zeros(3)
        self.estimate: np.ndarray | None = None
        self._last_t: float | None = None
        self._last_seen: tuple[np.ndarray, float | None] | None = None
        self._last_pose: tuple[np.ndarray, float] | None = None
        self._bad = 0
        self.renderer = ModelRenderer(model)
        self.use_camera_pose = use_camera_pose
        self.plane: np.ndarray | None = None
        self.score = float("nan")
        self._frames = 0
        self._wrong = 0
        self._reject_below = self.params.verify_score
        self._doubt = 0

    @property
    def lost(self) -> bool:
        """True when the tracker has no pose."""
        return self.estimate is None

    def initialize(self, T_camera_object: np.ndarray, t: float, plane: np.ndarray | None = None) -> None:
        """Start tracking from a known pose; ``plane`` (n, d) is the support plane in the camera
        frame when known (found in the next frame otherwise)."""
        n = self.params.particles
        self.estimate = np.asarray(T_camera_object, dtype=float).copy()
        self.R = np.repeat(self.estimate[None, :3, :3], n, axis=0)
        self.p = np.repeat(self.estimate[None, :3, 3], n, axis=0)
        self.velocity = np.zeros(3)
        self.rate = np.zeros(3)
        self._last_t = t
        self._bad = 0
        self._wrong = 0
        self._reject_below = self.params.verify_score
        self._frames = 0
        if plane is not None:
            self.plane = np.asarray(plane, dtype=float)

    def force_loss(self) -> None:
        """Drop the state (used to test recovery); the last pose seen is kept as a search window."""
        if self.estimate is not None:
            self._last_seen = (self.estimate[:3, 3].copy(), self._last_t)
            # Only a pose in good standing (its last check passed) is worth re-acquiring.
            good = self._wrong == 0 and np.isfinite(self.score)
            self._last_pose = (self.estimate.copy(), self.score) if good else None
        self.estimate = None
        self.R = self.p = None

    def _visible_points(self, T: np.ndarray) -> np.ndarray:
        """Model points facing the camera at pose T, thinned by a coarse z-buffer (object frame)."""
        R, p = T[:3, :3], T[:3, 3]
        pc = self.model.points @ R.T + p
        facing = np.einsum("ij,ij->i", self.model.normals @ R.T, -pc) > 0
        idx = np.nonzero(facing)[0]
        if idx.size == 0:
            return self.model.points[:0]
        pts = pc[idx]
        cell = 0.01
        uv = np.floor(pts[:, :2] / pts[:, 2:3] / (cell / 1.5)).astype(np.int64)
        key = uv[:, 0] * 1_000_003 + uv[:, 1]
        order = np.argsort(pts[:, 2])
        _, first = np.unique(key[order], return_index=True)
        keep = idx[order[first]]
        if keep.size > self.params.model_points:
            keep = self.rng.choice(keep, self.params.model_points, replace=False)
        return self.model.points[keep]

    def _depth_widths(self, z: float) -> tuple[float, float]:
        """The likelihood's depth width and occlusion margin [m] at depth z [m]: depth noise grows
        with depth squared (structured light, stereo), and the widths with it."""
        pr = self.params
        scale = max(1.0, pr.sigma_depth_per_m2 * z * z / pr.sigma_depth)
        return scale * pr.sigma_depth, scale * pr.occlusion_margin

    def _log_likelihood(self, frame: DepthFrame, pts_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-particle log-likelihood (tempered) and match fraction."""
        sigma, margin = self._depth_widths(float(np.mean(self.p[:, 2])))
        ll, match = depth_log_likelihood(frame.depth, frame.intrinsics, self.R, self.p, pts_obj, sigma,
                                         margin, LL_MISS, LL_HIDDEN)
        return ll / (max(pts_obj.shape[0], 1) / TEMPERATURE_POINTS), match

    def _refine(self, frame: DepthFrame, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Robust point-to-plane ICP of the measured points near the object (at most
        ``refine_points`` of them) onto the model, from T: the fitted T_camera_object and its
        information (see :class:`TrackerParams`)."""
        pr = self.params
        widest = np.diag(np.r_[np.full(3, pr.icp_sigma_rotation**-2), np.full(3, pr.icp_sigma_position**-2)])
        if T[2, 3] <= 0:
            return T, widest
        pts = roi_points(frame.depth, frame.intrinsics, T[:3, 3], self.model.radius + 0.02, pr.roi_stride)
        if self.plane is not None and pts.shape[0]:
            # The support plane's own points (within its noise, which grows with depth squared)
            # would be matched to the faces standing on it and pull the fit along them.
            margin = pr.plane_margin + pr.plane_margin_per_m2 * pts[:, 2] ** 2
            pts = pts[pts @ self.plane[:3] + self.plane[3] > margin]
        if pts.shape[0] < 30:
            return T, widest
        if pts.shape[0] > pr.refine_points:
            pts = pts[self.rng.choice(pts.shape[0], pr.refine_points, replace=False)]
        m = self.model
        T_oc = transform_inverse(T)
        if pr.refine_coarse > pr.refine_distance:
            T_oc = icp_grid(pts, self._grid, m.points, m.normals, T_oc, pr.refine_coarse,
                            pr.refine_iterations, pr.refine_coarse / 2, pr.refine_tolerance).T_object_camera
        fit = icp_grid(pts, self._grid, m.points, m.normals, T_oc, pr.refine_distance,
                       pr.refine_iterations, pr.refine_distance / 2, pr.refine_tolerance)
        if not fit.weight > 0:
            return T, widest
        noise2 = max(fit.residual_ms, pr.icp_noise_floor**2)
        info = widest + fit.hessian * (pr.icp_points / fit.weight) / noise2
        return transform_inverse(fit.T_object_camera), info

    def _icp_measurement(self, T_meas: np.ndarray, info: np.ndarray) -> np.ndarray:
        """Draw ``icp_inject`` of the particles from the ICP measurement T_meas (T_camera_object,
        one exactly at it) and return every particle's gated Gaussian log-likelihood under it;
        ``info`` is the measurement's information for a step (rotation vector, translation) applied
        on the left of T_object_camera."""
        pr = self.params
        n = pr.particles
        R_m, p_m = T_meas[:3, :3], T_meas[:3, 3]
        k = max(1, round(pr.icp_inject * n))
        idx = self.rng.choice(n, size=k, replace=False)
        L = np.linalg.cholesky(np.linalg.inv(info))
        d = np.vstack([np.zeros((1, 6)), self.rng.normal(size=(k - 1, 6)) @ L.T])
        # T_object_camera of a drawn particle = [exp(d_rot), d_t] T_object_camera(meas); inverted.
        R_step = so3_exp(d[:, :3])
        R_oc = R_step @ R_m.T
        self.R[idx] = np.swapaxes(R_oc, 1, 2)
        t_oc = -(R_step @ (R_m.T @ p_m)) + d[:, 3:]
        self.p[idx] = -np.einsum("kji,kj->ki", R_oc, t_oc)
        # Each particle's step from the measurement: D = T_object_camera(particle) T_camera_object(meas).
        D_R = np.swapaxes(self.R, 1, 2) @ R_m
        D_t = np.einsum("kji,kj->ki", self.R, p_m - self.p)
        delta = np.hstack([so3_log(D_R), D_t])
        m2 = np.einsum("ki,ij,kj->k", delta, info, delta)
        return np.logaddexp(-0.5 * m2, -0.5 * pr.icp_gate**2)

    def _outline_fix(self, frame: DepthFrame, T: np.ndarray,
                     info: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Along the translation whose information is below ``weak_ratio`` of the strongest, the
        pose is moved to where the measured outline is (:func:`outline_offset`, at most
        ``search_range`` [m]) and the measurement gains ``outline_sigma`` [m] of information along
        it (``info``: rotation vector, translation, object frame)."""
        pr = self.params
        w, V = np.linalg.eigh(info[3:, 3:])
        if w[0] >= pr.weak_ratio * w[-1]:
            return T, info
        u = V[:, 0]
        sigma, margin = self._depth_widths(T[2, 3])
        fix = outline_offset(self.renderer, self._grid, self.model.normals, self.model.points, frame.depth,
                             frame.intrinsics, T, u, 2.5 * sigma, margin, pr.outline_rays, self.plane,
                             pr.plane_margin, pr.plane_margin_per_m2)
        if fix is None or abs(fix.offset) > pr.search_range:
            return T, info
        out = T.copy()
        out[:3, 3] += fix.offset * (T[:3, :3] @ u)
        info = info + np.pad(np.outer(u, u), ((3, 0), (3, 0))) / pr.outline_sigma**2
        return out, info

    def update(self, frame: DepthFrame) -> TrackResult:
        """Process one frame: predict, weight, estimate, refine; re-localize when lost."""
        t0 = time.perf_counter()
        if not np.isfinite(frame.depth).any():
            self._declare_lost()
            return TrackResult("lost", None, 0.0, time.perf_counter() - t0)
        if self.lost:
            loc = self._local_fix(frame) or self._relocalize(frame)
            if loc.status != "ok":
                return TrackResult("lost", None, 0.0, time.perf_counter() - t0, loc.score)
            self.initialize(loc.T_camera_object, frame.t, getattr(loc, "plane", None))
            self.score = loc.score
            return TrackResult("relocalized", self.estimate.copy(), 1.0, time.perf_counter() - t0, loc.score)
        pr = self.params
        dt = frame.t - self._last_t if self._last_t is not None else 0.0
        n = pr.particles
        self.p = self.p + self.velocity * dt + self.rng.normal(scale=pr.sigma_position, size=(n, 3))
        self.R = so3_exp(self.rng.normal(scale=pr.sigma_rotation, size=(n, 3))) @ rotvec_to_matrix(
            self.rate * dt) @ self.R
        ll_icp = np.zeros(n)
        pts = self._visible_points(self.estimate)
        if pr.refine:
            # ICP (and the outline along a weak translation) from the predicted estimate is a
            # measurement of the filter: it weights the particles and proposes some of them; it
            # does not replace them.
            T_prior = np.eye(4)
            T_prior[:3, :3] = rotvec_to_matrix(self.rate * dt) @ self.estimate[:3, :3]
            T_prior[:3, 3] = self.estimate[:3, 3] + self.velocity * dt
            T_meas, info = self._refine(frame, T_prior)
            if pr.outline:
                T_meas, info = self._outline_fix(frame, T_meas, info)
            ll_icp = self._icp_measurement(T_meas, info)
        ll, match = self._log_likelihood(frame, pts)
        ll = ll + ll_icp
        w = np.exp(ll - ll.max())
        w /= w.sum()
        T = np.eye(4)
        T[:3, :3] = mean_rotation(self.R, w)
        T[:3, 3] = w @ self.p
        best_match = float(w @ match)
        idx = self.rng.choice(n, size=n, p=w)
        self.R, self.p = self.R[idx], self.p[idx]
        if dt > 0:
            a = pr.velocity_gain
            self.velocity = (1 - a) * self.velocity + a * (T[:3, 3] - self.estimate[:3, 3]) / dt
            self.rate = (1 - a) * self.rate + a * matrix_to_rotvec(T[:3, :3] @ self.estimate[:3, :3].T) / dt
        self.estimate = T
        self._last_t = frame.t
        self._bad = self._bad + 1 if best_match < pr.lost_fraction else 0
        self._frames += 1
        if pr.verify_every > 0 and (self._frames <= pr.probation_frames
                                    or self._frames % pr.verify_every == 0):
            better = self._check(frame)
            if better is not None:
                self.initialize(better.T_camera_object, frame.t, better.plane)
                self.score = better.score
                return TrackResult("relocalized", self.estimate.copy(), best_match, time.perf_counter() - t0,
                                   self.score)
        if self._wrong >= pr.verify_frames:
            # A pose the depth image keeps rejecting: a global localization near it decides. A
            # distinct pose replaces it; the same pose confirms it (something the verification
            # cannot explain touches the object, e.g. the gripper's pads) and the rejection
            # threshold drops below the confirmed score; no pose at all declares it lost.
            self._last_seen = (T[:3, 3].copy(), frame.t)
            loc = self._relocalize(frame)
            if loc.status == "ok" and self._distinct(loc.T_camera_object, T):
                # A pose out of reach since the last frame replaces one the model still matches
                # only in the distance: it is a look-alike, not a correction (e.g. the object is
                # going behind an occluder and its check scores drop).
                near = np.linalg.norm(loc.T_camera_object[:3, 3] - T[:3, 3]) <= self._reach(0.0)
                if near or best_match < pr.keep_match:
                    self.initialize(loc.T_camera_object, frame.t, getattr(loc, "plane", None))
                    self.score = loc.score
                    return TrackResult("relocalized", self.estimate.copy(), best_match,
                                       time.perf_counter() - t0, self.score)
                self._wrong = 0
            elif loc.status == "ok":
                self._wrong = 0
                self._reject_below = min(pr.verify_score, self.score - pr.confirm_margin)
            elif best_match >= pr.keep_match:
                self._wrong = 0  # nothing better found and the model still matches: asked again later
            else:
                self._bad = pr.lost_frames
        if self._bad >= pr.lost_frames:
            self._declare_lost()
            return TrackResult("lost", None, best_match, time.perf_counter() - t0, self.score)
        return TrackResult("tracking", T.copy(), best_match, time.perf_counter() - t0, self.score)

    def _distinct(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether two poses are different answers (beyond ``distinct_mm`` / ``distinct_deg``,
        modulo the model's symmetry)."""
        dp = 1e3 * float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
        dr = rotation_error_deg(a[:3, :3], b[:3, :3], self.model.symmetries)
        return dp > self.params.distinct_mm or dr > self.params.distinct_deg

    def _check(self, frame: DepthFrame):
        """Verify the estimate against the whole depth image (support plane found once); in doubt,
        return a better global localization if there is one."""
        self._find_plane(frame)
        v = verify(self.renderer, frame.depth, frame.intrinsics, self.estimate, self.plane,
                   self.params.verify_rays)
        self.score = v.score
        pr = self.params
        self._wrong = self._wrong + 1 if v.score < self._reject_below else 0
        if self._wrong or v.score >= pr.confident_score or not isinstance(self.localizer, VerifiedLocalizer):
            self._doubt = 0
            return None
        self._doubt += 1
        if self._doubt % pr.recheck_every:
            return None
        loc = self.localizer.localize(frame, use_pose=self.use_camera_pose)
        if loc.status == "ok" and loc.score > v.score and self._distinct(loc.T_camera_object, self.estimate):
            return loc
        return None

    def _find_plane(self, frame: DepthFrame) -> None:
        """Find the support plane in ``frame`` unless it is known."""
        if self.plane is None:
            pcd = to_o3d(backproject(frame.depth, frame.intrinsics, stride=4)).voxel_down_sample(0.01)
            self.plane = support_plane(pcd, 0.015, self._up(frame))[0]

    def _local_fix(self, frame: DepthFrame) -> LocalFix | None:
        """The cheap hypothesis tried before a global localization once the object is lost: the
        last pose seen while its checks passed, refined by ICP on this frame, if the whole depth
        image verifies it as well as it did then (score at least ``verify_score``, or
        ``confirm_margin`` below its last score when that was lower: far or touched objects)."""
        if self._last_pose is None:
            return None
        T_last, last_score = self._last_pose
        pr = self.params
        self._find_plane(frame)
        T, _ = self._refine(frame, T_last)
        v = verify(self.renderer, frame.depth, frame.intrinsics, T, self.plane, pr.verify_rays)
        ok = v.score >= min(pr.verify_score, last_score - pr.confirm_margin)
        return LocalFix("ok", T, v.score, self.plane) if ok else None

    def _relocalize(self, frame: DepthFrame):
        """Global localization, first inside a window around where the object was last seen (it can
        have moved at most ``max_speed`` since), then, if that fails, in the whole frame."""
        if self._last_seen is not None and self._last_seen[1] is not None:
            c, t_seen = self._last_seen
            radius = self._reach(frame.t - t_seen)
            if isinstance(self.localizer, VerifiedLocalizer):
                rays = frame.intrinsics.ray_directions() * frame.depth[..., None]
                mask = np.linalg.norm(rays - c, axis=-1) < radius + 0.1
                loc = self.localizer.localize_depth(frame.depth, frame.intrinsics, self._up(frame), mask)
            else:
                pts = frame_cloud(frame, self.localizer.cloud)
                near = pts[np.linalg.norm(pts - c, axis=1) < radius]
                loc = self.localizer.localize_points(near, up=self._up(frame))
            if loc.status == "ok":
                return loc
        if isinstance(self.localizer, VerifiedLocalizer):
            return self.localizer.localize(frame, use_pose=self.use_camera_pose)
        return self.localizer.localize(frame)

    def _reach(self, dt: float) -> float:
        """How far [m] the object's origin can be from where it was seen ``dt`` [s] ago (its
        radius, a margin and ``max_speed``): the window of a re-localization near it."""
        return self.model.radius + 0.03 + self.params.max_speed * max(dt, 0.0)

    def _up(self, frame: DepthFrame) -> np.ndarray | None:
        """The world's vertical in the camera frame, when the camera pose is trusted."""
        return frame.T_world_camera[2, :3] if self.use_camera_pose else None

    def _declare_lost(self) -> None:
        self.force_loss()
        self._bad = 0
