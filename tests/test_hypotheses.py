"""Pose hypotheses of global localization: the support plane, resting poses anchored at a seen end."""

import numpy as np
import open3d as o3d
import pytest

from coopkin.spatial import transform_inverse
from coopkin.vision.camera import Intrinsics
from coopkin.vision.hypotheses import distinct_turns, level, open_ends, resting_poses, support_plane
from coopkin.vision.model import box_model, rotation_error_deg
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, judge, render, sample_scene
from coopkin.vision.verified import VerifiedLocalizer

SIZE = (0.10, 0.25, 0.08)


def _box_faces(y_max: float, spacing: float = 0.004) -> np.ndarray:
    """Points of the top face and the -x side of a SIZE box centred above the origin on z = 0,
    with nothing seen beyond ``y_max`` (an occluder hides that end)."""
    hx, hy, hz = np.divide(SIZE, 2)
    x, y = np.meshgrid(np.arange(-hx, hx, spacing), np.arange(-hy, y_max, spacing))
    top = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 2 * hz)])
    y, z = np.meshgrid(np.arange(-hy, y_max, spacing), np.arange(spacing, 2 * hz, spacing))
    side = np.column_stack([np.full(y.size, -hx), y.ravel(), z.ravel()])
    return np.vstack([top, side])


def _centre_errors(poses: list[list[np.ndarray]]) -> np.ndarray:
    """Distance [m] of each pose's box centre from the true one (0, 0, SIZE[2] / 2)."""
    return np.array([np.linalg.norm(T[:3, 3] - [0.0, 0.0, SIZE[2] / 2]) for g in poses for T in g])


def test_a_box_cut_by_an_occluder_gets_a_start_at_its_seen_end():
    model = box_model(SIZE)
    turns = distinct_turns(model.symmetries)
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    cut = _box_faces(y_max=0.04)  # 85 mm of the 250 mm hidden
    anchored = resting_poses(model, turns, cut, plane, slack=0.03)
    centred = resting_poses(model, turns, cut, plane, slack=0.03, anchor=1.0)
    assert all(len(g) == 1 for g in centred)
    assert _centre_errors(centred).min() > 0.03  # the centred start is half the hidden length off
    assert _centre_errors(anchored).min() < 0.004
    whole = resting_poses(model, turns, _box_faces(y_max=0.125), plane, slack=0.03)
    assert _centre_errors(whole).min() < 0.004


def test_a_pose_tilted_by_icp_is_levelled_about_the_model_centre():
    n = np.array([0.0, -0.6, -0.8])
    plane = np.append(n, 1.2)  # n towards the camera at the origin
    x = np.cross(n, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    tilted = np.eye(4)
    tilt = o3d.geometry.get_rotation_matrix_from_xyz([0.03, -0.02, 0.5])
    tilted[:3, :3] = tilt @ np.column_stack([x, np.cross(n, x), n])  # model z near the normal
    tilted[:3, 3] = [0.1, -0.2, 1.3]
    centre = np.array([0.01, 0.02, 0.05])
    out = level(tilted, plane, centre)
    assert out[:3, 2] @ n == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(out[:3, :3] @ centre + out[:3, 3], tilted[:3, :3] @ centre + tilted[:3, 3])
    turn = out[:3, :3] @ tilted[:3, :3].T  # the least rotation: by the tilt's angle, nothing more
    angle = np.arccos(np.clip((np.trace(turn) - 1) / 2, -1.0, 1.0))
    assert angle == pytest.approx(np.arccos(tilted[:3, 2] @ n), abs=1e-9) and angle > 0.01
    np.testing.assert_allclose(level(out, plane, centre), out, atol=1e-12)


def test_an_end_hidden_by_an_occluder_is_open_and_an_end_beside_the_table_is_not():
    # Looking straight down at a table 1.5 m away: a box's top face 0.1 m above it spans
    # x in [-0.1, 0.1] m, y in [-0.05, 0.05] m; a pad 1.0 m away hides everything beyond x = 0.04 m.
    K = Intrinsics.from_fov()
    ray = K.ray_directions()
    depth = np.full(ray.shape[:2], 1.5)
    x, y = ray[..., 0] * 1.4, ray[..., 1] * 1.4
    top = (np.abs(x) <= 0.1) & (np.abs(y) <= 0.05)
    depth[top] = 1.4
    pad = (ray[..., 0] * 1.0 >= 0.04) & (ray[..., 0] * 1.0 <= 0.3) & (np.abs(ray[..., 1]) <= 0.2)
    depth[pad] = 1.0
    seen = top & ~pad
    points = ray[seen] * depth[seen][:, None]
    plane = np.array([0.0, 0.0, -1.0, 1.5])
    R0 = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], plane[:3]])
    ends = open_ends(points, R0, plane, depth, K, tol=0.01)
    np.testing.assert_array_equal(ends, [[False, True], [False, False]])
    depth[pad] = np.nan  # a pad nearer than the sensor's range: no return, it may hide the end too
    np.testing.assert_array_equal(open_ends(points, R0, plane, depth, K, tol=0.01), ends)


def test_the_support_plane_is_found_from_a_sample_and_refitted_on_every_point():
    rng = np.random.default_rng(3)
    table = np.column_stack([rng.uniform(-0.8, 0.8, (60000, 2)), rng.normal(0.0, 0.003, 60000)])
    box = _box_faces(y_max=0.125) + [0.1, 0.2, 0.0]
    tilt = o3d.geometry.get_rotation_matrix_from_xyz([0.4, 0.1, 0.0])
    pts = np.vstack([table, box]) @ tilt.T + [0.0, 0.0, 1.5]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    up = tilt @ [0.0, 0.0, -1.0]  # the camera at the origin looks at the table from above
    a, inl = support_plane(pcd, 0.012, up)
    b, inl_b = support_plane(pcd, 0.012, up)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(inl, inl_b)
    assert np.degrees(np.arccos(min(1.0, a[:3] @ up))) < 0.2
    assert abs(a[:3] @ [0.0, 0.0, 1.5] + a[3]) < 1e-3  # the table's centre is on it
    assert np.count_nonzero(inl < 60000) > 0.99 * 60000 and np.count_nonzero(inl >= 60000) < 0.1 * len(box)


def _judged(seed: int):
    """Seed ``seed``'s scene localized, and the answer judged against the truth (scenes.judge)."""
    scene = sample_scene(seed)
    model = scene.model()
    res = VerifiedLocalizer(model).localize(render(scene))
    return res, judge(scene, res.status, res.T_camera_object, model.symmetries)


def test_an_occluded_box_smaller_in_view_than_its_lookalikes_is_found():
    # Seed 2: a 0.10 x 0.27 x 0.10 m box 1.9 m away with a fifth hidden: centred on what is seen,
    # ICP stayed 21 mm off along the hidden length (main at da9ebc9: "object not found").
    res, j = _judged(2)
    assert j["right"], (res.status, j)
    assert j["position_error_mm"] <= RIGHT_MM and j["rotation_error_deg"] <= RIGHT_DEG


def test_the_tops_of_boxes_as_tall_as_the_object_are_not_the_support_plane():
    # Seed 267: the object and three look-alikes, all 0.11 m tall, on a table seen from 1.06 m; their
    # tops made a plane with more than a quarter of the table's inliers, and being the highest it was
    # taken for the support (main at 261582d: "object not found").
    rng = np.random.default_rng(4)
    table = np.column_stack([rng.uniform(-0.8, 0.8, (40000, 2)), rng.normal(0.0, 0.003, 40000)])
    tops = np.column_stack([rng.uniform(-0.6, 0.6, (12000, 2)), np.full(12000, 0.11)])
    pts = np.vstack([table, tops]) + [0.0, 0.0, -1.5]  # the camera at the origin looks down
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    up = np.array([0.0, 0.0, 1.0])
    highest, _ = support_plane(pcd, 0.012, up)
    assert abs(highest[3] - 1.39) < 1e-3  # without min_rise: the tops
    plane, inl = support_plane(pcd, 0.012, up, min_rise=0.2)
    assert abs(plane[3] - 1.5) < 1e-3 and np.count_nonzero(inl < 40000) > 0.99 * 40000


def test_the_pieces_of_a_block_cut_by_a_pad_are_not_ranked_behind_specks():
    # Seed 82: a T block 2.4 m away, a third hidden by a pad, seen as two pieces of about 100 points;
    # by |seen size - model diagonal| alone they ranked 16th and 17th of 23 segments, behind specks
    # of 15-50 noisy points, and the max_segments cut dropped them (261582d: "object not found").
    res, j = _judged(82)
    assert j["right"], (res.status, j)


def _near(T_camera_solid: np.ndarray, res, symmetries: np.ndarray) -> bool:
    """Whether a hypothesis lies within the right-answer bounds of the solid at T_camera_solid."""
    for h in res.hypotheses:
        err = 1e3 * np.linalg.norm(h.T_camera_object[:3, 3] - T_camera_solid[:3, 3])
        if err <= RIGHT_MM and rotation_error_deg(T_camera_solid[:3, :3], h.T_camera_object[:3, :3],
                                                  symmetries) <= RIGHT_DEG:
            return True
    return False


def _twin_localized(seed: int):
    """Seed ``seed``'s scene localized, its twin (the first distractor) among the hypotheses."""
    scene = sample_scene(seed)
    model = scene.model()
    res = VerifiedLocalizer(model).localize(render(scene))
    T_twin = transform_inverse(scene.T_world_camera) @ scene.distractors[0].T_world
    assert _near(T_twin, res, model.symmetries)
    return res


def test_a_far_twin_that_a_finer_split_shatters_into_stripes_gets_its_own_pose():
    # Seed 35: an identical twin 2.1 m away touched by an arm link: the segment is too big, and its
    # split at 12 mm cut the twin (points 11-15 mm apart there) into ~30 stripes; no stripe gave its
    # pose, nothing competed with the object's, and the answer was a false "ok" (d06a3ae).
    assert _twin_localized(35).status == "ambiguous"


def test_a_twin_under_an_arm_link_is_found_by_its_top_face():
    # Seed 254: the twin 0.56 m away, mostly nearer than the sensor's range, an arm link lying on
    # it: the two stay one segment at every split distance, and the twin had no hypothesis (d06a3ae).
    _twin_localized(254)


def test_noise_fragments_merged_beside_a_hidden_lookalike_are_no_rival():
    # Seed 41: merging every fragment of a split segment that fits made 49 noisy points beside a
    # look-alike hidden to a third one segment; a pose on it scored 0.997 and made the right
    # answer ambiguous. Merged fragments count only when they add up to more than a speck.
    res, j = _judged(41)
    assert j["right"], (res.status, j)


def test_the_fragments_of_a_split_segment_stay_candidates_beside_their_merged_groups():
    # Seed 101: a T block's fragment merged with a neighbour's into one group that still fit; with
    # only the groups kept, no pose explained its segment ("object not found"; right at d06a3ae).
    res, j = _judged(101)
    assert j["right"], (res.status, j)
