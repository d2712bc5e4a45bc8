"""The tracker's resting check: behind an occluder the ICP can keep a box tilted by a few degrees and
floating a few millimetres above the table (the tracking benchmark's sequence 7512); the pose set
resting on the support plane, which a finer verification prefers, corrects it. A lifted box is never
set down."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, rotvec_to_matrix, transform_inverse
from coopkin.vision.model import rotation_error_deg
from coopkin.vision.scenes import camera, judge, move_object, sample_scene
from coopkin.vision.track_rivals import settled
from coopkin.vision.tracker import ParticleTracker, TrackerParams
from coopkin.vision.verified import VerifiedLocalizer


@pytest.fixture(scope="module")
def setup():
    # A box 0.84 m away, 28 % hidden by an occluder (the benchmark's sequence 7512, still).
    scene = sample_scene(7512, twin_probability=0.0, occlusion_probability=1.0, distance=(0.8, 1.5))
    return scene, scene.model(), camera(scene)


def _tilted(scene, model, deg: float, lift: float) -> np.ndarray:
    """The true pose turned ``deg`` about a horizontal axis through the model's centre and lifted
    ``lift`` [m] (built from the truth: only the test's start)."""
    T = scene.T_camera_object
    up = scene.T_world_camera[2, :3]
    h = np.cross(up, [1.0, 0.0, 0.0])
    A = rotvec_to_matrix(np.radians(deg) * h / np.linalg.norm(h))
    c = T[:3, :3] @ model.points.mean(axis=0) + T[:3, 3]
    return make_transform(A @ T[:3, :3], A @ (T[:3, 3] - c) + c + lift * up)


def _track(setup, T0, params, frames, cam=None):
    scene, model, _ = setup
    cam = cam or camera(scene)  # a fresh camera: the same noise draws whatever ran before
    trk = ParticleTracker(model, VerifiedLocalizer(model), params)
    trk.initialize(T0, 0.0)
    return trk, [trk.update(cam.capture(k / 30)) for k in range(1, frames + 1)]


def test_settled_undoes_a_tilt_and_a_lift(setup):
    scene, model, _ = setup
    trk, _ = _track(setup, scene.T_camera_object, TrackerParams(settle_every=0), 1)
    T, tilt, height = settled(_tilted(scene, model, 4.0, 0.004), model.points, trk.plane)
    assert np.degrees(tilt) == pytest.approx(4.0, abs=0.3) and height == pytest.approx(0.004, abs=0.002)
    j = judge(scene, "ok", T, model.symmetries)
    assert j["rotation_error_deg"] < 0.3 and j["position_error_mm"] < 1.5
    _, tilt, height = settled(scene.T_camera_object, model.points, trk.plane)
    assert np.degrees(tilt) < 0.3 and abs(height) < 0.0015


@pytest.mark.parametrize("deg, lift", [(4.0, 0.004), (-4.0, 0.003)])
def test_a_tilted_floating_start_is_set_resting(setup, deg, lift):
    scene, model, _ = setup
    errors = {}
    for every in (0, 6):
        _, res = _track(setup, _tilted(scene, model, deg, lift), TrackerParams(settle_every=every), 30)
        errors[every] = [judge(scene, "ok", r.T_camera_object, model.symmetries)["rotation_error_deg"]
                         for r in res[10:]]
    assert np.median(errors[6]) < 0.3
    assert np.mean(errors[6]) < 0.6 * np.mean(errors[0])


def test_a_box_lifted_off_the_table_is_followed(setup):
    """Set resting from a tilted, floating start, then lifted 1 mm per frame from frame 15: the
    check compares the resting pose with the frame's free measurement, so the tracker follows the
    box up and ends not resting."""
    scene, model, cam = setup
    trk = ParticleTracker(model, VerifiedLocalizer(model), TrackerParams())
    trk.initialize(_tilted(scene, model, 4.0, 0.004), 0.0)
    rested = False
    try:
        for k in range(1, 46):
            T_world = scene.obj.T_world.copy()
            T_world[2, 3] += 0.001 * max(k - 15, 0)
            move_object(cam, T_world)
            r = trk.update(cam.capture(k / 30))
            rested |= trk._resting and k < 15
        T_true = transform_inverse(scene.T_world_camera) @ T_world
        assert 1e3 * np.linalg.norm(r.T_camera_object[:3, 3] - T_true[:3, 3]) < 3.0
        assert rotation_error_deg(T_true[:3, :3], r.T_camera_object[:3, :3], model.symmetries) < 1.5
        assert rested and not trk._resting
    finally:
        move_object(cam, scene.obj.T_world)
