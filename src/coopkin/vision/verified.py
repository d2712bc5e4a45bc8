"""Global localization that does not call a wrong pose right.

Every plausible cluster standing on the support plane gets one hypothesis per discrete orientation
of the model (:mod:`coopkin.vision.hypotheses`), each refined by point-to-plane ICP on its cluster and
then verified against the whole depth image (:mod:`coopkin.vision.verify`). The best hypothesis is
reported ``ok`` only when its score and visible coverage pass thresholds calibrated on scenes that
are not used for reporting (``benchmarks/bench_localization.py --calibrate``), and when no distinct
hypothesis (another place, or an orientation that is not a symmetry) comes within the ambiguity
margin — then the status is ``ambiguous`` and no pose is given — unless the data prefer the best
decisively: re-verified densely, the rival has more pixels against it than the best by a
calibrated number of Poisson standard deviations (:func:`paired_z`; a stricter bound for a rival
on another cluster, which may be an identical twin whose fit is poorer)."""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import open3d as o3d

from ..spatial import transform_inverse
from .camera import DepthFrame, Intrinsics, backproject
from .cloud import to_o3d
from .hypotheses import distinct_turns, footprint, level, resting_poses, support_plane
from .model import ObjectModel, rotation_error_deg
from .verify import ModelRenderer, Verdict, VerifyParams, lookalikes, segment_explained, segment_mask, verify

_REG = o3d.pipelines.registration
STATUSES = ("ok", "ambiguous", "object not found", "empty frame")


class Hypothesis(NamedTuple):
    """A refined pose, its verdict, the cluster it came from, that cluster's pixels and the
    fraction of the cluster's points the pose explains (:func:`segment_explained`)."""

    T_camera_object: np.ndarray
    verdict: Verdict
    cluster: int
    segment: np.ndarray
    explained: float = 1.0


class Verified(NamedTuple):
    """Outcome: ``status`` (one of :data:`STATUSES`), the pose only when ok, the best score and
    coverage, the best distinct rival's score, the time [s], hypotheses verified, the support
    plane (n, d) in the camera frame when one was found, the best hypothesis, how decisively the
    data prefer it to that rival (:func:`paired_z`; 0 when there is none) and whether the rival
    came from the same cluster (another pose of that object) rather than from elsewhere."""

    status: str
    T_camera_object: np.ndarray | None
    score: float
    coverage: float
    rival_score: float
    time_s: float
    candidates: int
    plane: np.ndarray | None
    best: Hypothesis | None = None
    rival_z: float = 0.0
    rival_same: bool = False
    rival_rate_z: float = 0.0


@dataclass(frozen=True)
class VerifiedParams:
    """Segmentation (pixel stride, voxel [m], plane and cluster distances [m]), hypothesis effort
    (``max_segments`` segments prescored, the ``max_clusters`` best refined; the end-anchored starts
    of the ``anchor_segments`` best segments' ``anchor_turns`` best turns; the radius [m] of the
    normals that give the side faces' yaw),
    whether the object rests on the support plane (its lowest point within the noise tolerance of
    it, as before a grasp), the look-alike test (up to ``lookalike_checks`` hypotheses, best first
    until the best and its best distinct rival pass, are dropped when a model ``lookalike_step`` [m]
    longer or shorter in one dimension scores better by ``lookalike_margin`` with decisively less
    evidence against it, ``lookalike_z``: that is another object), and the decision thresholds
    (score, coverage, ambiguity margin, the score above which a distinct rival makes any answer
    ambiguous, and the paired evidence (``paired_rays`` pixels) that overrules a close rival on the
    same cluster or elsewhere), calibrated on held-out seeds."""

    stride: int = 2
    voxel: float = 0.006
    plane_distance: float = 0.012
    cluster_eps: float = 0.02
    cluster_min_points: int = 15
    max_clusters: int = 8
    max_segments: int = 12
    split_eps: float = 0.012
    max_unions: int = 4
    slack: float = 0.03
    prescore_keep: int = 3
    anchor_segments: int = 4
    anchor_turns: int = 3
    normal_radius: float = 0.025
    #: A pose with most of the model beyond the image border fits the little it shows whatever it
    #: is (a look-alike's corner scored 1.000 on seeds 46, 93): no hypothesis.
    min_in_view: float = 0.5
    prescore_rays: int = 1000
    icp_iterations: int = 20
    resting: bool = True
    #: Calibrated on seeds 10000-10099 (benchmarks/bench_localization.py --rescore ... --calibrate):
    #: the most right answers (91 %) at the fewest false ok (1, a twin whose own pose was not found;
    #: no setting avoids it); no floor, and a rival elsewhere never overrules (1e9).
    ok_score: float = 0.965
    min_coverage: float = 0.2
    ambiguity_margin: float = 0.05
    rival_floor: float = 1.01
    decisive_z: float = 6.0
    decisive_z_elsewhere: float = 1e9
    paired_rays: int = 20000
    lookalike_step: float = 0.02
    lookalike_margin: float = 0.01
    lookalike_z: float = 3.0
    lookalike_checks: int = 8
    lookalike_window: float = 0.15
    #: The least fraction of its cluster's points a hypothesis must explain (below it: part of a
    #: bigger object, or a wrong pose); the right poses on seeds 10000-10035 explained >= 0.983.
    min_explained: float = 0.975
    distinct_mm: float = 10.0
    distinct_deg: float = 5.0
    verify: VerifyParams = field(default_factory=lambda: VerifyParams(grazing_deg=75.0))


def paired_z(best: Verdict, rival: Verdict) -> float:
    """How many standard deviations (Poisson) the rival's evidence against exceeds the best's, both
    verified densely: two poses of one object (a flip, a near symmetry) differ in the pixels where
    one of them is contradicted."""
    return (rival.against - best.against) / float(np.sqrt(rival.against + best.against + 1.0))


def rate_z(best: Verdict, rival: Verdict) -> float:
    """How many standard deviations the rival's rate of evidence against (per compared pixel)
    exceeds the best's (two-proportion test): an object elsewhere seen with more pixels, as a
    twin may be, has more pixels against it at the same rate."""
    n1, n2 = best.agree + best.against, rival.agree + rival.against
    if n1 <= 0 or n2 <= 0:
        return 0.0
    pooled = (best.against + rival.against) / (n1 + n2)
    se = np.sqrt(max(pooled * (1 - pooled), 1e-12) * (1 / n1 + 1 / n2))
    return float((rival.against / n2 - best.against / n1) / se)


def decide(score: float, coverage: float, rival: float, params: VerifiedParams, rival_z: float = 0.0,
           rival_same: bool = False, rival_rate_z: float = 0.0) -> str:
    """Status of the best hypothesis given its score, visible coverage, best distinct rival's score,
    how decisively the data prefer the best to that rival and whether the rival is another pose
    of the same segment (:func:`paired_z` against ``decisive_z``) or an object elsewhere, which may
    be a twin seen with more or fewer pixels (:func:`rate_z` against ``decisive_z_elsewhere``)."""
    if score < params.ok_score or coverage < params.min_coverage:
        return "object not found"
    close = rival >= score - params.ambiguity_margin or rival >= params.rival_floor
    z, bound = (rival_z, params.decisive_z) if rival_same else (rival_rate_z, params.decisive_z_elsewhere)
    if close and z < bound:
        return "ambiguous"
    return "ok"


class VerifiedLocalizer:
    """Finds an :class:`ObjectModel` in depth frames, with or without the camera's pose."""

    def __init__(self, model: ObjectModel, params: VerifiedParams | None = None) -> None:
        self.model = model
        self.params = params or VerifiedParams()
        self.renderer = ModelRenderer(model, self.params.verify)
        self.turns = distinct_turns(model.symmetries)
        self.model_pcd = to_o3d(model.points, model.normals)
        self.diag = float(np.linalg.norm(model.extent))
        self.lookalikes = lookalikes(model, self.params.lookalike_step, self.params.verify)

    def localize(self, frame: DepthFrame, use_pose: bool = True) -> Verified:
        """Localize in one frame; with ``use_pose`` the frame's T_world_camera tells which plane is
        horizontal, otherwise the largest plane is the support."""
        up = frame.T_world_camera[2, :3] if use_pose else None
        return self.localize_depth(frame.depth, frame.intrinsics, up)

    def localize_depth(self, depth: np.ndarray, K: Intrinsics, up: np.ndarray | None = None,
                       mask: np.ndarray | None = None) -> Verified:
        """Localize in a depth image [m] (NaN = no return); ``up`` is the world's vertical in the
        camera frame when known; ``mask`` (H, W bool) limits where the object is searched."""
        t0 = time.perf_counter()
        o3d.utility.random.seed(0)  # the plane's RANSAC: the same frame gives the same answer
        p = self.params
        d = np.asarray(depth, dtype=float)
        if mask is not None:
            d = np.where(mask, d, np.nan)
        pts = backproject(d, K, stride=p.stride)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if pts.shape[0] < p.cluster_min_points:
            return Verified("empty frame", None, 0.0, 0.0, 0.0, time.perf_counter() - t0, 0, None)
        pcd = to_o3d(pts).voxel_down_sample(p.voxel)
        plane, on_plane = support_plane(pcd, p.plane_distance, up)
        cand = self._clusters(pcd, plane, on_plane) if plane is not None else []
        clouds = [np.asarray(c.points) for c in cand]
        masks = [segment_mask(P, K, p.voxel * p.stride) for P in clouds]
        tols = [float(self.renderer.params.tolerance(np.array(np.median(P[:, 2])))) for P in clouds]
        starts = self._starts(clouds, plane, depth, K, masks, tols)
        # An occluded object looks smaller than a look-alike: the segments the model fits best go on.
        order = sorted(range(len(cand)), key=lambda k: -max((s for s, _ in starts[k]), default=0.0))
        hyps = []
        for k in order[: p.max_clusters]:
            hyps += self._hypotheses(cand[k], plane, depth, K, k, masks, clouds, tols[k], starts[k])
        out = self._decide(hyps, plane, 0.0, depth, K)
        return out._replace(time_s=time.perf_counter() - t0)

    def _clusters(self, pcd: o3d.geometry.PointCloud, plane: np.ndarray | None,
                  on_plane: np.ndarray) -> list[o3d.geometry.PointCloud]:
        p = self.params
        rest = pcd.select_by_index(on_plane, invert=True)
        if plane is not None:
            P = np.asarray(rest.points)
            h = P @ plane[:3] + plane[3]
            rest = rest.select_by_index(np.flatnonzero(h > self.renderer.params.tolerance(P[:, 2])))
        if len(rest.points) < p.cluster_min_points:
            return []
        fit, big = self._segments(rest, plane, p.cluster_eps)
        # Objects 2 cm apart may join: a segment too big for the object is split more finely.
        for c in big:
            fit += self._segments(c, plane, p.split_eps)[0]
        # An occluder in front may cut the object in two: neighbouring segments that fit together.
        pairs = []
        for (_, a), (_, b) in itertools.combinations(fit, 2):
            gap = np.linalg.norm(np.asarray(a.points).mean(0) - np.asarray(b.points).mean(0))
            if len(pairs) < p.max_unions and gap < self.diag and (size := self._fits(a + b, plane)):
                pairs.append((abs(size - self.diag), a + b))
        out = sorted(fit + pairs, key=lambda x: x[0])
        return [c for _, c in out[: p.max_segments]]

    def _fits(self, c: o3d.geometry.PointCloud, plane: np.ndarray | None) -> float | None:
        """The seen size of a segment [m] when a part of the object seen from one side could span
        it (no more than the object plus noise), else None."""
        P = np.asarray(c.points)
        noise = float(self.renderer.params.tolerance(np.array(np.median(P[:, 2]))))
        size = float(np.linalg.norm(footprint(P, plane, noise)[2])) if plane is not None else 0.0
        return size if size <= self.diag + self.params.slack + 2 * noise else None

    def _segments(self, pcd: o3d.geometry.PointCloud, plane: np.ndarray | None,
                  eps: float) -> tuple[list[tuple[float, o3d.geometry.PointCloud]], list]:
        """DBSCAN segments of ``pcd`` that fit the object (with |size - model diagonal|), and those
        too big for it."""
        labels = np.asarray(pcd.cluster_dbscan(eps, 5))
        fit, big = [], []
        for lab in np.unique(labels[labels >= 0]):
            idx = np.flatnonzero(labels == lab)
            if idx.size < self.params.cluster_min_points:
                continue
            c = pcd.select_by_index(idx)
            size = self._fits(c, plane)
            if size is None:
                big.append(c)
            else:
                fit.append((abs(size - self.diag), c))
        return fit, big

    def _own_segments(self, T_camera_object: np.ndarray, masks: list[np.ndarray], clouds: list[np.ndarray],
                      k: int, tol: float) -> np.ndarray:
        """The pixels of segment ``k`` and of every other segment that the model at the pose
        explains for the most part (an occluder in front may cut the object into pieces: they are
        all this pose's business)."""
        seg = masks[k].copy()
        R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
        for j, P in enumerate(clouds):
            if j == k or seg[masks[j]].all():
                continue
            local = ((P - t) @ R).astype(np.float32)
            d = self.renderer.scene.compute_distance(o3d.core.Tensor(local)).numpy()
            if np.mean(d <= tol) >= 0.5:
                seg |= masks[j]
        return seg

    def _normals(self, points: np.ndarray) -> np.ndarray:
        """Surface normals (either sign) of a segment's points, from their ``normal_radius``
        neighbourhoods."""
        pcd = to_o3d(points)
        search = o3d.geometry.KDTreeSearchParamHybrid(radius=self.params.normal_radius, max_nn=30)
        pcd.estimate_normals(search)
        return np.asarray(pcd.normals)

    def _starts(self, clouds: list[np.ndarray], plane: np.ndarray, depth: np.ndarray, K: Intrinsics,
                masks: list[np.ndarray], tols: list[float]) -> list[list[tuple[float, np.ndarray]]]:
        """Per segment, the ``prescore_keep`` resting poses that verify best on ``prescore_rays``
        pixels, with those scores: the centred pose of every turn, and for the ``anchor_segments``
        segments with the best of those, the end-anchored poses of their ``anchor_turns`` best
        turns."""
        p = self.params

        def pre(T: np.ndarray, k: int) -> float:
            return verify(self.renderer, depth, K, T, plane, p.prescore_rays, masks[k]).score

        groups = [resting_poses(self.model, self.turns, P, plane, p.slack, tol, normals=self._normals(P),
                                view=(depth, K)) for P, tol in zip(clouds, tols, strict=True)]
        scored = [sorted(((pre(g[0], k), i) for i, g in enumerate(gs)), reverse=True)
                  for k, gs in enumerate(groups)]
        poses = [[(s, groups[k][i][0]) for s, i in sc] for k, sc in enumerate(scored)]
        best = sorted(range(len(clouds)), key=lambda k: -max(scored[k], default=(0.0, 0))[0])
        for k in best[: p.anchor_segments]:
            poses[k] += [(pre(T, k), T) for _, i in scored[k][: p.anchor_turns] for T in groups[k][i][1:]]
        return [sorted(ps, key=lambda x: -x[0])[: p.prescore_keep] for ps in poses]

    def _hypotheses(self, cluster: o3d.geometry.PointCloud, plane: np.ndarray, depth: np.ndarray,
                    K: Intrinsics, k: int, masks: list[np.ndarray], clouds: list[np.ndarray], tol: float,
                    starts: list[tuple[float, np.ndarray]]) -> list[Hypothesis]:
        """Each start refined by ICP on the segment, set down on the plane and verified."""
        p = self.params
        pts = clouds[k]
        out = []  # point-to-plane ICP uses the model's normals (none needed on the cluster)
        for _, T in starts:
            T_oc = transform_inverse(T)
            for dist in (3 * tol, tol):
                res = _REG.registration_icp(cluster, self.model_pcd, dist, T_oc,
                                            _REG.TransformationEstimationPointToPlane(),
                                            _REG.ICPConvergenceCriteria(max_iteration=p.icp_iterations))
                T_oc = np.asarray(res.transformation)
            T_co = transform_inverse(T_oc)
            if p.resting:  # ICP tilts a box seen from one side by a few degrees: it rests on the plane
                T_co = level(T_co, plane, self.renderer.centre)
            low = float(((self.model.vertices @ T_co[:3, :3].T + T_co[:3, 3]) @ plane[:3]).min() + plane[3])
            if low < -tol or (p.resting and low > tol):
                continue
            if p.resting:  # set down on the plane, which thousands of points fix to a millimetre
                T_co[:3, 3] -= low * plane[:3]
            if self._in_view(T_co, K) < p.min_in_view:
                continue
            own = self._own_segments(T_co, masks, clouds, k, tol)
            out.append(Hypothesis(T_co, verify(self.renderer, depth, K, T_co, plane, segment=own), k, own,
                                  segment_explained(self.renderer, pts, K, T_co, plane)))
        return out

    def _in_view(self, T_camera_object: np.ndarray, K: Intrinsics) -> float:
        """Fraction of the model's surface samples at the pose that project into the image."""
        P = self.model.points @ T_camera_object[:3, :3].T + T_camera_object[:3, 3]
        front = P[:, 2] > 0
        u, v = K.project(P[front])
        return float(np.count_nonzero((u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)) / len(P))

    def distinct(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether two poses differ by more than the distinctness bounds (modulo symmetry)."""
        dp = 1e3 * float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
        dr = rotation_error_deg(a[:3, :3], b[:3, :3], self.model.symmetries)
        return dp > self.params.distinct_mm or dr > self.params.distinct_deg

    def _lookalike(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None) -> bool:
        """Whether an object 20 mm off in one dimension fits the data better than the model: a
        score higher by ``lookalike_margin`` and decisively less evidence against it
        (:func:`paired_z` at least ``lookalike_z``; a few dropouts on one face are not decisive)."""
        p, v = self.params, h.verdict
        for r in self.lookalikes:
            w = verify(r, depth, K, h.T_camera_object, plane, segment=h.segment)
            if w.score > v.score + p.lookalike_margin and paired_z(w, v) >= p.lookalike_z:
                return True
        return False

    def _decide(self, hyps: list[Hypothesis], plane: np.ndarray | None, elapsed: float,
                depth: np.ndarray, K: Intrinsics) -> Verified:
        p = self.params
        if not hyps:
            return Verified("object not found", None, 0.0, 0.0, 0.0, elapsed, 0, plane)
        hyps = sorted(hyps, key=lambda h: -h.verdict.score)
        # Best first, each checked until the best and its best distinct rival are both this object:
        # a pose that leaves part of its segment unexplained is not (part of a bigger object, or a
        # wrong pose), nor one that a look-alike explains better (those within ``lookalike_window``
        # of the best; at most ``lookalike_checks`` dropped). The window does not depend on the
        # decision's thresholds, so they can be calibrated on recorded trials.
        best: Hypothesis | None = None
        rival: Hypothesis | None = None
        dropped = 0
        for h in hyps:
            if best is not None and not self.distinct(h.T_camera_object, best.T_camera_object):
                continue
            relevant = best is None or h.verdict.score >= best.verdict.score - p.lookalike_window
            if h.explained < p.min_explained:
                continue
            if relevant and dropped < p.lookalike_checks and self._lookalike(h, depth, K, plane):
                dropped += 1
                continue
            if best is not None:
                rival = h
                break
            best = h
        if best is None:
            return Verified("object not found", None, 0.0, 0.0, 0.0, elapsed, len(hyps), plane)
        s, cov = best.verdict.score, best.verdict.coverage
        r, z, zr, same = 0.0, 0.0, 0.0, False
        if rival is not None:
            r = rival.verdict.score
            same = bool((rival.segment & best.segment).any())
            dense = [verify(self.renderer, depth, K, h.T_camera_object, plane, p.paired_rays, h.segment)
                     for h in (best, rival)]
            z, zr = paired_z(*dense), rate_z(*dense)
        status = decide(s, cov, r, p, z, same, zr)
        pose = best.T_camera_object if status == "ok" else None
        return Verified(status, pose, s, cov, r, elapsed, len(hyps), plane, best, z, same, zr)
