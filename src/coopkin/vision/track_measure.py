"""The particle tracker's measurements of one frame: the depth likelihood of the particles (the
predicted depth of the model's visible surface points against the measured depth at their pixels)
and the robust point-to-plane ICP of the measured points around the predicted pose (then, along a
translation the fit leaves weak, the outline of the object's image: :mod:`coopkin.vision.outline`),
with its information, as a Gaussian factor on the particles and the proposal of a few of them."""

from __future__ import annotations

import numpy as np

from ..spatial import transform_inverse
from .camera import DepthFrame
from .model import ObjectModel
from .outline import outline_offset
from .se3 import so3_exp
from .track_kernels import (
    ClosestPointGrid,
    depth_log_likelihood,
    facing_points,
    icp_grid,
    measurement_distance,
    roi_points,
)
from .track_params import LL_HIDDEN, LL_MISS, TEMPERATURE_POINTS, TrackerParams
from .verify import ModelRenderer


class FrameMeasurement:
    """The measurements of one :class:`ObjectModel` in depth frames, drawing from ``rng`` (the
    tracker's). ``segment`` holds the measured points near the object of the last :meth:`refine`
    (camera frame, off the support plane)."""

    def __init__(self, model: ObjectModel, params: TrackerParams, rng: np.random.Generator) -> None:
        self.model = model
        self.params = params
        self.rng = rng
        self.grid = ClosestPointGrid.build(model.points, max(params.refine_distance, params.refine_coarse))
        self.renderer = ModelRenderer(model)
        self.radius = model.radius
        #: The information of the widest ICP noise (rotation vector, translation): see :class:`TrackerParams`.
        self.widest = np.diag(np.r_[np.full(3, params.icp_sigma_rotation**-2),
                                    np.full(3, params.icp_sigma_position**-2)])
        self.segment = np.zeros((0, 3))

    def visible_points(self, T: np.ndarray) -> np.ndarray:
        """Model points facing the camera at pose T, thinned by a coarse z-buffer (object frame)."""
        keep = facing_points(self.model.points, self.model.normals, T[:3, :3], T[:3, 3], 0.01 / 1.5)
        if keep.size > self.params.model_points:
            keep = self.rng.choice(keep, self.params.model_points, replace=False)
        return self.model.points[keep]

    def depth_widths(self, z: float) -> tuple[float, float]:
        """The likelihood's depth width and occlusion margin [m] at depth z [m]: depth noise grows
        with depth squared (structured light, stereo), and the widths with it."""
        pr = self.params
        scale = max(1.0, pr.sigma_depth_per_m2 * z * z / pr.sigma_depth)
        return scale * pr.sigma_depth, scale * pr.occlusion_margin

    def log_likelihood(self, frame: DepthFrame, R: np.ndarray, p: np.ndarray,
                       pts_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-particle (rotations R, positions p) log-likelihood (tempered) of the model points
        ``pts_obj`` and their match fraction."""
        sigma, margin = self.depth_widths(float(np.mean(p[:, 2])))
        ll, match = depth_log_likelihood(frame.depth, frame.intrinsics, R, p, pts_obj, sigma, margin,
                                         LL_MISS, LL_HIDDEN)
        return ll / (max(pts_obj.shape[0], 1) / TEMPERATURE_POINTS), match

    def refine(self, frame: DepthFrame, T: np.ndarray,
               plane: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Robust point-to-plane ICP of the measured points near the object (at most
        ``refine_points`` of them, none on the support ``plane`` (n, d) when known) onto the model,
        from T: the fitted T_camera_object and its information (see :class:`TrackerParams`)."""
        pr = self.params
        widest = self.widest.copy()
        if T[2, 3] <= 0:
            return T, widest
        # The support plane's own points (within its noise, which grows with depth squared) would
        # be matched to the faces standing on it and pull the fit along them: left out.
        pts = roi_points(frame.depth, frame.intrinsics, T[:3, 3], self.radius + 0.02, pr.roi_stride, plane,
                         pr.plane_margin, pr.plane_margin_per_m2)
        self.segment = pts
        if pts.shape[0] < 30:
            return T, widest
        if pts.shape[0] > pr.refine_points:
            pts = pts[self.rng.choice(pts.shape[0], pr.refine_points, replace=False)]
        m = self.model
        T_oc = transform_inverse(T)
        if pr.refine_coarse > pr.refine_distance:
            T_oc = icp_grid(pts, self.grid, m.points, m.normals, T_oc, pr.refine_coarse,
                            pr.refine_iterations, pr.refine_coarse / 2, pr.refine_tolerance).T_object_camera
        fit = icp_grid(pts, self.grid, m.points, m.normals, T_oc, pr.refine_distance,
                       pr.refine_iterations, pr.refine_distance / 2, pr.refine_tolerance)
        if not fit.weight > 0:
            return T, widest
        noise2 = max(fit.residual_ms, pr.icp_noise_floor**2)
        info = widest + fit.hessian * (pr.icp_points / fit.weight) / noise2
        return transform_inverse(fit.T_object_camera), info

    def inject(self, R: np.ndarray, p: np.ndarray, T_meas: np.ndarray, info: np.ndarray) -> np.ndarray:
        """Draw ``icp_inject`` of the particles (rotations R, positions p, replaced in place) from
        the ICP measurement T_meas (T_camera_object, one exactly at it) and return every particle's
        gated Gaussian log-likelihood under it; ``info`` is the measurement's information for a step
        (rotation vector, translation) applied on the left of T_object_camera."""
        pr = self.params
        n = R.shape[0]
        R_m, p_m = T_meas[:3, :3], T_meas[:3, 3]
        k = max(1, round(pr.icp_inject * n))
        idx = self.rng.choice(n, size=k, replace=False)
        L = np.linalg.cholesky(np.linalg.inv(info))
        d = np.vstack([np.zeros((1, 6)), self.rng.normal(size=(k - 1, 6)) @ L.T])
        # T_object_camera of a drawn particle = [exp(d_rot), d_t] T_object_camera(meas); inverted.
        R_step = so3_exp(d[:, :3])
        R_oc = R_step @ R_m.T
        R[idx] = np.swapaxes(R_oc, 1, 2)
        t_oc = -(R_step @ (R_m.T @ p_m)) + d[:, 3:]
        p[idx] = -np.einsum("kji,kj->ki", R_oc, t_oc)
        m2 = measurement_distance(R, p, R_m, p_m, info)
        return np.logaddexp(-0.5 * m2, -0.5 * pr.icp_gate**2)

    def weak_direction(self, info: np.ndarray) -> np.ndarray | None:
        """The object-frame unit translation whose information (``info``: rotation vector,
        translation) is below ``weak_ratio`` of the strongest, or None."""
        lam, V = np.linalg.eigh(info[3:, 3:])
        return V[:, 0] if lam[0] < self.params.weak_ratio * lam[-1] else None

    def outline_fix(self, frame: DepthFrame, T: np.ndarray, info: np.ndarray,
                    plane: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Along the translation whose information is below ``weak_ratio`` of the strongest, the
        pose is moved to where the measured outline is (:func:`outline_offset`, at most
        ``search_range`` [m]) and the measurement gains ``outline_sigma`` [m] of information along
        it (``info``: rotation vector, translation, object frame)."""
        pr = self.params
        u = self.weak_direction(info)
        if u is None:
            return T, info
        sigma, margin = self.depth_widths(T[2, 3])
        fix = outline_offset(self.renderer, self.grid, self.model.normals, self.model.points, frame.depth,
                             frame.intrinsics, T, u, 2.5 * sigma, margin, pr.outline_rays, plane,
                             pr.plane_margin, pr.plane_margin_per_m2)
        if fix is None or abs(fix.offset) > pr.search_range:
            return T, info
        out = T.copy()
        out[:3, 3] += fix.offset * (T[:3, :3] @ u)
        info = info + np.pad(np.outer(u, u), ((3, 0), (3, 0))) / pr.outline_sigma**2
        return out, info
