"""Re-acquisition after a loss: the last pose, refined and verified, before any global localization;
a wrong last pose is not re-acquired."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, rot_z
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, camera, judge, sample_scene
from coopkin.vision.tracker import ParticleTracker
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
