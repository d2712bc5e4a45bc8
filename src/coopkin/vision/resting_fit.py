"""The fit of a resting pose's yaw and position to the full-resolution depth pixels of its segment.

ICP on the voxel-downsampled cluster (:mod:`coopkin.vision.verified`) weighs each point alike and
keeps about a hundred points of a small box far away: its yaw can end several degrees off (seed
136: 5.5 deg, where the data fix it to under 1 deg). Here each pixel of the segment higher above the
support plane than the depth tolerance (the plane's own pixels beside the object would pull its
faces outwards) and within ``reach`` of the model's surface constrains the pose along the surface
normal at its closest model point, with the noise model's standard deviation along that normal:
the axial noise and quantization (:func:`coopkin.vision.discriminate.noise_sigma`) times the
incidence cosine, and the lateral noise (a pixel's return drawn from a neighbour, ``lateral_px``
pixels' width on the surface) times its sine. The weighted least-squares rows are shared with the
yaw's uncertainty (:func:`coopkin.vision.uncertainty.yaw_sigma_deg`)."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from .camera import Intrinsics, backproject
from .discriminate import noise_sigma
from .verify import ModelRenderer


def segment_points(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, segment: np.ndarray,
                   plane: np.ndarray) -> np.ndarray:
    """Camera-frame points (N, 3) of the pixels of ``segment`` (H, W bool) higher above the support
    ``plane`` (n, d) than the depth tolerance."""
    P = backproject(np.where(segment, depth, np.nan), K)
    P = P[np.isfinite(P).all(axis=1)]
    return P[P @ plane[:3] + plane[3] > renderer.params.tolerance(P[:, 2])]


def pose_rows(renderer: ModelRenderer, P: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
              plane: np.ndarray, reach: float = 0.02) -> tuple[np.ndarray, np.ndarray] | None:
    """The linearized point-to-plane residuals of the camera-frame points ``P`` within ``reach``
    [m] of the model's surface at the pose, each divided by its standard deviation along the
    normal (module docstring): rows (M, 4) over the yaw [rad] about the plane's normal through the
    model's centre and the translation [m] (object frame) of the model, and the residuals (M,).
    None with fewer than four such points."""
    R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
    local = (P - t) @ R
    ans = renderer.scene.compute_closest_points(o3d.core.Tensor(local.astype(np.float32)))
    q, n = ans["points"].numpy().astype(float), ans["primitive_normals"].numpy().astype(float)
    near = np.linalg.norm(local - q, axis=1) <= reach
    if np.count_nonzero(near) < 4:
        return None
    q, n, P, local = q[near], n[near], P[near], local[near]
    rays = P / np.linalg.norm(P, axis=1, keepdims=True)
    cos = np.clip(np.abs(np.einsum("ij,ij->i", n @ R.T, rays)), 0.0, 1.0)
    lateral = renderer.params.noise.lateral_sigma_px(np.arccos(cos)) * P[:, 2] / K.fx
    s = np.hypot(noise_sigma(renderer, P[:, 2], cos) * cos, lateral * np.sqrt(1.0 - cos**2))
    up = R.T @ plane[:3]  # the plane's normal in the object frame
    A = np.column_stack([np.einsum("ij,ij->i", n, np.cross(up, q - renderer.centre)), n]) / s[:, None]
    return A, np.einsum("ij,ij->i", n, local - q) / s


def refine_resting(renderer: ModelRenderer, depth: np.ndarray, K: Intrinsics, T_camera_object: np.ndarray,
                   plane: np.ndarray, segment: np.ndarray, iterations: int = 20,
                   yaw_tol: float = 1e-4, shift_tol: float = 1e-4) -> np.ndarray:
    """The resting pose turned about the plane's normal and moved along the plane (Gauss-Newton on
    :func:`pose_rows` of the ``segment``'s pixels, closest points found again each step) until a
    step turns it less than ``yaw_tol`` [rad] and moves it less than ``shift_tol`` [m], at most
    ``iterations`` steps; its height and tilt stay. The pose itself when too few pixels are near
    the model."""
    P = segment_points(renderer, depth, K, segment, plane)
    T = T_camera_object.copy()
    for _ in range(iterations):
        rows = pose_rows(renderer, P, K, T, plane)
        if rows is None:
            return T
        A, e = rows
        up = T[:3, :3].T @ plane[:3]
        B = np.linalg.svd(up[None, :])[2][1:].T  # (3, 2): the plane's directions, object frame
        x = np.linalg.lstsq(np.column_stack([A[:, 0], A[:, 1:] @ B]), e, rcond=None)[0]
        yaw, shift = float(x[0]), B @ x[1:]
        k = np.array([[0.0, -up[2], up[1]], [up[2], 0.0, -up[0]], [-up[1], up[0], 0.0]])
        turn = np.eye(3) + np.sin(yaw) * k + (1.0 - np.cos(yaw)) * k @ k
        step = np.eye(4)  # model point q -> c + turn (q - c) + shift, in the object frame
        step[:3, :3] = turn
        step[:3, 3] = renderer.centre - turn @ renderer.centre + shift
        T = T @ step
        if abs(yaw) < yaw_tol and np.linalg.norm(shift) < shift_tol:
            break
    return T
