"""Experiment 4 on the simulation: two arms carry the box; the issue's numbers and its bad inputs."""

import json

import numpy as np
import pytest

from coopkin.experiments import dual_arm
from coopkin.experiments.carry_metrics import contact_lost
from coopkin.kinematics import ur5_document
from coopkin.robots.latency import LatencyModel
from coopkin.spatial import make_transform


@pytest.fixture(scope="module")
def model():
    return ur5_document()


@pytest.fixture(scope="module")
def path_dir(model, tmp_path_factory):
    out = tmp_path_factory.mktemp("dual")
    dual_arm.run_one(model, out, dual_arm.RUNS["path"])
    return out


@pytest.fixture(scope="module")
def path_run(path_dir):
    return json.loads((path_dir / "metrics.json").read_text())


def test_carry_meets_the_issue_numbers(path_run):
    m = path_run
    assert not m["dropped"] and m["stopped"] == "" and m["contact_lost"] is False
    assert m["box_moved_relative_to_pads_mm"] < 5.0
    assert m["joints_within_limits"] and m["torques_within_ratings"]
    assert m["cell"]["name"] == "document" and m["cell"]["overrides"] == {}
    assert m["pads_in_contact_whole_carry"]
    assert min(m["min_normal_force_n"].values()) > 5.0
    assert m["object_position_rms_mm"] <= 2.0
    assert m["object_position_peak_mm"] <= 5.0
    assert m["object_rotation_peak_deg"] <= 1.0
    assert m["relative_tcp_drift_mm"] <= 1.0
    assert m["joint_speeds_within_limits"]
    assert list(m["phases_start_s"]) == ["approach", "pre-grasp", "squeeze", "lift-off", "carry", "place",
                                        "release"]
    assert m["simulated_time_s"] > 20.0
    # the carry's CPU time and wall time, each with its real-time factor (CPU can exceed wall only
    # by other threads' work, none here)
    assert 0 < m["cpu_time_s"] <= 1.05 * m["wall_time_s"] + 0.01
    assert m["real_time_factor_cpu"] == pytest.approx(m["simulated_time_s"] / m["cpu_time_s"], rel=1e-5)
    assert m["real_time_factor"] == pytest.approx(m["simulated_time_s"] / m["wall_time_s"], rel=1e-5)


def test_figures_are_written(path_dir):
    for name in ("xyz_path.png", "z_path.png", "arm_errors.png", "object_error.png", "forces.png"):
        assert (path_dir / name).stat().st_size > 10_000


def test_lost_contact_stops_both_arms(model):
    spec, world, team, runner, phases = dual_arm.build(model, dual_arm.RUNS["path"], LatencyModel())
    real = runner.forces
    calls = {"n": 0}

    def failing():
        calls["n"] += 1
        f = list(real())
        if len(runner.log.phase) and runner.log.phase[-1] == "carry" and calls["n"] > 900:
            f[1] = 0.0
        return f

    runner.forces = failing
    log = runner.run(make_transform(p=spec.box_start()), phases[:3])
    assert "contact lost on arm2" in log.stopped
    lost = contact_lost(log, [m.name for m in team.members], runner.params)
    assert lost["arm"] == "arm2" and lost["phase"] == "carry"
    for m in team.members:
        assert np.all(world.mj_data.ctrl[m.robot._act] == 0)


def test_speedj_hold_degrades_tracking(model, tmp_path, path_run):
    m = dual_arm.run_one(model, tmp_path, dual_arm.RUNS["path"], latency=LatencyModel(0, 0.072))
    assert m["latency"]["speedj_hold_s"] == 0.072
    assert m["latency"]["per_arm"]["arm2"]["speedj_hold_s"] == 0.072
    baseline = max(path_run["arm_tracking_error_peak_mm"].values())
    assert max(m["arm_tracking_error_peak_mm"].values()) > baseline
