"""The Monte Carlo with the camera in the loop (``--perception``): the camera mount drawn and
recorded, the grasp planned from the camera's estimate in the perturbed world and scored against
the truth, the tracker during the carry, the replay of a trial identical, and the refusals.

Slow: two perceived trials (hand-eye calibration, localization and a tracked 1 cm lift each): one
in a Monte Carlo run on Ray (one worker), the same one replayed alone by ``--replay-trial``; the draw
and refusal tests are fast."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from coopkin.cell.shipped import document_cell
from coopkin.cli import main
from coopkin.errors import ConfigError
from coopkin.experiments.dual_arm import RunSpec
from coopkin.robustness import Spread, TrialSetup
from coopkin.robustness.montecarlo import plan_one
from coopkin.robustness.results import TIMING_SUFFIX, read_table, summarize
from coopkin.robustness.trial import PERCEPTION_TIME_LIMIT_S, TIME_LIMIT_S

#: The document's cell (its camera, hand-eye with arm1) on a 1 cm lift: what the camera does is
#: the same as on the full path, the carry is short.
LIFT = RunSpec("lift", "1 cm lift", 0.0, 0.01, 0.0)
SEEN = TrialSetup(run=LIFT, perception=True)
CAMERA = [f"camera_{c}{a}_{u}" for c, u in (("d", "mm"), ("r", "deg")) for a in "xyz"]


def _untimed(row):
    return {k: v for k, v in row.items() if not k.endswith(TIMING_SUFFIX)}


def test_the_camera_mount_is_drawn_last_and_recorded():
    _, seen, _ = plan_one(SEEN, Spread(), 3, 0)
    _, blind, _ = plan_one(dataclasses.replace(SEEN, perception=False), Spread(), 3, 0)
    row = seen.row()
    d = np.array([row[c] for c in CAMERA])
    assert np.all(np.abs(d[:3]) <= 10.0) and np.all(np.abs(d[3:]) <= 1.0) and np.all(d != 0.0)
    assert not any(c in blind.row() for c in CAMERA) and blind.camera_error is None
    # Every other quantity is the same draw with or without the camera.
    assert {k: v for k, v in row.items() if k not in CAMERA} == blind.row()
    nominal = SEEN.scene()
    T = seen.scene(nominal).T_world_camera
    assert 1e3 * (T[:3, 3] - nominal.T_world_camera[:3, 3]) == pytest.approx(d[:3])
    assert SEEN.limit_s == PERCEPTION_TIME_LIMIT_S and blind.scene(nominal).T_world_camera is not None
    assert dataclasses.replace(SEEN, perception=False).limit_s == TIME_LIMIT_S


def test_perception_is_refused_where_it_cannot_act(tmp_path):
    no_camera = dataclasses.replace(document_cell(), camera=dataclasses.replace(document_cell().camera,
                                                                                T_world_camera=None))
    with pytest.raises(ConfigError, match=r"has no camera: perception needs camera\.position"):
        TrialSetup(cell=no_camera, perception=True)
    with pytest.raises(ConfigError, match="camera_angle_rad must be finite and non-negative"):
        Spread(camera_angle_rad=-0.01)
    (tmp_path / "blind.toml").write_text((document_cell().source).read_text().split("[camera]")[0]
                                         + "[controller]" + document_cell().source.read_text()
                                         .split("[controller]")[1])
    args = ["experiment", "montecarlo", "--trials", "2", "--perception", "--out", str(tmp_path / "o")]
    assert main([*args, "--cell", str(tmp_path / "blind.toml")]) == 2
    assert main([*args, "--spread", "camera_position_m=-0.001"]) == 2


def coopkin(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "coopkin", *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


@pytest.fixture(scope="module")
def perceived(tmp_path_factory):
    """Trial 1 of the perceived Monte Carlo seeded 3 on the document's cell with a 1 cm lift, run on
    Ray (one worker), and the same trial replayed alone: (its row in the table, the replay's row)."""
    tmp = tmp_path_factory.mktemp("mcperc")
    text = document_cell().source.read_text()
    (tmp / "lift.toml").write_text(text.replace("lift = 0.10", "lift = 0.01").replace("radius = 0.20",
                                                                                       "radius = 0.0"))
    args = ["experiment", "montecarlo", "--perception", "--cell", "lift.toml", "--seed", "3"]
    ran = coopkin(*args, "--first-trial", "1", "--trials", "1", "--workers", "1", "--out", "run", cwd=tmp)
    assert ran.returncode in (0, 1), ran.stderr[-3000:]
    again = coopkin(*args, "--trials", "2", "--replay-trial", "1", "--out", "replay", cwd=tmp)
    assert again.returncode in (0, 1), again.stderr[-3000:]
    return read_table(tmp / "run" / "trials.parquet"), json.loads(again.stdout.strip().splitlines()[-1])


def test_each_perceived_trial_grasps_from_the_camera_and_is_scored_on_the_truth(perceived):
    rows, _ = perceived
    for r in rows:
        assert r["status"] == "ok" and r["grasp_accepted"], r["message"]
        assert all(r[c] != 0.0 for c in CAMERA)
        # The grasp pose is the camera's estimate: seen from arm1 (whose base error the world frame
        # holds too) within the grasp tolerance; in the world, within that plus arm1's base error.
        assert 0.0 < r["grasp_pose_error_arm_mm"] <= 3.0
        base_mm = np.hypot(r["arm1_base_dx_mm"], r["arm1_base_dy_mm"]) + 750.0 * np.radians(0.87)
        assert np.isfinite(r["grasp_pose_error_mm"]) and r["grasp_pose_error_mm"] <= 3.0 + base_mm
        assert 0.0 <= r["grasp_pose_error_deg"] <= 1.5
        assert 0.0 < r["grasp_expected_error_mm"] <= 3.0 and 0.0 < r["grasp_expected_error_deg"] <= 1.0
        # The camera's estimate is off by about arm1's base error carried to the camera (1.6 m away).
        b = np.array([r[f"arm1_base_{c}"] for c in ("dx_mm", "dy_mm", "dz_mm", "rx_deg", "ry_deg", "rz_deg")])
        reach_mm = np.linalg.norm(b[:3]) + np.radians(np.linalg.norm(b[3:])) * 1630.0
        assert r["handeye_camera_error_mm"] <= 5.0 + reach_mm and r["localization_status"] == "ok"
        assert r["tracking_frames"] > 30 and r["tracking_position_error_mm_median"] < 15.0
        assert r["tracking_position_error_mm_p95"] >= r["tracking_position_error_mm_median"]
        assert not r["dropped"] and r["object_error_peak_mm"] < 20.0
    p = summarize(rows)["perception"]
    assert p["accepted"] == 1 and p["localized"] == 1
    assert p["grasp_pose_error_mm"]["max"] == max(r["grasp_pose_error_mm"] for r in rows)


def test_a_perceived_trial_replays_identically(perceived):
    rows, replay = perceived
    assert replay["trial"] == 1 and replay["seed"] == 3
    assert rows[0]["trial"] == 1
    ran, again = _untimed(rows[0]), _untimed(replay)
    assert ran.keys() == again.keys()
    # Decisions (status, accepted, localized...) and counts replay exactly; the numbers to rounding:
    # measured 1e-15 relative for the perception (grasp, hand-eye) and 1e-11 for the carry after it,
    # between the Ray worker and the in-process replay (a trial without the camera replays bit for
    # bit, test_robustness.py).
    for k, v in ran.items():
        if isinstance(v, float):
            assert again[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
        else:
            assert again[k] == v, k
