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
from collections.abc import Sequence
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


class Rival(NamedTuple):
    """A distinct rival of the best hypothesis: its score, whether it is another pose of the same
    object (:meth:`VerifiedLocalizer._apart`), the paired and rate evidence against it
    (:func:`paired_z`, :func:`rate_z`), for a rival elsewhere how much more decisively a look-alike
    explains its place than the best's (:meth:`VerifiedLocalizer.lookalike_z`), and itself."""

    score: float
    same: bool
    z: float = 0.0
    rate_z: float = 0.0
    other_z: float = 0.0
    hypothesis: Hypothesis | None = None


class Verified(NamedTuple):
    """Outcome: ``status`` (one of :data:`STATUSES`), the pose only when ok, the best score and
    coverage, the best distinct rival's score, the time [s], hypotheses verified, the support
    plane (n, d) in the camera frame when one was found, the best hypothesis, how decisively the
    data prefer it to that rival (:func:`paired_z`; 0 when there is none) and whether the rival
    is another pose of the same object (:meth:`VerifiedLocalizer._apart`) rather than an object
    elsewhere, the rate test against it (:func:`rate_z`), every hypothesis (best score first) and
    the depth of the best's centre [m], the rival's :attr:`Rival.other_z`, and every rival (the
    best distinct pose of the same object, the best one elsewhere); the rival reported is the one
    that made the answer ambiguous, else the best-scored."""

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
    hypotheses: tuple[Hypothesis, ...] = ()
    depth_m: float = 0.0
    rival_other_z: float = 0.0
    rivals: tuple[Rival, ...] = ()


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
    ambiguous, the paired evidence (``paired_rays`` pixels) that overrules a close rival of the
    same object or elsewhere, the depth ``far_m`` [m] beyond which margin and evidence must grow,
    and the look-alike evidence ``other_object_z`` that makes a rival elsewhere another object),
    calibrated on held-out seeds; when no rival is close, the hypotheses of other segments within
    ``challenge_window`` of the best are tried harder (:meth:`VerifiedLocalizer._challenge`)."""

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
    far_m: float = 1e9
    other_object_z: float = 1e9
    paired_rays: int = 20000
    lookalike_step: float = 0.02
    lookalike_margin: float = 0.01
    lookalike_z: float = 3.0
    lookalike_checks: int = 8
    lookalike_window: float = 0.15
    #: The least fraction of its cluster's points a hypothesis must explain (below it: part of a
    #: bigger object, or a wrong pose); the right poses on seeds 10000-10035 explained >= 0.983.
    min_explained: float = 0.975
    challenge_window: float = 0.15
    challenge_segments: int = 2
    challenge_step: float = 0.01
    challenge_reach: float = 0.06
    distinct_mm: float = 10.0
    distinct_deg: float = 5.0
    verify: VerifyParams = field(default_factory=lambda: VerifyParams(grazing_deg=75.0))

    def __post_init__(self) -> None:
        if not self.far_m > 0:
            raise ValueError(f"VerifiedParams.far_m must be positive, got {self.far_m}")
        if not (self.challenge_step > 0 and self.challenge_reach >= 0 and self.challenge_segments >= 0):
            raise ValueError("VerifiedParams: challenge_step must be positive, challenge_reach and "
                             "challenge_segments not negative")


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
           rival_same: bool = False, rival_rate_z: float = 0.0, depth_m: float = 0.0,
           rival_other_z: float = 0.0) -> str:
    """Status of the best hypothesis given its score, visible coverage, best distinct rival's score,
    how decisively the data prefer the best to that rival and whether the rival is another pose
    of the same object (:func:`paired_z` against ``decisive_z``) or an object elsewhere, which may
    be a twin seen with more or fewer pixels (:func:`rate_z` against ``decisive_z_elsewhere``).
    Beyond ``far_m`` the margin and both bounds grow in proportion to the best's depth ``depth_m``
    [m] (the noise grows faster than the pixels shrink: a far difference is less certain). A rival
    elsewhere that a look-alike explains better than the best by ``other_object_z`` (``rival_other_z``)
    is another object, not a twin: it does not make the answer ambiguous."""
    if score < params.ok_score or coverage < params.min_coverage:
        return "object not found"
    far = max(1.0, depth_m / params.far_m)
    close = rival >= score - far * params.ambiguity_margin or rival >= params.rival_floor
    z, bound = (rival_z, params.decisive_z) if rival_same else (rival_rate_z, params.decisive_z_elsewhere)
    if close and not rival_same and rival_other_z >= params.other_object_z:
        return "ok"
    if close and z < far * bound:
        return "ambiguous"
    return "ok"


def decide_rivals(score: float, coverage: float, rivals: Sequence[Rival], params: VerifiedParams,
                  depth_m: float = 0.0) -> tuple[str, Rival | None]:
    """:func:`decide` against every rival: ambiguous when any one is close and not decisively
    beaten (that rival is returned with the status)."""
    for r in rivals:
        status = decide(score, coverage, r.score, params, r.z, r.same, r.rate_z, depth_m, r.other_z)
        if status != "ok":
            return status, r if status == "ambiguous" else None
    return decide(score, coverage, 0.0, params, depth_m=depth_m), None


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
        out = self._decide(hyps, plane, 0.0, depth, K, clouds)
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
        return any(w.score > v.score + p.lookalike_margin and paired_z(w, v) >= p.lookalike_z
                   for w in self._lookalike_verdicts(h, depth, K, plane))

    def _lookalike_verdicts(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None):
        """The look-alikes' verdicts at ``h``'s pose, one at a time."""
        return (verify(r, depth, K, h.T_camera_object, plane, segment=h.segment) for r in self.lookalikes)

    def lookalike_z(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None) -> float:
        """How decisively (:func:`paired_z`, the largest over the look-alikes) a look-alike 20 mm off
        in one dimension explains ``h``'s place better than the model (negative: none does)."""
        return max(paired_z(w, h.verdict) for w in self._lookalike_verdicts(h, depth, K, plane))

    def _apart(self, a: Hypothesis, b: Hypothesis) -> bool:
        """Whether two hypotheses are more than half the model's diagonal apart: not two poses of one
        object (those may differ by a flip), though an object behind another may share its pixels."""
        return float(np.linalg.norm(a.T_camera_object[:3, 3] - b.T_camera_object[:3, 3])) > 0.5 * self.diag

    def _challengers(self, hyps: list[Hypothesis], best: Hypothesis, rival: Hypothesis | None,
                     depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None,
                     clouds: list[np.ndarray]) -> Hypothesis | None:
        """The rival after trying harder on the other segments (apart from the best's: another
        cluster, half the model's diagonal away) whose
        best hypothesis scores within ``challenge_window`` of the best, at most
        ``challenge_segments`` of them, best first (:meth:`_challenge`): one that then explains
        its segment and is not a look-alike outscores the rival found so far."""
        p, seen, tried = self.params, set(), 0
        for h in hyps:
            if tried >= p.challenge_segments or h.verdict.score < best.verdict.score - p.challenge_window:
                break
            if plane is None or h.cluster in seen or h.cluster == best.cluster or not self._apart(h, best):
                continue
            seen.add(h.cluster)
            tried += 1
            c = self._challenge(h, depth, K, plane, clouds[h.cluster])
            if (c.explained >= p.min_explained and (rival is None or c.verdict.score > rival.verdict.score)
                    and not self._lookalike(c, depth, K, plane)):
                rival = c
        return rival

    def _challenge(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray,
                   points: np.ndarray) -> Hypothesis:
        """``h`` slid along the support plane along each of the model's horizontal axes, by steps of
        ``challenge_step`` up to ``challenge_reach`` [m] (a look-alike differs by up to 60 mm), the
        best placement (compared on ``prescore_rays`` pixels, the best three verified in full): a
        look-alike whose differing end is hidden is explained by the object anchored at its seen
        end, not centred on it as its footprint was."""
        p, T0, n, placed = self.params, h.T_camera_object, plane[:3], [h.T_camera_object]
        n_steps = round(p.challenge_reach / p.challenge_step)
        steps = [p.challenge_step * i for i in range(-n_steps, n_steps + 1) if i]
        for k in range(3):
            a = T0[:3, k] - (T0[:3, k] @ n) * n
            if np.linalg.norm(a) < 0.5:
                continue
            for step in steps:
                T = T0.copy()
                T[:3, 3] += step * a / np.linalg.norm(a)
                placed.append(T)
        coarse = [verify(self.renderer, depth, K, T, plane, p.prescore_rays, h.segment).score for T in placed]
        full = [(verify(self.renderer, depth, K, placed[i], plane, segment=h.segment), i)
                for i in np.argsort(coarse)[::-1][:3]]
        v, i = max(full, key=lambda x: x[0].score)
        if v.score <= h.verdict.score:
            return h
        T = placed[i]
        return Hypothesis(T, v, h.cluster, h.segment, segment_explained(self.renderer, points, K, T, plane))

    def _decide(self, hyps: list[Hypothesis], plane: np.ndarray | None, elapsed: float,
                depth: np.ndarray, K: Intrinsics, clouds: list[np.ndarray]) -> Verified:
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
        rivals: dict[bool, Hypothesis] = {}  # the best distinct pose of the same object, and elsewhere
        dropped = 0
        for h in hyps:
            if best is not None and (not self.distinct(h.T_camera_object, best.T_camera_object)
                                     or (not self._apart(h, best)) in rivals):
                continue
            relevant = best is None or h.verdict.score >= best.verdict.score - p.lookalike_window
            if h.explained < p.min_explained:
                continue
            if relevant and dropped < p.lookalike_checks and self._lookalike(h, depth, K, plane):
                dropped += 1
                continue
            if best is None:
                best = h
                continue
            rivals[not self._apart(h, best)] = h
            if len(rivals) == 2:
                break
        if best is None:
            return Verified("object not found", None, 0.0, 0.0, 0.0, elapsed, len(hyps), plane)
        if False not in rivals or rivals[False].verdict.score < best.verdict.score - p.ambiguity_margin:
            challenger = self._challengers(hyps, best, rivals.get(False), depth, K, plane, clouds)
            if challenger is not None:
                rivals[False] = challenger
        T = best.T_camera_object
        depth_m = float((T[:3, :3] @ self.renderer.centre + T[:3, 3])[2])
        dense = verify(self.renderer, depth, K, T, plane, p.paired_rays, best.segment) if rivals else None
        out = [self._rival(best, dense, h, same, depth, K, plane) for same, h in sorted(rivals.items())]
        s, cov = best.verdict.score, best.verdict.coverage
        status, top = decide_rivals(s, cov, out, p, depth_m)
        pose = T if status == "ok" else None
        # The rival reported: the one that made the answer ambiguous, else the best-scored.
        top = top or max(out, key=lambda x: x.score, default=Rival(0.0, False))
        return Verified(status, pose, s, cov, top.score, elapsed, len(hyps), plane, best, top.z, top.same,
                        top.rate_z, tuple(hyps), depth_m, top.other_z, tuple(out))

    def _rival(self, best: Hypothesis, dense: Verdict, h: Hypothesis, same: bool, depth: np.ndarray,
               K: Intrinsics, plane: np.ndarray | None) -> Rival:
        """A rival's evidence against the best: both verified densely (``dense``: the best's), and
        for a rival elsewhere the look-alikes' evidence at both places."""
        v = verify(self.renderer, depth, K, h.T_camera_object, plane, self.params.paired_rays, h.segment)
        other = 0.0
        if not same:
            other = self.lookalike_z(h, depth, K, plane) - self.lookalike_z(best, depth, K, plane)
        return Rival(h.verdict.score, same, paired_z(dense, v), rate_z(dense, v), other, h)
