"""The tracker's orientation-rival check: a start turned 90 degrees that the depth image scores as
high as the right pose (an occluder hides the faces that differ) leaves part of the object's points
unexplained, and a turn of it that explains them replaces it; a right pose is never replaced."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, rot_z
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, camera, judge, sample_scene
from coopkin.vision.track_rivals import RivalTurns, explained, slid
from coopkin.vision.tracker import ParticleTracker, TrackerParams
from coopkin.vision.verified import VerifiedLocalizer
from coopkin.vision.verify import verify


@pytest.fixture(scope="module")
def setup():
    # A 0.09 x 0.11 x 0.09 m box 0.84 m away, 28 % hidden by an occluder (the tracking benchmark's
    # heavy-occlusion sequence 7512, still).
    scene = sample_scene(7512, twin_probability=0.0, occlusion_probability=1.0, distance=(0.8, 1.5))
    return scene, scene.model(), camera(scene)


def _right(scene, model, T) -> bool:
    j = judge(scene, "ok", T, model.symmetries)
    return j["position_error_mm"] <= RIGHT_MM and j["rotation_error_deg"] <= RIGHT_DEG


def _track(setup, T0, params, frames):
    _, model, cam = setup
    trk = ParticleTracker(model, VerifiedLocalizer(model), params)
    trk.initialize(T0, 0.0)
    return trk, [trk.update(cam.capture(k / 30)) for k in range(1, frames + 1)]


def test_without_the_rival_check_the_turned_start_is_kept_for_nine_frames(setup):
    """The depth image alone does not reject the fitted turn (its checks pass, the global
    localization asked in doubt comes only at the 10th frame); it explains too little."""
    scene, model, cam = setup
    turned = scene.T_camera_object @ make_transform(rot_z(np.pi / 2))
    trk, res = _track(setup, turned, TrackerParams(explain_every=0), 9)
    assert all(r.status == "tracking" and not _right(scene, model, r.T_camera_object) for r in res)
    assert explained(trk.measure, cam.capture(10 / 30), trk.estimate, trk.plane) < 0.95


def test_a_turned_start_is_replaced_by_the_turn_that_explains_the_object(setup):
    scene, model, _ = setup
    turned = scene.T_camera_object @ make_transform(rot_z(np.pi / 2))
    _, res = _track(setup, turned, TrackerParams(), 12)
    assert res[0].status == "relocalized"
    assert all(_right(scene, model, r.T_camera_object) for r in res[1:])


def test_the_right_pose_is_never_replaced_and_its_best_rival_explains_less(setup):
    scene, model, cam = setup
    trk, res = _track(setup, scene.T_camera_object, TrackerParams(explain_every=1), 12)
    assert all(r.status == "tracking" and _right(scene, model, r.T_camera_object) for r in res)
    frame = cam.capture(13 / 30)
    own = explained(trk.measure, frame, trk.estimate, trk.plane)
    rival = RivalTurns(trk.measure).best(frame, trk.estimate, trk.plane)
    assert own >= 0.975 and rival.explained < own
    v = verify(trk.renderer, frame.depth, frame.intrinsics, trk.estimate, trk.plane, 1500)
    assert v.score >= 0.95


def test_a_pose_slid_along_its_weak_translation_is_moved_back_by_the_verification(setup):
    """The box's x is the translation the ICP leaves weak here (its +x end hidden, its -x face seen
    at a grazing angle); 8 mm off along it, the verification prefers the pose moved back."""
    scene, model, cam = setup
    trk, _ = _track(setup, scene.T_camera_object, TrackerParams(), 2)
    frame = cam.capture(3 / 30)
    params = trk.params
    assert trk._weak is not None and abs(trk._weak[0]) > 0.9
    off = scene.T_camera_object @ make_transform(p=[-0.008, 0.0, 0.0])
    v = verify(trk.renderer, frame.depth, frame.intrinsics, off, trk.plane, params.verify_rays)
    best = slid(trk.measure, frame, off, np.array([1.0, 0.0, 0.0]), params.slide_offsets, trk.plane)
    assert best.score >= v.score + params.slide_gain
    assert _right(scene, model, best.T_camera_object)
    assert np.linalg.norm(best.T_camera_object[:3, 3] - scene.T_camera_object[:3, 3]) < 0.002
