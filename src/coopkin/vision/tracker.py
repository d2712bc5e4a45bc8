"""Particle-filter tracking of a modelled object in depth images.

Particles are poses on SE(3) (rotation matrix + position), perturbed by exponential-map noise and
averaged with quaternion eigen-averaging. The likelihood compares the predicted depth of the
object's visible surface points with the measured depth at their pixels: a point whose pixel shows
something in front of it (a pad, an arm) is occluded and neither helps nor hurts; one whose pixel
shows something behind it counts against the particle. Robust point-to-plane ICP on the pixels
around the predicted mean (then, along a translation the fit leaves weak, the outline of the
object's image; both in :mod:`coopkin.vision.track_measure`) is a measurement of the filter: a
Gaussian factor on every particle's weight and the proposal of a few of them (one exactly at it).
The particles carry the estimate (their weighted mean); the motion model carries a velocity and an
angular rate, and with a small motion noise the prior smooths the measurement over frames (on the
recorded frames of the two-arm carry: 1.5 against 2.1 mm median for the proposal-dominated filter
before, ``benchmarks/bench_carry_tracking.py``). With one particle the filter is the ICP tracker
(the ablation). A low fraction of matching points, or a pose the verification of the whole depth
image rejects and a global localization does not confirm, declares the object lost, and the
tracker then re-localizes globally."""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from .camera import DepthFrame, backproject
from .cloud import frame_cloud, to_o3d
from .hypotheses import support_plane
from .localize import Localizer
from .model import ObjectModel, rotation_error_deg
from .se3 import mean_rotation, so3_exp, so3_log
from .track_measure import FrameMeasurement
from .track_params import TrackerParams
from .track_rivals import Rival, RivalTurns, explained, settled, slid
from .verified import VerifiedLocalizer
from .verify import verify

__all__ = ["LocalFix", "ParticleTracker", "TrackResult", "TrackerParams"]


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
        self.measure = FrameMeasurement(model, self.params, self.rng)
        self.renderer = self.measure.renderer
        self.rivals = RivalTurns(self.measure)
        self.R: np.ndarray | None = None
        self.p: np.ndarray | None = None
        self.velocity = np.zeros(3)
        self.rate = np.zeros(3)
        self.estimate: np.ndarray | None = None
        self._last_t: float | None = None
        self._last_seen: tuple[np.ndarray, float | None] | None = None
        self._last_pose: tuple[np.ndarray, float] | None = None
        self._bad = 0
        self.use_camera_pose = use_camera_pose
        self.plane: np.ndarray | None = None
        self.score = float("nan")
        self._frames = 0
        self._wrong = 0
        self._reject_below = self.params.verify_score
        self._doubt = 0
        self._weak: np.ndarray | None = None
        self._resting = False
        self._measured: np.ndarray | None = None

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
        self._resting = False
        self._measured: np.ndarray | None = None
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
        R_rate = so3_exp((self.rate * dt)[None])[0]
        self.R = so3_exp(self.rng.normal(scale=pr.sigma_rotation, size=(n, 3))) @ R_rate @ self.R
        ll_icp = np.zeros(n)
        pts = self.measure.visible_points(self.estimate)
        if pr.refine:
            # ICP (and the outline along a weak translation) from the predicted estimate is a
            # measurement of the filter: it weights the particles and proposes some of them; it
            # does not replace them.
            T_prior = np.eye(4)
            T_prior[:3, :3] = R_rate @ self.estimate[:3, :3]
            T_prior[:3, 3] = self.estimate[:3, 3] + self.velocity * dt
            T_meas, info = self.measure.refine(frame, T_prior, self.plane)
            self._weak = self.measure.weak_direction(info)
            if pr.outline:
                T_meas, info = self.measure.outline_fix(frame, T_meas, info, self.plane)
            self._measured = T_meas
            if self._resting:
                T_rest, tilt, height = settled(T_meas, self.model.points, self.plane)
                if self._may_rest(tilt, height):
                    T_meas = T_rest
            ll_icp = self.measure.inject(self.R, self.p, T_meas, info)
        ll, match = self.measure.log_likelihood(frame, self.R, self.p, pts)
        ll = ll + ll_icp
        w = np.exp(ll - ll.max())
        w /= w.sum()
        T = np.eye(4)
        T[:3, :3] = mean_rotation(self.R, w)
        T[:3, 3] = w @ self.p
        best_match = float(w @ match)
        # Multinomial resampling: the draws rng.choice(n, n, p=w) makes, without its checks of w.
        cdf = np.cumsum(w)
        idx = np.searchsorted(cdf / cdf[-1], self.rng.random(n), side="right")
        self.R, self.p = self.R[idx], self.p[idx]
        if dt > 0:
            a = pr.velocity_gain
            self.velocity = (1 - a) * self.velocity + a * (T[:3, 3] - self.estimate[:3, 3]) / dt
            self.rate = (1 - a) * self.rate + a * so3_log((T[:3, :3] @ self.estimate[:3, :3].T)[None])[0] / dt
        if self._resting:
            T = self._rest(T)
        self.estimate = T
        self._last_t = frame.t
        self._bad = self._bad + 1 if best_match < pr.lost_fraction else 0
        self._frames += 1
        if pr.verify_every > 0 and (self._frames <= pr.probation_frames
                                    or self._frames % pr.verify_every == 0):
            better = self._check(frame, best_match)
            T = self.estimate  # a rejected estimate may have slid along its weak translation
            if better is not None:
                self.initialize(better.T_camera_object, frame.t, better.plane)
                self.score = better.score
                return TrackResult("relocalized", self.estimate.copy(), best_match, time.perf_counter() - t0,
                                   self.score)
        if pr.explain_every > 0 and (self._frames - 1) % pr.explain_every == 0:
            turned = self._turned(frame)
            if turned is not None:
                self.initialize(turned.T_camera_object, frame.t)
                self.score = turned.score
                return TrackResult("relocalized", self.estimate.copy(), best_match, time.perf_counter() - t0,
                                   self.score)
        if pr.settle_every > 0 and self.plane is not None and self._frames % pr.settle_every == 0:
            T = self._settle(frame)
        if self._wrong >= pr.verify_frames:
            # A pose the depth image keeps rejecting: a global localization near it decides. A
            # distinct pose replaces it; the same pose confirms it (something the verification
            # cannot explain touches the object, e.g. the gripper's pads) and the rejection
            # threshold drops below the confirmed score; no pose at all declares it lost.
            self._last_seen = (T[:3, 3].copy(), frame.t)
            loc = self._relocalize(frame)
            if loc.status == "ok" and self._distinct(loc.T_camera_object, T):
                if self._may_replace(loc.T_camera_object, best_match):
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

    def _may_replace(self, T_new: np.ndarray, match: float) -> bool:
        """Whether a pose found elsewhere may replace the estimate: within reach since the last
        frame, or the model no longer matches at the estimate (fraction ``match`` below
        ``keep_match``). A pose out of reach replacing one the model still matches is a look-alike,
        not a correction (e.g. the object going behind an occluder, its check scores dropping)."""
        near = np.linalg.norm(T_new[:3, 3] - self.estimate[:3, 3]) <= self._reach(0.0)
        return bool(near or match < self.params.keep_match)

    def _check(self, frame: DepthFrame, match: float):
        """Verify the estimate against the whole depth image (support plane found once); in doubt,
        return a better global localization if there is one that may replace it (after the
        probation frames, :meth:`_may_replace`; ``match``: the frame's match fraction)."""
        self._find_plane(frame)
        v = verify(self.renderer, frame.depth, frame.intrinsics, self.estimate, self.plane,
                   self.params.verify_rays)
        pr = self.params
        if v.score < self._reject_below and self._weak is not None and pr.slide_offsets:
            v = self._slide(frame, v)
        self.score = v.score
        self._wrong = self._wrong + 1 if v.score < self._reject_below else 0
        if self._wrong or v.score >= pr.confident_score or not isinstance(self.localizer, VerifiedLocalizer):
            self._doubt = 0
            return None
        self._doubt += 1
        if self._doubt % pr.recheck_every:
            return None
        loc = self.localizer.localize(frame, use_pose=self.use_camera_pose)
        # Within the probation frames the estimate is not yet confirmed (a start given from outside
        # may be on a look-alike anywhere): any better pose replaces it.
        anywhere = self._frames <= pr.probation_frames
        if (loc.status == "ok" and loc.score > v.score and self._distinct(loc.T_camera_object, self.estimate)
                and (anywhere or self._may_replace(loc.T_camera_object, match))):
            return loc
        return None

    def _slide(self, frame: DepthFrame, v):
        """A rejected estimate moved along the translation the ICP leaves weakest, when that
        verifies better by ``slide_gain`` (the particles move with it); the verdict that stands."""
        pr = self.params
        best = slid(self.measure, frame, self.estimate, self._weak, pr.slide_offsets, self.plane)
        if best.score < v.score + pr.slide_gain:
            return v
        self.p = self.p + (best.T_camera_object[:3, 3] - self.estimate[:3, 3])
        self.estimate = best.T_camera_object
        return v._replace(score=best.score)

    def _settle(self, frame: DepthFrame) -> np.ndarray:
        """The estimate set resting on the support plane (:func:`settled`), the particles with it,
        when it is near resting (:meth:`_may_rest`) and the resting pose verifies at least as well
        with ``settle_rays`` pixels as the frame's free measurement (ICP and outline, not set
        resting: a box being lifted ends the resting); the frames up to the next check rest too.
        The estimate that stands."""
        pr = self.params
        T, tilt, height = settled(self.estimate, self.model.points, self.plane)
        self._resting = False
        if not self._may_rest(tilt, height):
            return self.estimate

        def score(X: np.ndarray) -> float:
            return verify(self.renderer, frame.depth, frame.intrinsics, X, self.plane, pr.settle_rays).score
        free = self.estimate if self._measured is None else self._measured
        if score(T) < score(free):
            return self.estimate
        self._resting = True
        self.estimate = self._move(self.estimate, T)
        return self.estimate

    def _rest(self, T: np.ndarray) -> np.ndarray:
        """The pose T set resting on the support plane, the particles moved with it, when it is
        near resting there (:meth:`_may_rest`); T itself otherwise."""
        T_rest, tilt, height = settled(T, self.model.points, self.plane)
        return self._move(T, T_rest) if self._may_rest(tilt, height) else T

    def _move(self, T: np.ndarray, T_to: np.ndarray) -> np.ndarray:
        """T_to, the particles moved with the change from the pose T to it."""
        D = T_to @ np.linalg.inv(T)
        self.R = D[:3, :3] @ self.R
        self.p = self.p @ D[:3, :3].T + D[:3, 3]
        return T_to

    def _may_rest(self, tilt: float, height: float) -> bool:
        """Whether a pose ``tilt`` [rad] and ``height`` [m] from resting on the plane is near it."""
        return bool(np.degrees(tilt) <= self.params.settle_deg and abs(height) <= self.params.settle_height)

    def _turned(self, frame: DepthFrame) -> Rival | None:
        """A turn of the model that explains the measured points near the estimate decisively
        better than the estimate does (see :class:`TrackerParams`), or None."""
        pr = self.params
        e = explained(self.measure, frame, self.estimate, self.plane)
        if e >= pr.min_explained:
            return None
        rival = self.rivals.best(frame, self.estimate, self.plane)
        if rival is None or rival.explained < max(pr.min_explained, e + pr.rival_gain):
            return None
        return rival if rival.score >= self._reject_below else None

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
        T, _ = self.measure.refine(frame, T_last, self.plane)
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
