"""Randomized perception scenes and verified global localization (a small subset of
benchmarks/bench_localization.py: scenes where the FPFH localizer answered "ok" with a wrong pose)."""

import numpy as np
import pytest

from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, judge, render, sample_scene
from coopkin.vision.verified import VerifiedLocalizer
from coopkin.vision.verify import ModelRenderer, verify

#: Seeds where today's FPFH localizer (coopkin.vision.localize.Localizer) answered "ok" with a wrong
#: pose (a 90 deg flip of a non-cubic box, a look-alike box or an arm link) or "ok" beside an
#: identical twin (seed 20). Measured with benchmarks/bench_localization.py --legacy: 7 of 7 false ok.
FALSE_OK_BEFORE = (1, 2, 3, 5, 11, 20, 29)


@pytest.fixture(scope="module")
def hard_scenes():
    return [(s, render(s)) for s in map(sample_scene, FALSE_OK_BEFORE)]


def test_scenes_are_seeded_and_honour_their_variation_ranges():
    a, b = sample_scene(7), sample_scene(7)
    np.testing.assert_array_equal(render(a).depth, render(b).depth)
    for seed in range(12):
        s = sample_scene(seed, label=False)
        assert 0.8 <= s.distance <= 2.5 and 15.0 <= s.elevation_deg <= 70.0
        assert s.occlusion <= 0.5 + 1e-9
        size = np.sort(2 * s.obj.half_extent)
        assert size[2] / size[0] <= 3.0 + 1e-9
        for d in s.distractors:
            if d.parts is s.obj.parts:
                assert s.twin and s.expected == "ambiguous"
            elif s.kind == "box":
                diff = np.abs(2 * d.half_extent - 2 * s.obj.half_extent)
                assert diff.max() >= 0.02 - 1e-9


def test_verification_prefers_the_true_pose_to_flips_and_offsets():
    scene = sample_scene(8)  # a 0.26 x 0.16 x 0.24 m box, 1.6 m away
    frame = render(scene)
    model = scene.model()
    ren = ModelRenderer(model)
    T_wc = scene.T_world_camera
    n = T_wc[:3, :3].T @ [0.0, 0.0, 1.0]
    plane = np.append(n, T_wc[2, 3])
    T = scene.T_camera_object
    true = verify(ren, frame.depth, frame.intrinsics, T, plane)
    assert true.score > 0.95 and true.coverage > 0.9
    flip = T.copy()
    flip[:3, :3] = T[:3, :3] @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    off = T.copy()
    off[:3, 3] += T[:3, :3] @ [0.03, 0.0, 0.0]
    for wrong in (flip, off):
        v = verify(ren, frame.depth, frame.intrinsics, wrong, plane)
        assert v.score < true.score - 0.05
        assert v.see_through + v.unexplained > 0


def test_no_wrong_pose_is_called_ok_where_the_fpfh_localizer_failed(hard_scenes):
    right = false_ok = 0
    for scene, frame in hard_scenes:
        model = scene.model()
        res = VerifiedLocalizer(model).localize(frame)
        j = judge(scene, res.status, res.T_camera_object, model.symmetries)
        right += j["right"]
        false_ok += j["false_ok"]
        if res.status == "ok":
            assert j["position_error_mm"] <= RIGHT_MM and j["rotation_error_deg"] <= RIGHT_DEG
    assert false_ok == 0
    # The FPFH localizer was right in none of them; this one is right in 5 of 7 (the others are
    # "not found" just below the score threshold).
    assert right >= 5


def test_localization_without_the_camera_pose_finds_the_support_plane(hard_scenes):
    scene, frame = hard_scenes[0]
    model = scene.model()
    res = VerifiedLocalizer(model).localize(frame, use_pose=False)
    up = frame.T_world_camera[2, :3]
    assert res.plane is not None and res.plane[:3] @ up > 0.99
    assert judge(scene, res.status, res.T_camera_object, model.symmetries)["right"]


def test_empty_and_all_nan_frames_give_a_status_not_a_pose(hard_scenes):
    scene, frame = hard_scenes[0]
    loc = VerifiedLocalizer(scene.model())
    res = loc.localize_depth(np.full_like(frame.depth, np.nan), frame.intrinsics)
    assert res.status == "empty frame" and res.T_camera_object is None


@pytest.mark.parametrize("wrong", ["90 deg flip", "3 cm offset", "look-alike"])
def test_tracker_leaves_a_consistent_but_wrong_pose_within_one_second(wrong):
    from coopkin.spatial import transform_inverse
    from coopkin.vision.scenes import camera
    from coopkin.vision.tracker import ParticleTracker

    scene = sample_scene(8)  # a 0.26 x 0.16 x 0.24 m box and a look-alike 20-60 mm off in one dimension
    model = scene.model()
    cam = camera(scene)
    T = scene.T_camera_object
    T0 = T.copy()
    if wrong == "90 deg flip":
        T0[:3, :3] = T[:3, :3] @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    elif wrong == "3 cm offset":
        T0[:3, 3] += T[:3, :3] @ [0.03, 0.0, 0.0]
    else:
        T0 = transform_inverse(scene.T_world_camera) @ scene.distractors[-1].T_world
    trk = ParticleTracker(model, VerifiedLocalizer(model))
    trk.initialize(T0, 0.0)
    right_from = None
    for k in range(1, 31):
        res = trk.update(cam.capture(k / 30))
        j = judge(scene, "ok", res.T_camera_object, model.symmetries)
        ok = j["position_error_mm"] <= RIGHT_MM and j["rotation_error_deg"] <= RIGHT_DEG
        right_from = (right_from or k / 30) if ok else None
    # Right, and still right over the last frames, within the first second of video.
    assert right_from is not None and right_from <= 25 / 30


def test_grasp_is_refused_before_motion_when_the_estimate_is_uncertain():
    from coopkin.spatial import make_transform
    from coopkin.vision.decide import Verified
    from coopkin.vision.pipeline import (
        CameraEstimate,
        GraspRefused,
        ObjectEstimate,
        check_graspable,
        localize_object,
    )

    amb = Verified("ambiguous", None, 0.99, 1.0, 0.98, 0.1, 4, None)
    with pytest.raises(GraspRefused, match=r"'ambiguous' \(score 0.990, best rival 0.980"):
        check_graspable(ObjectEstimate(None, amb, float("inf"), float("inf")))
    T = make_transform(p=[0.1, 0.0, 0.1])
    ok = Verified("ok", T, 1.0, 1.0, 0.2, 0.1, 4, None)
    with pytest.raises(GraspRefused, match=r"5\.0 mm / 0\.50 deg exceeds"):
        check_graspable(ObjectEstimate(T, ok, 5.0, 0.5))
    assert check_graspable(ObjectEstimate(T, ok, 2.0, 0.5)) is T
    # The world pose comes from the estimated camera pose, not the one the simulator put in the frame.
    scene = sample_scene(8)
    frame = render(scene)
    shift = make_transform(p=[0.004, 0.0, 0.0])
    cam = CameraEstimate(scene.T_world_camera @ shift, 0.5, 0.05, None)
    est = localize_object(VerifiedLocalizer(scene.model()), frame, cam)
    T_true = scene.T_world_camera @ shift @ scene.T_camera_object
    assert np.linalg.norm(est.T_world_object[:3, 3] - T_true[:3, 3]) < 0.004


def test_a_model_inside_a_longer_box_is_contradicted_by_its_own_bulge():
    """A model smaller than the box, placed inside it: the box's surface in front of the model's
    (the same segment) counts against it, and the paired evidence prefers the true model decisively."""
    from dataclasses import replace

    from coopkin.vision.decide import paired_z
    from coopkin.vision.verify import segment_mask

    scene = sample_scene(8)
    frame = render(scene)
    ren = ModelRenderer(scene.model())
    T = scene.T_camera_object
    n = scene.T_world_camera[:3, :3].T @ [0.0, 0.0, 1.0]
    plane = np.append(n, scene.T_world_camera[2, 3])
    K = frame.intrinsics
    pts = K.ray_directions() * frame.depth[..., None]
    seg = segment_mask(pts[np.isfinite(frame.depth)][::50], K, 0.012)  # every object is one segment
    true = verify(ren, frame.depth, K, T, plane, segment=seg)
    model = scene.model()
    small = ModelRenderer(replace(model, vertices=0.8 * model.vertices))  # 80 % about the box centre
    inside = verify(small, frame.depth, K, T, plane, segment=seg)
    assert true.bulge == 0 or true.bulge < 0.02 * true.agree
    assert inside.bulge > 0.1 * inside.agree and inside.score < true.score - 0.1
    assert paired_z(true, inside) > 10.0


def test_a_lookalike_whose_differing_side_is_out_of_view_is_labelled_ambiguous():
    """The ground-truth label (scoring only): seed 68's second look-alike, 33 mm longer, is cut by
    the image border where it differs, so the right answer is ``ambiguous``; seed 8's look-alike,
    30 mm shorter and in full view, is not."""
    from coopkin.vision.indistinct import placements

    scene = sample_scene(68)
    assert scene.indistinct == (1,) and not scene.twin and scene.expected == "ambiguous"
    unlabelled = sample_scene(68, label=False)  # the same scene, not searched for look-alikes
    assert unlabelled.indistinct == () and unlabelled.expected == "ok"
    np.testing.assert_array_equal(unlabelled.distractors[1].T_world, scene.distractors[1].T_world)
    ok = sample_scene(8)
    assert ok.indistinct == () and ok.expected == "ok"
    # A box model in a box 33 mm longer along one axis: anchored at either end of that axis.
    d = scene.distractors[1]
    T = placements(scene.model(), d.half_extent)
    k = int(np.argmax(np.abs(2 * d.half_extent - 2 * scene.obj.half_extent)))
    assert len(T) == 2
    np.testing.assert_allclose(sorted(t[k, 3] for t in T), [-0.0163, 0.0163], atol=2e-4)


def test_a_model_fitted_inside_a_bigger_box_leaves_part_of_its_segment_unexplained():
    """Seed 8's box (0.26 x 0.16 x 0.24 m): the true model explains its whole segment; a model
    30 mm shorter along the box's longest axis, at the same pose, leaves the rest unexplained."""
    from dataclasses import replace

    from coopkin.vision.camera import backproject
    from coopkin.vision.verify import segment_explained

    scene = sample_scene(8)
    frame = render(scene)
    model = scene.model()
    K, T = frame.intrinsics, scene.T_camera_object
    n = scene.T_world_camera[:3, :3].T @ [0.0, 0.0, 1.0]
    plane = np.append(n, scene.T_world_camera[2, 3])
    pts = backproject(frame.depth, K, stride=2)
    pts = pts[np.isfinite(pts).all(axis=1)]
    local = (pts - T[:3, 3]) @ T[:3, :3]
    on_box = np.all(np.abs(local) <= scene.obj.half_extent + 0.01, axis=1)
    seg = pts[on_box & (pts @ plane[:3] + plane[3] > 0.01)]
    assert segment_explained(ModelRenderer(model), seg, K, T, plane) > 0.98
    V = model.vertices.copy()
    V[:, 0] *= (0.26 - 0.03) / 0.26
    short = ModelRenderer(replace(model, vertices=V))
    assert segment_explained(short, seg, K, T, plane) < 0.95


#: Calibration seeds (never reported) where the previous localizer (main at 7255b03, its default
#: thresholds) was wrong: look-alike rivals that the new evidence sets apart (10015, 10030, 10087,
#: 10102, 10109: it called them ambiguous), a near pad blanking part of the box (10050), a face at
#: grazing incidence (10082), a hypothesis that missed its box (10119), and an identical twin beside
#: an object an occluder cuts in two (10248), which it called ok. The previous localizer: 0 of 9
#: right (its records from bench_localization.py --calibrate on seeds 10000-10299, last session).
#: (10230, a twin merged with a neighbour, was right too until the camera's noise draws changed in
#: 0a4cef3; with the new draws its twin's pose is not found: a known defect, README.)
WRONG_BEFORE = (10015, 10030, 10050, 10082, 10087, 10102, 10109, 10119, 10248)


def test_the_new_evidence_gets_right_the_scenes_the_previous_localizer_got_wrong():
    right = false_ok = 0
    for seed in WRONG_BEFORE:
        scene = sample_scene(seed)
        model = scene.model()
        res = VerifiedLocalizer(model).localize(render(scene))
        j = judge(scene, res.status, res.T_camera_object, model.symmetries)
        right += j["right"]
        false_ok += j["false_ok"]
    assert false_ok == 0
    assert right >= 8  # 9 of 9 measured
