"""A run's MCAP log read back as a recording: every frame takes each series' last message at or
before it, whatever order the log's topics were written in."""

import numpy as np
import pytest

from coopkin.errors import ConfigError
from coopkin.logs import McapLog
from coopkin.logs.mcap_log import UR_JOINTS
from coopkin.view.replay import load


def test_frames_take_the_last_message_of_each_series_at_or_before_them(tmp_path):
    t = 0.0071 * np.arange(200)  # 1.4 s, no message at a frame's time: resampled at 30 fps
    q = np.outer(t, np.arange(1.0, 7.0))
    T = np.tile(np.eye(4), (t.size, 1, 1))
    T[:, :3, 3] = np.stack([t, 2 * t, 0.5 + 0 * t], axis=1)
    force = np.stack([0 * t, 0 * t, -(10 + t)], axis=1)
    path = tmp_path / "run.mcap"
    with McapLog(path) as log:
        log.attachment("scene.xml", b"<mujoco/>", "application/xml")
        log.rosout(0.0, "phase approach")
        log.rosout(0.81, "phase lift")
        log.pose("/object/pose/measured", t, T)
        log.wrench("/a/wrench", t, force)
        log.joint_state("/a/joint_states", t, [f"a_{j}" for j in UR_JOINTS], q)
    rec = load(path)
    assert rec.arms == ["a"] and rec.xml == "<mujoco/>"
    np.testing.assert_allclose(rec.t, np.arange(0.0, t[-1] + 1e-9, 1 / 30))
    k = np.searchsorted(t, rec.t + 1e-12, side="right") - 1  # the last message at or before each frame
    np.testing.assert_allclose(rec.q["a"], q[k], atol=1e-12)
    np.testing.assert_allclose(rec.poses["measured"], T[k], atol=1e-12)
    np.testing.assert_allclose(rec.forces["a"], 10 + t[k], atol=1e-12)
    assert rec.phase == ["approach" if s < 0.81 else "lift" for s in rec.t]


def test_a_log_without_a_scene_is_refused(tmp_path):
    path = tmp_path / "run.mcap"
    with McapLog(path) as log:
        log.joint_state("/a/joint_states", [0.0], [f"a_{j}" for j in UR_JOINTS], np.zeros((1, 6)))
    with pytest.raises(ConfigError, match=r"no scene\.xml"):
        load(path)
