"""Re-acquisition after a loss: the last pose, refined and verified, before any global localization;
a wrong last pose is not re-acquired."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, rot_z
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, camera, judge, sample_scene
from coopkin.vision.tracker import LocalFix, ParticleTracker, TrackerParams
from coopkin.vision.verified import VerifiedLocalizer


class CountingLocalizer(VerifiedLocalizer):
    """The verified localizer, counting its global localizations."""

    calls = 0

    def localize_depth(self, *args, **kwargs):
        self.calls += 1
        return super().localize_depth(*args, **kwargs)


@pytest.fixture(scope="module")
def setup():
    scene = sample_scene(8)  # a 0.26 x 0.16 x 0.24 m box beside a look-alike
    return scene, scene.model(), camera(scene)


def _right(scene, model, T) -> bool:
    j = judge(scene, "ok", T, model.symmetries)
    return j["position_error_mm"] <= RIGHT_MM and j["rotation_error_deg"] <= RIGHT_DEG


def test_a_forced_loss_is_recovered_from_the_last_pose_without_a_global_localization(setup):
    scene, model, cam = setup
    loc = CountingLocalizer(model)
    trk = ParticleTracker(model, loc)
    T_near = scene.T_camera_object @ make_transform(rot_z(0.02), [0.004, -0.003, 0.0])
    trk.initialize(T_near, 0.0)
    for k in range(1, 4):
        trk.update(cam.capture(k / 30))
    trk.force_loss()
    res = trk.update(cam.capture(4 / 30))
    assert res.status == "relocalized" and _right(scene, model, res.T_camera_object)
    assert loc.calls == 0


def test_a_wrong_last_pose_is_not_reacquired(setup):
    scene, model, cam = setup
    loc = CountingLocalizer(model)
    trk = ParticleTracker(model, loc)
    T = scene.T_camera_object
    flip = T.copy()
    flip[:3, :3] = T[:3, :3] @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    trk.initialize(flip, 0.0)
    trk.force_loss()
    res = trk.update(cam.capture(1 / 30))
    assert loc.calls >= 1  # the refined flip did not verify: the global localizer was asked
    assert res.T_camera_object is None or _right(scene, model, res.T_camera_object)


class AnsweringLocalizer(VerifiedLocalizer):
    """A localizer that finds the pose it is given ("ok"), wherever the object is."""

    def __init__(self, model, T_camera_object):
        super().__init__(model)
        self.answer = LocalFix("ok", T_camera_object, 0.99, None)
        self.calls = 0

    def localize_depth(self, *args, **kwargs):
        self.calls += 1
        return self.answer

    def localize(self, *args, **kwargs):
        return self.localize_depth()


@pytest.mark.parametrize("offset_m, replaced", [(0.4, False), (0.03, True)])
def test_a_rejected_pose_is_replaced_only_by_a_pose_within_reach(setup, offset_m, replaced):
    """Every check rejects the (right) estimate, so a global localization is asked; a pose 0.4 m
    away (a look-alike: the object cannot get there in a frame) does not replace an estimate the
    model still matches, one 3 cm away does."""
    scene, model, cam = setup
    T = scene.T_camera_object
    far = T @ make_transform(p=[offset_m, 0.0, 0.0])
    loc = AnsweringLocalizer(model, far)
    trk = ParticleTracker(model, loc, TrackerParams(verify_score=1.01))
    trk.initialize(T, 0.0)
    results = [trk.update(cam.capture(k / 30)) for k in range(1, 6)]
    assert loc.calls >= 1
    jumped = any(r.status == "relocalized" and np.allclose(r.T_camera_object, far) for r in results)
    assert jumped == replaced
    if not replaced:
        assert all(_right(scene, model, r.T_camera_object) for r in results)


@pytest.mark.parametrize("offset_m, replaced", [(0.4, False), (0.03, True)])
def test_a_doubtful_pose_is_replaced_only_by_a_better_pose_within_reach(setup, offset_m, replaced):
    """Every check is in doubt (below ``confident_score``, above the rejection threshold), so a
    global localization is asked each time; its better-scoring pose 0.4 m away (a look-alike)
    does not replace an estimate the model still matches once past the probation frames, one 3 cm
    away does."""
    scene, model, cam = setup
    T = scene.T_camera_object
    far = T @ make_transform(p=[offset_m, 0.0, 0.0])
    loc = AnsweringLocalizer(model, far)
    loc.answer = loc.answer._replace(score=1.01)  # above any verification score
    # Past the probation frames (none here): within them a start may be on a look-alike anywhere.
    trk = ParticleTracker(model, loc, TrackerParams(verify_score=0.0, confident_score=1.01, recheck_every=1,
                                                    probation_frames=0))
    trk.initialize(T, 0.0)
    results = [trk.update(cam.capture(k / 30)) for k in range(1, 8)]
    assert loc.calls >= 1
    jumped = any(r.status == "relocalized" and np.allclose(r.T_camera_object, far) for r in results)
    assert jumped == replaced
    if not replaced:
        assert all(_right(scene, model, r.T_camera_object) for r in results)
