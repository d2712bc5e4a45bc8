"""How well the depth image fixes a resting pose's yaw: the expected error of the fit.

A box far away whose side faces are seen edge-on, or few of whose points are seen, leaves its yaw
about the support plane's normal weakly constrained: a fit can be turned by several degrees and
still agree with every pixel. The point-to-plane information of the object's measured points says
how weakly: each point near the model's surface, higher above the plane than the tolerance,
constrains the pose along the surface normal there, with the noise model's standard deviation
along that normal (axial, quantization and lateral noise: the rows of the fit itself,
:func:`coopkin.vision.resting_fit.pose_rows`); the yaw and the three translations are estimated
jointly, and the yaw's standard deviation is the square root of its entry in the inverse
information."""

from __future__ import annotations

import numpy as np

from .camera import Intrinsics
from .resting_fit import pose_rows, segment_points
from .verify import ModelRenderer


def yaw_sigma_deg(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
                  plane: np.ndarray, segment: np.ndarray, reach: float = 0.02) -> float:
    """Standard deviation [deg] of the yaw about the support ``plane``'s normal (n, d in the camera
    frame) that the measured points of ``segment`` (H, W bool) within ``reach`` [m] of the model's
    surface at ``T_camera_object`` give (see the module docstring); inf when they do not fix it."""
    P = segment_points(renderer, depth, K, segment, plane)
    rows = pose_rows(renderer, P, K, T_camera_object, plane, reach) if P.shape[0] >= 4 else None
    if rows is None:
        return float("inf")
    info = rows[0].T @ rows[0]
    if np.linalg.cond(info) > 1e12:
        return float("inf")
    return float(np.degrees(np.sqrt(np.linalg.inv(info)[0, 0])))
