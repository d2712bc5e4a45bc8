"""The tracker's compiled per-frame path against the plain implementations it replaces."""

import numpy as np
from scipy.spatial.transform import Rotation

from coopkin.spatial import (
    make_transform,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rot_x,
    rot_z,
    transform_inverse,
)
from coopkin.vision.camera import Intrinsics, backproject
from coopkin.vision.icp import icp_point_to_plane
from coopkin.vision.model import box_model, l_block_model, rotation_error_deg
from coopkin.vision.se3 import mean_rotation, quaternions, so3_exp, so3_log
from coopkin.vision.track_kernels import (
    ClosestPointGrid,
    depth_log_likelihood,
    facing_points,
    icp_grid,
    measurement_distance,
    roi_points,
)

K = Intrinsics.from_fov()


def _seen(model, T_true: np.ndarray, rng, outliers: int = 0) -> np.ndarray:
    """Camera-frame points of the model faces facing the camera at T_true, 0.5 mm noise, plus a
    plate 8 mm in front of the object (an occluder ICP must not follow)."""
    pc = model.points @ T_true[:3, :3].T + T_true[:3, 3]
    facing = np.einsum("ij,ij->i", model.normals @ T_true[:3, :3].T, -pc) > 0
    pts = pc[facing] + rng.normal(scale=0.0005, size=pc[facing].shape)
    c = T_true[:3, 3]
    xy = c[:2] + rng.uniform(-0.05, 0.05, (outliers, 2))
    plate = np.column_stack([xy, np.full(outliers, c[2] - model.radius - 0.008)])
    return np.vstack([pts, plate])


def test_grid_icp_finds_the_true_pose_like_the_kd_tree_icp():
    rng = np.random.default_rng(3)
    for model in (box_model((0.2, 0.15, 0.1), 3000), l_block_model(3000)):
        T_true = make_transform(rot_x(0.6) @ rot_z(0.5), [0.25, -0.2, 1.1])  # three faces in view
        scene = _seen(model, T_true, rng, outliers=300)
        T0 = transform_inverse(T_true @ make_transform(rot_z(0.03), [0.005, -0.004, 0.003]))
        grid = ClosestPointGrid.build(model.points, 0.012)
        m = model
        fit = icp_grid(scene, grid, m.points, m.normals, T0, 0.012, 30, 0.006, 1e-8)
        fast = transform_inverse(fit.T_object_camera)
        ref = transform_inverse(icp_point_to_plane(scene, m.points, m.normals, T0, (0.012,), 30, tukey=0.006))
        assert 0.35e-3 < np.sqrt(fit.residual_ms) < 0.65e-3  # the 0.5 mm noise, the plate weighted out
        assert np.linalg.eigvalsh(fit.hessian)[0] > 0  # three faces constrain all six directions
        for T in (fast, ref):
            assert 1e3 * np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.3
            assert rotation_error_deg(T_true[:3, :3], T[:3, :3], np.eye(3)[None]) < 0.2
        start = 1e3 * np.linalg.norm(transform_inverse(T0)[:3, 3] - T_true[:3, 3])
        assert start > 5.0


def test_roi_points_are_the_backprojected_pixels_near_the_centre():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.8, 1.6, (K.height, K.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = np.nan
    centre, radius = np.array([0.05, -0.02, 1.2]), 0.15
    got = roi_points(depth, K, centre, radius, 1)
    ref = backproject(depth, K)
    ref = ref[np.linalg.norm(ref - centre, axis=1) < radius]
    assert got.shape[0] > 100
    assert np.allclose(np.sort(got, axis=0), np.sort(ref, axis=0))
    assert abs(roi_points(depth, K, centre, radius, 2).shape[0] / got.shape[0] - 0.25) < 0.05
    plane = np.array([0.0, 0.1, -1.0, 1.2])  # through the region, tilted, not unit (taken as it is)
    above = roi_points(depth, K, centre, radius, 1, plane, 0.003, 0.0025)
    keep = ref @ plane[:3] + plane[3] > 0.003 + 0.0025 * ref[:, 2] ** 2
    assert 0 < keep.sum() < keep.size
    assert np.allclose(np.sort(above, axis=0), np.sort(ref[keep], axis=0))


def test_depth_likelihood_matches_the_vectorised_reference():
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.9, 1.3, (K.height, K.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    pts = box_model((0.2, 0.15, 0.1), 200).points
    n = 50
    R = so3_exp(rng.normal(scale=1.0, size=(n, 3)))
    p = np.array([0.0, 0.0, 1.1]) + rng.normal(scale=0.3, size=(n, 3))  # some particles leave the image
    s, margin, miss, hidden = 0.006, 0.015, -4.5, -1.0
    ll, match = depth_log_likelihood(depth, K, R, p, pts, s, margin, miss, hidden)
    P = np.swapaxes(R @ pts.T, 1, 2) + p[:, None, :]
    z = P[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(K.fx * P[..., 0] / z + K.cx)
        v = np.rint(K.fy * P[..., 1] / z + K.cy)
    inside = (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height) & (z > 0)
    zm = np.full(z.shape, np.nan)
    zm[inside] = depth[v[inside].astype(int), u[inside].astype(int)]
    r = zm - z
    used = np.isfinite(r) & (r >= -margin)
    ref = np.where(used, np.maximum(-0.5 * (r / s) ** 2, miss), hidden)
    ref = np.where(inside, ref, miss).sum(axis=1)
    judged = inside & used  # hidden points (occluded, no depth) do not lower the match fraction
    ref_match = (judged & (np.abs(r) < 2 * s)).sum(axis=1) / np.maximum(judged.sum(axis=1), 1)
    assert 0 < inside.mean() < 1 and (inside & ~used).any()
    assert np.allclose(ll, ref) and np.allclose(match, ref_match)


def _rotations(rng) -> np.ndarray:
    """Random rotations and the hard cases: half turns, just below them, near the identity."""
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    w = np.vstack([rng.normal(size=(500, 3)), axes * np.pi, axes * (np.pi - 1e-7), axes * 1e-9,
                   np.zeros((1, 3))])
    return Rotation.from_rotvec(w).as_matrix()


def test_compiled_rotations_match_scipy_at_half_turns_and_the_identity():
    rng = np.random.default_rng(4)
    R = _rotations(rng)
    q, ref = quaternions(R), matrix_to_quaternion(R)
    assert np.all(q[:, 0] >= 0) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    # The same quaternion (at a half turn w = 0 and q, -q are both the package's answer).
    assert np.minimum(np.abs(q - ref).max(axis=1), np.abs(q + ref).max(axis=1)).max() < 1e-12
    w = so3_log(R)
    assert np.abs(so3_exp(w) - R).max() < 1e-12
    assert np.linalg.norm(w, axis=1).max() <= np.pi + 1e-12
    assert np.abs(so3_exp(w) - Rotation.from_rotvec(w).as_matrix()).max() < 1e-12
    weights = rng.random(60)
    Q = matrix_to_quaternion(R[:60]) * np.sqrt(weights)[:, None]
    M_ref = quaternion_to_matrix(np.linalg.eigh(Q.T @ Q)[1][:, -1])
    assert np.abs(mean_rotation(R[:60], weights) - M_ref).max() < 1e-12


def test_facing_points_are_the_nearest_facing_point_per_cell():
    rng = np.random.default_rng(5)
    for model in (box_model((0.2, 0.15, 0.1), 3000), l_block_model(3000)):
        for _ in range(20):
            R = so3_exp(rng.normal(size=(1, 3)) * 2)[0]
            p = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.6, 2.5)]
            pc = model.points @ R.T + p
            facing = np.nonzero(np.einsum("ij,ij->i", model.normals @ R.T, -pc) > 0)[0]
            cell = 0.01 / 1.5
            uv = np.floor(pc[facing, :2] / pc[facing, 2:3] / cell).astype(np.int64)
            key = uv[:, 0] * 1_000_003 + uv[:, 1]
            order = np.argsort(pc[facing, 2])
            _, first = np.unique(key[order], return_index=True)
            got = facing_points(model.points, model.normals, R, p, cell)
            assert 20 < got.size < facing.size
            assert np.array_equal(got, facing[order[first]])


def test_measurement_distance_is_the_mahalanobis_distance_of_the_step():
    rng = np.random.default_rng(6)
    n = 100
    R = so3_exp(rng.normal(scale=0.4, size=(n, 3)))
    p = rng.normal(scale=0.02, size=(n, 3))
    R_m, p_m = so3_exp(rng.normal(size=(1, 3)))[0], rng.normal(size=3)
    A = rng.normal(size=(6, 6))
    info = A @ A.T
    # T_object_camera(particle) T_camera_object(measurement) = [R^T R_m, R^T (p_m - p)].
    delta = np.hstack([Rotation.from_matrix(np.swapaxes(R, 1, 2) @ R_m).as_rotvec(),
                       np.einsum("kji,kj->ki", R, p_m - p)])
    ref = np.einsum("ki,ij,kj->k", delta, info, delta)
    assert np.allclose(measurement_distance(R, p, R_m, p_m, info), ref, rtol=1e-12)
