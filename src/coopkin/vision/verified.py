"""Global localization that does not call a wrong pose right.

Every plausible cluster standing on the support plane gets one hypothesis per discrete orientation
of the model (:mod:`coopkin.vision.hypotheses`), each refined by point-to-plane ICP on its cluster and
then verified against the whole depth image (:mod:`coopkin.vision.verify`). Which of them is the
answer, if any, is decided by :class:`coopkin.vision.decide.Decider`."""

from __future__ import annotations

import itertools
import time

import numpy as np
import open3d as o3d

from ..spatial import transform_inverse
from .camera import DepthFrame, Intrinsics, backproject
from .cloud import to_o3d
from .decide import Decider, Hypothesis, Verified
from .hypotheses import distinct_turns, footprint, level, resting_poses, support_plane
from .model import ObjectModel
from .regroup import regroup
from .resting_fit import refine_resting
from .verified_params import VerifiedParams
from .verify import ModelRenderer, segment_explained, segment_mask, verify

_REG = o3d.pipelines.registration


class VerifiedLocalizer:
    """Finds an :class:`ObjectModel` in depth frames, with or without the camera's pose."""

    def __init__(self, model: ObjectModel, params: VerifiedParams | None = None) -> None:
        self.model = model
        self.params = params or VerifiedParams()
        self.renderer = ModelRenderer(model, self.params.verify)
        self.turns = distinct_turns(model.symmetries)
        self.model_pcd = to_o3d(model.points, model.normals)
        self.decider = Decider(model, self.params, self.renderer)
        self.diag = self.decider.diag
        # The heights [m] the model's top can have resting on the plane, one per distinct turn.
        self.heights = np.unique(np.round([np.ptp(model.vertices @ A[2]) for A in self.turns], 4))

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
        plane, on_plane = support_plane(pcd, p.plane_distance, up, min_rise=self.diag)
        cand = self._clusters(pcd, plane, on_plane) if plane is not None else []
        clouds = [np.asarray(c.points) for c in cand]
        masks = [segment_mask(P, K, p.voxel) for P in clouds]
        tols = [float(self.renderer.params.tolerance(np.array(np.median(P[:, 2])))) for P in clouds]
        starts = self._starts(clouds, plane, depth, K, masks, tols)
        # An occluded object looks smaller than a look-alike: the segments the model fits best go on.
        order = sorted(range(len(cand)), key=lambda k: -max((s for s, _ in starts[k]), default=0.0))
        hyps = []
        for k in order[: p.max_clusters]:
            hyps += self._hypotheses(cand[k], plane, depth, K, k, masks, clouds, tols[k], starts[k])
        out = self.decider.outcome(hyps, plane, 0.0, depth, K, clouds)
        if out.best is not None:  # the answer's pose fitted to its segment's full-resolution pixels
            best = self._refined(out.best, clouds[out.best.cluster], depth, K, plane)
            pose = best.T_camera_object if out.status == "ok" else None
            out = out._replace(best=best, T_camera_object=pose)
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
        # Objects 2 cm apart may join: a segment too big for the object is split more finely, and
        # the stripes that this cuts a far surface into are put back together (vision.regroup).
        for c in big:
            fit += self._split(c, plane)
        # An occluder in front may cut the object in two: neighbouring segments that fit together.
        pairs = []
        for (_, a), (_, b) in itertools.combinations(fit, 2):
            A, B = np.asarray(a.points), np.asarray(b.points)
            near = np.linalg.norm(A.mean(0) - B.mean(0)) < self.diag
            if len(pairs) < p.max_unions and near and (size := self._fits(np.vstack([A, B]), plane)):
                pairs.append((abs(size - self.diag), a + b))
        # Nearest the object's size first; specks (a few noisy points spread wide) after the rest.
        out = sorted(fit + pairs, key=lambda x: (len(x[1].points) < 4 * p.cluster_min_points, x[0]))
        return [c for _, c in out[: p.max_segments]]

    def _split(self, c: o3d.geometry.PointCloud, plane: np.ndarray | None) -> list[tuple[float,
                                                                                       o3d.geometry.PointCloud]]:
        """The segments (with |size - model diagonal|) of a segment too big for the object: DBSCAN
        at ``split_eps``, and its fragments merged back while they fit (:func:`regroup`): the
        merged groups of more than a speck's points, and the fragments themselves (a merged group
        can join the object to something else), those too big giving the objects under their
        tops (:meth:`_tops`)."""
        p = self.params
        labels = np.asarray(c.cluster_dbscan(p.split_eps, 5))
        P = np.asarray(c.points)
        fragments = [np.flatnonzero(labels == k) for k in np.unique(labels[labels >= 0])]
        groups = [g for g in regroup(P, labels, p.cluster_eps, lambda Q: self._fits(Q, plane) is not None)
                  if np.unique(labels[g]).size > 1 and g.size >= 4 * p.cluster_min_points]
        out = []
        for idx in fragments + groups:
            if idx.size < p.cluster_min_points:
                continue
            if (size := self._fits(P[idx], plane)) is not None:
                out.append((abs(size - self.diag), c.select_by_index(idx)))
            elif plane is not None:
                out += self._tops(c.select_by_index(idx), plane)
        return out

    def _tops(self, c: o3d.geometry.PointCloud, plane: np.ndarray, max_tilt_deg: float = 30.0
              ) -> list[tuple[float, o3d.geometry.PointCloud]]:
        """The objects under the top faces in a segment still too big once split (something lying
        on the object touches it everywhere), with |size - model diagonal|: the points facing up
        (normal within ``max_tilt_deg`` of the plane's) at one of the heights the model's top can
        have, within the depth tolerance, are clustered; under each cluster of at least four times
        ``cluster_min_points`` points, the points within its footprint rectangle (and the
        tolerance) and not above it are the object, when they fit."""
        p = self.params
        P = np.asarray(c.points)
        tol = self.renderer.params.tolerance(P[:, 2])
        up = np.abs(self._normals(P) @ plane[:3]) >= np.cos(np.radians(max_tilt_deg))
        h = P @ plane[:3] + plane[3]
        out = []
        for H in self.heights:
            sel = np.flatnonzero(up & (np.abs(h - H) <= tol))
            if sel.size < 4 * p.cluster_min_points:
                continue
            labels = np.asarray(c.select_by_index(sel).cluster_dbscan(p.cluster_eps, 5))
            for lab in np.unique(labels[labels >= 0]):
                top = sel[labels == lab]
                if top.size < 4 * p.cluster_min_points:
                    continue
                R0, centre, seen = footprint(P[top], plane, float(np.median(tol[top])))
                inside = np.all(np.abs((P - centre) @ R0[:, :2]) <= 0.5 * seen[:2] + tol[:, None], axis=1)
                idx = np.flatnonzero(inside & (h <= H + tol))
                if (size := self._fits(P[idx], plane)) is not None:
                    out.append((abs(size - self.diag), c.select_by_index(idx)))
        return out

    def _fits(self, P: np.ndarray, plane: np.ndarray | None) -> float | None:
        """The seen size [m] of a segment's camera-frame points when a part of the object seen
        from one side could span it (no more than the object plus noise), else None."""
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
            size = self._fits(np.asarray(c.points), plane)
            if size is None:
                big.append(c)
            else:
                fit.append((abs(size - self.diag), c))
        return fit, big

    def _own_segments(self, T_camera_object: np.ndarray, masks: list[np.ndarray], clouds: list[np.ndarray],
                      k: int, tol: float) -> np.ndarray:
        """The pixels of segment ``k`` and of every other segment that the model at the pose
        explains for the most part (an occluder in front may cut the object into pieces: they are
        all this pose's business); a union of segment ``k`` with another counts by its parts (the
        pose explains most of it even where the other part is something else)."""
        seg = masks[k].copy()
        R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
        for j, P in enumerate(clouds):
            if j == k or seg[masks[j]].all() or masks[j][masks[k]].mean() >= 0.9:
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
            h = Hypothesis(T_co, verify(self.renderer, depth, K, T_co, plane, segment=own), k, own,
                           segment_explained(self.renderer, pts, K, T_co, plane))
            out.append(self._slid(h, pts, depth, K, plane, tol))
        return out

    def _refined(self, h: Hypothesis, pts: np.ndarray, depth: np.ndarray, K: Intrinsics,
                 plane: np.ndarray) -> Hypothesis:
        """The hypothesis decided on with its yaw and position fitted to its segment's
        full-resolution pixels (:func:`coopkin.vision.resting_fit.refine_resting`: the ICP on the
        downsampled cluster can end a few degrees off, seed 136): the refined pose replaces it when
        it verifies no worse and explains the cluster's ``pts`` well enough (no less than before, or
        at least ``min_explained``). Only the pose changes: the decision stands (refining every
        hypothesis lifts look-alikes' scores as much as the object's)."""
        p = self.params
        if not p.resting:
            return h
        T = refine_resting(self.renderer, depth, K, h.T_camera_object, plane, h.segment)
        v = verify(self.renderer, depth, K, T, plane, segment=h.segment)
        e = segment_explained(self.renderer, pts, K, T, plane)
        if v.score < h.verdict.score or e < min(h.explained, p.min_explained):
            return h
        return Hypothesis(T, v, h.cluster, h.segment, e)

    def _slid(self, h: Hypothesis, pts: np.ndarray, depth: np.ndarray, K: Intrinsics, plane: np.ndarray,
              tol: float, near: float = 0.05) -> Hypothesis:
        """A hypothesis that leaves a little too much of its segment unexplained (less than
        ``min_explained``, by at most ``near``) slid along the plane: point-to-plane ICP leaves a
        face free to slide along itself, and a pose a few millimetres off leaves the points at a
        seen edge unexplained. The shift (steps of half the tolerance ``tol`` [m], up to it, along
        one of the model's two axes nearest the plane, then the other) that explains the most of
        the segment replaces it when it explains more and verifies no worse."""
        if not self.params.min_explained - near <= h.explained < self.params.min_explained:
            return h
        R = h.T_camera_object[:3, :3]
        a1, a2 = (R[:, i] for i in np.argsort(np.abs(R.T @ plane[:3]))[:2])
        best = (h.explained, h.T_camera_object)
        for a in (a1, a2):  # one axis, then the other from there
            start = best[1]
            for step in (-0.5, 0.5, -1.0, 1.0):
                T = start.copy()
                T[:3, 3] += step * tol * a
                if (e := segment_explained(self.renderer, pts, K, T, plane)) > best[0]:
                    best = (e, T)
        if best[0] <= h.explained:
            return h
        v = verify(self.renderer, depth, K, best[1], plane, segment=h.segment)
        return Hypothesis(best[1], v, h.cluster, h.segment, best[0]) if v.score >= h.verdict.score else h

    def _in_view(self, T_camera_object: np.ndarray, K: Intrinsics) -> float:
        """Fraction of the model's surface samples at the pose that project into the image."""
        P = self.model.points @ T_camera_object[:3, :3].T + T_camera_object[:3, 3]
        front = P[:, 2] > 0
        u, v = K.project(P[front])
        return float(np.count_nonzero((u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)) / len(P))

