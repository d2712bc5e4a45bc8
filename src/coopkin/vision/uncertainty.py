"""How well the depth image fixes a resting pose's yaw: the expected error of the fit.

A box far away whose side faces are seen edge-on, or few of whose points are seen, leaves its yaw
about the support plane's normal weakly constrained: a fit can be turned by several degrees and
still agree with every pixel. The point-to-plane information of the object's measured points says
how weakly: each point near the model's surface constrains the pose along the surface normal
there, with the noise model's standard deviation along that normal (the axial noise and
quantization, :func:`coopkin.vision.discriminate.noise_sigma`, times the incidence cosine); the
yaw and the three translations are estimated jointly, and the yaw's standard deviation is the
square root of its entry in the inverse information."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from .camera import Intrinsics, backproject
from .discriminate import noise_sigma
from .verify import ModelRenderer


def yaw_sigma_deg(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
                  plane: np.ndarray, segment: np.ndarray, reach: float = 0.02) -> float:
    """Standard deviation [deg] of the yaw about the support ``plane``'s normal (n, d in the camera
    frame) that the measured points of ``segment`` (H, W bool) within ``reach`` [m] of the model's
    surface at ``T_camera_object`` give (see the module docstring); inf when they do not fix it."""
    P = backproject(np.where(segment, depth, np.nan), K)
    P = P[np.isfinite(P).all(axis=1)]
    if P.shape[0] < 4:
        return float("inf")
    R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
    local = ((P - t) @ R).astype(np.float32)
    ans = renderer.scene.compute_closest_points(o3d.core.Tensor(local))
    q, n = ans["points"].numpy().astype(float), ans["primitive_normals"].numpy().astype(float)
    near = np.linalg.norm(local - q, axis=1) <= reach
    if np.count_nonzero(near) < 4:
        return float("inf")
    q, n, P = q[near], n[near], P[near]
    rays = P / np.linalg.norm(P, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", n @ R.T, rays))
    s = noise_sigma(renderer, P[:, 2], cos) * np.maximum(cos, 0.05)
    up = R.T @ plane[:3]  # the plane's normal in the object frame
    A = np.column_stack([np.einsum("ij,ij->i", n, np.cross(up, q - renderer.centre)), n]) / s[:, None]
    info = A.T @ A
    if np.linalg.cond(info) > 1e12:
        return float("inf")
    return float(np.degrees(np.sqrt(np.linalg.inv(info)[0, 0])))
