"""The simulated depth camera's renderer (MuJoCo's OpenGL renderer on EGL) checked against an
independent measurement of the same scene: MuJoCo's ray casting (mj_multiRay) through every pixel
centre; and the self-filter against the geoms the rays hit."""

import copy
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from coopkin.errors import ConfigError
from coopkin.kinematics import ur5_document
from coopkin.sim.scene import SceneSpec, scene_xml
from coopkin.spatial import make_transform, matrix_to_quaternion, rot_z
from coopkin.vision.camera import Intrinsics, look_at
from coopkin.vision.render import DepthRenderer, Window, incidence_angles, window_around
from coopkin.vision.self_filter import SelfFilter
from coopkin.vision.sim_camera import SimDepthCamera

#: Not square pixels, principal point off the centre: a frustum MuJoCo's fovy alone cannot give.
K = Intrinsics(640, 480, 560.0, 530.0, 301.3, 257.8)
#: Arms reaching towards the box, in the camera's view.
REACH = np.array([0.3, -1.2, 1.6, -1.9, -1.57, 0.0])


def rays(mj, d, T, K, geomgroup=None):
    """(depth along the optical axis, incidence angle, geom id) of every pixel by mj_multiRay."""
    r = K.ray_directions().reshape(-1, 3)
    z_per_dist = 1.0 / np.linalg.norm(r, axis=1)
    dirs = np.ascontiguousarray((r * z_per_dist[:, None]) @ T[:3, :3].T)
    n = dirs.shape[0]
    geom, dist, normal = np.zeros(n, np.int32), np.zeros(n), np.zeros(3 * n)
    groups = None if geomgroup is None else np.asarray(geomgroup, np.uint8)
    mujoco.mj_multiRay(mj, d, T[:3, 3], dirs.ravel(), groups, 1, -1, geom, dist, normal, n, 2 * K.z_max)
    depth = np.where(geom >= 0, dist * z_per_dist, np.nan)
    cos = np.abs(np.einsum("ij,ij->i", normal.reshape(-1, 3), dirs))
    shape = (K.height, K.width)
    return depth.reshape(shape), np.arccos(np.clip(cos, 0, 1)).reshape(shape), geom.reshape(shape)


@pytest.fixture(scope="module")
def scene():
    spec = SceneSpec()
    mj = mujoco.MjModel.from_xml_string(scene_xml(spec, ur5_document().with_tool(spec.pad.T_flange_tool())))
    d = mujoco.MjData(mj)
    for name, sign in (("arm1", 1.0), ("arm2", -1.0)):
        for j in range(6):
            d.qpos[mj.joint(f"{name}_joint{j + 1}").qposadr[0]] = REACH[j] * (sign if j == 0 else 1.0)
    T_box = make_transform(rot_z(0.4), [0.05, -0.03, 0.1])
    d.qpos[0:3], d.qpos[3:7] = T_box[:3, 3], matrix_to_quaternion(T_box[:3, :3])
    mujoco.mj_forward(mj, d)
    T_wc = look_at([0.3, -1.25, 0.9], [0.0, 0.0, 0.1])
    return mj, d, T_wc


def test_rendered_depth_agrees_with_ray_casting_on_the_object(scene):
    mj, d, T = scene
    depth, ids = DepthRenderer(mj, K).depth_and_geoms(d, T)
    ref, _, ref_ids = rays(mj, d, T, K)
    box = ref_ids == mj.geom("box_geom").id
    assert box.sum() > 5000  # the box fills a good part of the image
    assert np.abs(depth[box] - ref[box]).max() < 1e-3
    assert np.median(np.abs(depth[box] - ref[box])) < 1e-5
    assert (ids[box] == ref_ids[box]).mean() > 0.995
    assert (ids == ref_ids).mean() > 0.99  # every geom, silhouettes included
    assert (np.isfinite(depth) == np.isfinite(ref)).mean() > 0.995  # capsules drawn as facets
    arms = np.isin(ref_ids, [i for i in range(mj.ngeom) if mj.geom(i).name.startswith("arm")])
    assert arms.sum() > 1000 and np.isfinite(depth[arms]).mean() > 0.99  # the arms occlude as for rays
    # drawn as 16 facets around: a 6 cm radius is off by at most 1.2 mm between its facets' edges
    assert np.nanmedian(np.abs(depth[arms] - ref[arms])) < 1.5e-3


def test_incidence_angles_from_the_depth_image_agree_with_the_surface_normals(scene):
    mj, d, T = scene
    depth = DepthRenderer(mj, K).depth(d, T)
    _, theta_ref, ref_ids = rays(mj, d, T, K)
    theta = incidence_angles(depth, K)
    box = ref_ids == mj.geom("box_geom").id
    err = np.degrees(np.abs(theta - theta_ref))
    assert np.median(err[box]) < 0.05 and np.percentile(err[box], 95) < 1.0
    assert 10.0 < np.degrees(np.median(theta[box])) < 80.0  # faces seen obliquely, not a constant
    assert np.isnan(theta[~np.isfinite(depth)]).all()


def test_geom_groups_limit_what_is_drawn_as_they_limit_the_rays(scene):
    mj, d, T = scene
    group = np.zeros(6, np.uint8)
    group[mj.geom_group[mj.geom("box_geom").id]] = 1
    ids = DepthRenderer(mj, K).depth_and_geoms(d, T, group)[1]
    ref_ids = rays(mj, d, T, K, group)[2]
    assert (ids == ref_ids).mean() > 0.99
    assert set(np.unique(ids)) == set(np.unique(ref_ids))


def test_camera_frames_are_seeded_and_within_the_sensor_range(scene):
    mj, d, T = scene
    a = SimDepthCamera(mj, d, T, K, seed=5).capture(0.0).depth
    b = SimDepthCamera(mj, d, T, K, seed=5).capture(0.0).depth
    c = SimDepthCamera(mj, d, T, K, seed=6).capture(0.0).depth
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c, equal_nan=True)
    ok = a[np.isfinite(a)]
    assert ok.min() >= K.z_min and ok.max() <= K.z_max


def test_self_filter_blanks_the_arms_and_keeps_the_box(scene):
    mj, d, T = scene
    depth = DepthRenderer(mj, K).depth(d, T)
    ref_ids = rays(mj, d, T, K)[2]
    arm_geoms = [i for i in range(mj.ngeom) if mj.geom(i).name.startswith(("arm1_", "arm2_"))]
    arms, box = np.isin(ref_ids, arm_geoms), ref_ids == mj.geom("box_geom").id
    q = np.array([[d.qpos[mj.joint(f"{a}_joint{j + 1}").qposadr[0]] for j in range(6)]
                  for a in ("arm1", "arm2")])
    out = SelfFilter(mj, ["arm1", "arm2"], T, K).apply(depth, q)
    assert arms.sum() > 1000 and np.isnan(out[arms]).mean() > 0.97
    assert np.isfinite(out[box]).mean() > 0.99
    moved = SelfFilter(mj, ["arm1", "arm2"], T, K).apply(depth, q + 0.3)  # wrong joints: wrong pixels
    assert np.isnan(moved[arms]).mean() < 0.9


def test_a_renderer_collected_leaves_the_images_of_the_one_current_intact(scene):
    mj, d, T = scene
    first = DepthRenderer(mj, K).depth(d, T)
    for _ in range(3):  # the renderer before is collected while this one's context is current
        r = DepthRenderer(mj, K)
        np.testing.assert_array_equal(r.depth(d, T), first)


def test_in_place_self_filtering_refuses_an_image_it_cannot_write(scene):
    mj, _, T = scene
    sf = SelfFilter(mj, ["arm1", "arm2"], T, K)
    with pytest.raises(ConfigError, match="float32"):
        sf.apply(np.ones((K.height, K.width)), np.zeros((2, 6)), in_place=True)


def test_a_far_plane_before_the_near_plane_is_refused(scene):
    with pytest.raises(ConfigError, match="far plane"):
        DepthRenderer(scene[0], K, far=0.01)


def test_a_missing_egl_is_a_clear_error_naming_the_packages():
    code = ("import mujoco; from coopkin.vision.render import DepthRenderer;"
            "from coopkin.vision.camera import Intrinsics;"
            "DepthRenderer(mujoco.MjModel.from_xml_string('<mujoco/>'), Intrinsics.from_fov())")
    env = {**os.environ, "PYOPENGL_PLATFORM": "glx"}  # mujoco.egl refuses any other platform
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode != 0
    assert "RendererUnavailable" in res.stderr and "libegl1 libegl-mesa0 libgl1-mesa-dri" in res.stderr


def test_a_window_is_rendered_as_the_same_part_of_the_whole_image(scene):
    mj, d, T = scene
    renderer = DepthRenderer(mj, K)
    w = Window(101, 203, 157, 211)  # odd corners: not on the self-filter's stride
    whole, part = renderer.depth(d, T), renderer.depth(d, T, window=w)
    assert part.shape == (157, 211)
    np.testing.assert_array_equal(np.isfinite(part), np.isfinite(whole[w.slices]))
    assert np.nanmax(np.abs(part - whole[w.slices])) < 1e-5
    theta = SimDepthCamera(mj, d, T, K).true_depth(w)[1]
    # the angles come from neighbours' depth differences: float32 rounding of the depths shows
    ref = incidence_angles(whole, K)[w.slices][1:-1, 1:-1]
    np.testing.assert_allclose(theta[1:-1, 1:-1], ref, atol=1e-3)
    frame = SimDepthCamera(mj, d, T, K, seed=3).capture(0.0, window=w)
    outside = np.ones(whole.shape, bool)
    outside[w.slices] = False
    assert np.isnan(frame.depth[outside]).all() and np.isfinite(frame.depth[w.slices]).mean() > 0.5
    q = np.array([[d.qpos[mj.joint(f"{a}_joint{j + 1}").qposadr[0]] for j in range(6)]
                  for a in ("arm1", "arm2")])
    sf = SelfFilter(mj, ["arm1", "arm2"], T, K)
    a, b = sf.apply(whole, q), sf.apply(whole, q, w)
    np.testing.assert_array_equal(np.isnan(a[w.slices]), np.isnan(b[w.slices]))
    assert np.isnan(a[w.slices]).sum() > np.isnan(whole[w.slices]).sum()  # the window shows an arm
    outside[100:258, 202:414] = False  # the window widened to the self-filter's 2 x 2 blocks
    np.testing.assert_array_equal(b[outside], whole[outside])


def test_the_static_geoms_kept_drawn_give_the_depth_of_everything_drawn_at_once(scene):
    mj, d, T = scene
    renderer = DepthRenderer(mj, K)
    whole = Window(0, 0, K.height, K.width)  # a window draws every geom at once
    layered = renderer.depth(d, T)
    np.testing.assert_array_equal(layered, renderer.depth(d, T, window=whole))
    static = renderer._layer[1]
    # the box moved and the arms' joints turned: the static layer is kept, the depth still exact
    d2 = mujoco.MjData(mj)
    d2.qpos[:] = d.qpos
    d2.qpos[0] += 0.04
    d2.qpos[mj.joint("arm1_joint2").qposadr[0]] += 0.2
    mujoco.mj_forward(mj, d2)
    moved = renderer.depth(d2, T)
    assert renderer._layer[1] is static
    assert not np.array_equal(moved, layered, equal_nan=True)
    np.testing.assert_array_equal(moved, renderer.depth(d2, T, window=whole))
    # a static geom (the table) moved in the model, a geom group hidden, another camera pose:
    # each draws the static layer again
    table = mj.geom("table").id
    mj2 = copy.copy(mj)
    mj2.geom_pos[table, 2] -= 0.05
    r2 = DepthRenderer(mj2, K)
    r2.depth(d, T)
    mujoco.mj_forward(mj2, d2)
    np.testing.assert_array_equal(r2.depth(d2, T), r2.depth(d2, T, window=whole))
    assert not np.array_equal(r2.depth(d2, T), moved, equal_nan=True)
    hidden = np.array([1, 1, 0, 1, 1, 1], np.uint8)  # the pedestals (static)
    np.testing.assert_array_equal(renderer.depth(d2, T, hidden), renderer.depth(d2, T, hidden, whole))
    assert not np.array_equal(renderer.depth(d2, T, hidden), moved, equal_nan=True)
    T2 = T.copy()
    T2[:3, 3] += [0.05, 0.0, 0.02]
    np.testing.assert_array_equal(renderer.depth(d2, T2), renderer.depth(d2, T2, window=whole))


def test_windows_are_clipped_to_the_image_and_bad_ones_refused():
    Kf = Intrinsics.from_fov()
    assert window_around(Kf, np.array([0.0, 0.0, 1.5]), 0.2, 10) == Window(146, 227, 188, 186)
    assert window_around(Kf, np.array([0.0, 0.0, 0.2]), 0.2) is None  # reaches behind the camera
    assert window_around(Kf, np.array([5.0, 0.0, 1.0]), 0.1) is None  # outside the image
    corner = window_around(Kf, np.array([-0.6, -0.5, 1.0]), 0.2)
    assert corner.row == 0 and corner.col == 0
    assert Window(101, 203, 157, 211).strided(2) == Window(50, 101, 79, 106)
    with pytest.raises(ConfigError, match="not inside"):
        Window(400, 0, 100, 10).intrinsics(Kf)


def test_a_frame_filtered_in_a_window_is_completed_to_the_whole_filter_once(scene):
    from coopkin.experiments.camera_loop import _ArmFilter

    mj, d, T = scene
    depth = DepthRenderer(mj, K).depth(d, T)
    q = np.array([[d.qpos[mj.joint(f"{a}_joint{j + 1}").qposadr[0]] for j in range(6)]
                  for a in ("arm1", "arm2")])
    sf = SelfFilter(mj, ["arm1", "arm2"], T, K)
    whole = sf.apply(depth, q)
    arms = _ArmFilter(sf, lambda: q, complete=True)
    frame = depth.copy()
    part = arms(frame, Window(101, 203, 157, 211))
    assert part is frame  # a captured frame is filtered in place
    assert np.isnan(part).sum() < np.isnan(whole).sum()  # arms outside the window are still there
    assert arms.complete(depth) is depth  # not the filtered frame: left as it is
    done = arms.complete(part)
    np.testing.assert_array_equal(done, whole)
    assert arms.complete(part) is done  # completed once, for every reader of that frame
    full = arms(depth.copy(), None)
    np.testing.assert_array_equal(full, whole)
    assert arms.complete(full) is full
