"""The compiled pre-motion path check against a per-sample reference walk through the closed-form IK."""

import numpy as np
import pytest

from coopkin.errors import WorkspaceError
from coopkin.experiments.common import start_configuration
from coopkin.kinematics import forward_kinematics, geometric_jacobian, ik_ur_all, ur5_document
from coopkin.kinematics.forward import manipulability
from coopkin.workspace import pose_path


@pytest.fixture(scope="module")
def model():
    return ur5_document()


def _line(model, dx, n=200, duration=2.0):
    T0 = forward_kinematics(model, start_configuration(model))
    poses = np.repeat(T0[None], n, axis=0)
    poses[:, 0, 3] += np.linspace(0.0, dx, n)
    return np.linspace(0.0, duration, n), poses


def test_path_matches_a_per_sample_walk(model):
    q0 = start_configuration(model)
    t, poses = _line(model, -0.15)
    q_ref, q = [], q0
    for T in poses:
        q = ik_ur_all(model, T, q)[0]
        q_ref.append(q)
        assert manipulability(geometric_jacobian(model, q)) >= 0.01
    np.testing.assert_allclose(pose_path(model, t, poses, q0), np.array(q_ref), atol=1e-12)


def test_each_failure_names_time_and_cause(model):
    q0 = start_configuration(model)
    t, poses = _line(model, -0.5, n=2000, duration=20.0)
    leaves = r"arm9: trajectory (leaves the workspace|comes too close).* t = \d+\.\d+ s"
    with pytest.raises(WorkspaceError, match=leaves):
        pose_path(model, t, poses, q0, label="arm9")
    t, poses = _line(model, -0.15, duration=0.01)
    with pytest.raises(WorkspaceError, match=r"needs joint \d at \d+\.\d+ rad/s \(limit 3\.14\)"):
        pose_path(model, t, poses, q0)
    t, poses = _line(model, -0.15)
    with pytest.raises(WorkspaceError, match=r"manipulability 0\.\d{4} < 0.5"):
        pose_path(model, t, poses, q0, w_min=0.5)


def test_a_repeated_walk_is_a_copy_of_the_first_and_any_changed_input_walks_again(model):
    q0 = start_configuration(model)
    t, poses = _line(model, -0.15)
    first = pose_path(model, t, poses, q0)
    reference = first.copy()
    first[:] = 0.0  # the caller's array, not the cache's
    np.testing.assert_array_equal(pose_path(model, t, poses, q0), reference)
    with pytest.raises(WorkspaceError, match="needs joint"):
        pose_path(model, t, poses, q0, speed_margin=0.01)
    far = poses.copy()
    far[-1, 0, 3] -= 2.0
    with pytest.raises(WorkspaceError, match="leaves the workspace"):
        pose_path(model, t, far, q0)
