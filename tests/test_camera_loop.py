"""The camera in the loop: the carry planned from what the camera saw (not from the simulator),
tracked during the carry, logged for the viewer; refused before any motion when too uncertain."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from test_cell import DOC
from test_logs import read
from test_readme import browser, serve, stop  # noqa: F401  (browser: a fixture)
from test_view import CHROMIUM, free_port

from coopkin.view.replay import load

#: The document's cell with its camera pose given (no hand-eye), the box 0.1 m nearer the camera
#: and a 1 cm lift instead of the §7 path (the same arms, grasp and controller).
GIVEN_CAMERA = (DOC.replace("handeye = true\n", "").replace("position = [0.0, 0.0]", "position = [0.0, -0.1]")
                .replace("lift = 0.10", "lift = 0.01").replace("radius = 0.20", "radius = 0.0"))


def coopkin(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "coopkin", *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=900)


@pytest.fixture(scope="module")
def seen(tmp_path_factory):
    """`experiment dual-arm --perception` on the short cell: (output folder, metrics, log)."""
    tmp = tmp_path_factory.mktemp("camloop")
    (tmp / "cell.toml").write_text(GIVEN_CAMERA)
    res = coopkin("experiment", "dual-arm", "--perception", "--cell", "cell.toml", "--out", "out", cwd=tmp)
    assert res.returncode == 0, res.stderr[-3000:]
    out = tmp / "out"
    return out, json.loads((out / "metrics.json").read_text()), read(out / "run.mcap")


def test_the_grasp_is_planned_from_the_camera_and_scored_against_the_truth(seen):
    _, m, ((msgs, _)) = seen
    p = m["perception"]
    planned, true = np.array(p["planned_object_xy_m"]), np.array(p["true_object_xy_m"])
    # The box was set down away from the cell file's position; the plan follows the camera.
    assert np.linalg.norm(true - [0.0, -0.1]) > 0.002
    assert m["grasp_pose_error_mm"] == pytest.approx(1e3 * np.linalg.norm(planned - true), abs=0.005)
    assert m["grasp_pose_error_mm"] <= 3.0 and m["grasp_pose_error_deg"] <= 1.0
    assert p["grasp_expected_error_mm"] <= 3.0 and p["localization"]["status"] == "ok"
    # The box was set down turned; the grasp is planned with the yaw the camera saw, not the file's 0.
    assert abs(p["true_object_yaw_deg"]) > 0.5
    # metrics.json rounds to 6 significant digits: two yaws near 1.7 deg are each off by <= 5e-6 deg
    assert abs(p["planned_object_yaw_deg"] - p["true_object_yaw_deg"]) <= m["grasp_pose_error_deg"] + 1.1e-5
    q = msgs["/object/pose/desired"][0][1].pose.orientation
    assert np.degrees(2 * np.arctan2(q.z, q.w)) == pytest.approx(p["planned_object_yaw_deg"], abs=1e-3)
    desired = msgs["/object/pose/desired"][0][1].pose.position
    assert [desired.x, desired.y] == pytest.approx(planned.tolist(), abs=1e-6)  # metrics: 6 digits
    assert not m["dropped"] and not m["stopped"]
    assert m["object_position_peak_mm"] <= 5.0


def test_the_tracker_runs_during_the_carry_and_is_logged(seen):
    _, m, (msgs, types) = seen
    t = m["tracking"]
    assert t["frames"] > 30 and t["tracking_position_error_mm_median"] <= 10.0
    assert types["/object/pose/estimated"] == "geometry_msgs/msg/PoseStamped"
    assert types["/camera/depth/points"] == "sensor_msgs/msg/PointCloud2"
    assert len(msgs["/object/pose/estimated"]) == t["frames"] - t["lost_frames"]
    assert len(msgs["/camera/depth/points"]) == -(-t["frames"] // 10)
    assert len(msgs["/object/pose/arms"]) == len(msgs["/object/pose/desired"])  # the arms' own estimate
    assert next(m.msg for _, m in msgs["/rosout"] if m.msg.startswith("tracker ")) == "tracker tracking"
    cams = [tf for _, s in msgs["/tf_static"] for tf in s.transforms if tf.child_frame_id == "camera"]
    assert len(cams) == 1 and cams[0].header.frame_id == "world"


def test_replay_has_the_camera_pose_and_its_cloud_in_the_world(seen):
    out, _, _ = seen
    rec = load(out / "run.mcap")
    assert rec.T_world_camera is not None and rec.T_world_camera[:3, 3] == pytest.approx([0.0, -1.3, 0.85])
    assert len(rec.clouds) > 2
    pts = np.vstack([c for _, c in rec.clouds])
    on_table = np.abs(pts[:, 2]) < 0.01  # the table top is z = 0 in the world (logged in the camera frame)
    assert on_table.mean() > 0.2, np.percentile(pts[:, 2], [5, 25, 50, 75, 95])
    shown = [rec.cloud_index(k) for k in range(len(rec.t))]
    assert shown[0] in (-1, 0) and shown == sorted(shown)  # the latest cloud at each frame, in order
    assert shown[-1] >= len(rec.clouds) - 2  # the frames end within 1/30 s of the last cloud


@pytest.mark.skipif(not CHROMIUM or not __import__("pathlib").Path(CHROMIUM).exists(),
                    reason="Debian's chromium is not installed")
def test_viewer_shows_the_camera_frustum_and_cloud_of_a_real_log(browser, seen):  # noqa: F811
    from test_view import canvas_shots

    out, _, _ = seen
    port = free_port()
    proc = serve(f"coopkin view {out / 'run.mcap'} --port {port}", out, ("127.0.0.1", port))
    try:
        assert canvas_shots(browser, port)[0].std() > 5  # not a blank canvas
    finally:
        assert stop(proc) == 0
    log = proc.stderr.read()
    assert "/camera" in log and "scene node /cloud" in log


def test_a_box_seen_face_on_is_centred_between_the_edges_the_camera_sees():
    from coopkin.cell.shipped import document_cell
    from coopkin.experiments.camera_loop import _parked_frame, true_scene
    from coopkin.spatial import make_transform, rot_z
    from coopkin.vision.pipeline import centre_unseen_axes

    cell = document_cell()
    truth = true_scene(cell, 3)
    T_wc = cell.camera.T_world_camera
    frame = _parked_frame(truth, T_wc, 3)
    T_true = np.linalg.inv(T_wc) @ make_transform(rot_z(truth.box_yaw), truth.box_start())
    size, up = np.asarray(cell.object.size), T_wc[2, :3]
    for slid in (0.004, -0.006):  # along the box's x: both side faces edge-on to the camera
        T = T_true @ make_transform(p=[slid, 0.0, 0.0])
        out = centre_unseen_axes(T, frame, size, up)
        assert np.linalg.norm(out[:3, 3] - T_true[:3, 3]) < 0.001
    T = T_true @ make_transform(p=[0.0, 0.004, 0.0])  # along y the front face is seen: left alone
    moved = T[:3, :3].T @ (centre_unseen_axes(T, frame, size, up)[:3, 3] - T[:3, 3])
    assert moved[1:] == pytest.approx([0.0, 0.0], abs=1e-12) and abs(moved[0]) < 0.001


def test_uncertain_estimate_is_refused_before_any_motion(tmp_path):
    # The shipped document cell (its camera from arm1's hand-eye routine) with a grasp that
    # tolerates only 0.5 mm.
    cell = DOC.replace("squeeze_force = 15.0", "squeeze_force = 15.0\ntolerance_mm = 0.5")
    (tmp_path / "cell.toml").write_text(cell)
    res = coopkin("run", "--cell", "cell.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 2, res.stderr[-3000:]
    assert "hand-eye calibration of the camera with arm1 (40 views)" in res.stderr
    assert "exceeds the grasp tolerance 0.5 mm / 1.0 deg" in res.stderr
    assert "score" in res.stderr and "best rival" in res.stderr and "visible coverage" in res.stderr
    assert not (tmp_path / "out" / "carry").exists()  # nothing ran


def test_run_with_the_camera_honours_its_seed(tmp_path):
    from coopkin.cell.load import load_cell
    from coopkin.experiments.camera_loop import true_scene

    (tmp_path / "cell.toml").write_text(GIVEN_CAMERA)
    res = coopkin("run", "--cell", "cell.toml", "--seed", "4", "--out", "out", cwd=tmp_path)
    # Exit 1 only for the tracker's accuracy targets (scored, issue 9 item 3), never the grasp or carry.
    missed = re.search(r"targets missed: (.*)", res.stderr)
    assert res.returncode == 0 or (res.returncode == 1 and missed), res.stderr[-3000:]
    assert not missed or all(m.startswith(("position error", "rotation error"))
                             for m in missed.group(1).split("; ")), missed.group(1)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    truth = true_scene(load_cell(tmp_path / "cell.toml"), 4)
    assert m["seed"] == 4 and m["perception"]["true_object_xy_m"] == pytest.approx(truth.box_xy, abs=1e-6)
    assert truth.box_xy != true_scene(load_cell(tmp_path / "cell.toml"), 0).box_xy
    assert m["perception"]["grasp_pose_error_mm"] <= 3.0 and not m["carry"]["dropped"]
    res = coopkin("run", "--seed", "-1", "--out", "out2", cwd=tmp_path)
    assert res.returncode == 2 and "--seed must be >= 0, got -1" in res.stderr


def test_camera_error_reaches_the_object_through_its_lever_and_the_unseen_base_turn():
    from coopkin.spatial import make_transform, rot_z
    from coopkin.vision.pipeline import CameraEstimate, camera_sigma

    # Camera at the origin looking along world +y (its z), 0.1 deg RMS turn about its own x only.
    T_wc = make_transform(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), [0.0, 0.0, 0.0])
    cov = np.zeros((6, 6))
    cov[0, 0] = np.radians(0.1) ** 2
    cam = CameraEstimate(T_wc, 0.0, 0.1, None, cov)
    mm, deg = camera_sigma(np.array([0.0, 1.5, 0.0]), cam)  # 1.5 m ahead: the turn moves it vertically
    assert mm == pytest.approx(0.0, abs=1e-9) and deg == pytest.approx(0.0, abs=1e-9)
    S_p, _ = cam.object_covariance(np.array([0.0, 1.5, 0.0]))
    assert 1e3 * np.sqrt(S_p[2, 2]) == pytest.approx(1.5e3 * np.radians(0.1), rel=1e-9)
    # The calibrating arm's unseen first-joint offset turns everything about its base's axis.
    base = make_transform(rot_z(np.pi), [-0.75, 0.0, 0.2])
    cam = CameraEstimate(T_wc, 0.0, 0.0, None, np.zeros((6, 6)), base, (0.001, np.radians(0.1)))
    mm, deg = camera_sigma(np.array([0.0, 0.0, 0.1]), cam)
    assert mm == pytest.approx(0.75e3 * np.radians(0.1), rel=1e-9) and deg == pytest.approx(0.1, rel=1e-9)


def test_the_grasp_yaw_is_the_symmetric_equivalent_nearest_the_cell_faces():
    from coopkin.experiments.camera_loop import planar_pose
    from coopkin.spatial import make_transform, rot_x, rot_z
    from coopkin.vision.model import box_model

    cube, flat = box_model((0.2, 0.2, 0.2)), box_model((0.3, 0.15, 0.1))
    T = make_transform(rot_z(np.radians(92.0)) @ rot_x(np.radians(90.3)), [0.1, -0.2, 0.1])
    x, y, yaw = planar_pose(T, cube.symmetries, 0.0)  # a cube seen with another face up, turned 92 deg
    assert (x, y) == (0.1, -0.2) and np.degrees(yaw) == pytest.approx(2.0, abs=0.05)
    _, _, yaw = planar_pose(make_transform(rot_z(np.radians(178.0))), flat.symmetries, 0.0)
    assert np.degrees(yaw) == pytest.approx(-2.0, abs=1e-6)
    _, _, yaw = planar_pose(make_transform(rot_z(np.radians(88.0))), flat.symmetries, 0.0)  # not a cube
    assert np.degrees(yaw) == pytest.approx(88.0, abs=1e-6)


def test_the_camera_sees_the_same_carry_whether_its_periods_run_compiled_or_in_python(tmp_path, monkeypatch):
    # The frames are a hook of the runner: the compiled stretches end at each camera tick, so the
    # tracker sees the world after the same periods as when every period runs in Python.
    from coopkin import carry
    from coopkin.cell.load import load_cell
    from coopkin.experiments import camera_loop, dual_arm

    (tmp_path / "cell.toml").write_text(GIVEN_CAMERA)
    seen = camera_loop.perceive(load_cell(tmp_path / "cell.toml"), 4)
    compiled = []

    def run(label):
        loop = camera_loop.CameraLoop(seen, 4)
        m = dual_arm.carry(seen.plan, tmp_path / label, truth=seen.truth, camera=loop, figures=False,
                           mcap=False, label="carry")
        log = loop.tap.log
        return m, log.t, [e if e is not None else np.full((4, 4), np.nan) for e in log.est], log.true

    counted = carry.compiled_period

    def spy(runner):
        compiled.append(counted(runner))
        return compiled[-1]

    monkeypatch.setattr(carry, "compiled_period", spy)
    a = run("compiled")
    monkeypatch.setattr(carry, "compiled_period", lambda runner: None)
    b = run("python")
    assert compiled and compiled[0] is not None  # the first run was compiled
    assert len(a[1]) > 100 and a[1] == b[1]
    np.testing.assert_array_equal(np.array(a[2]), np.array(b[2]))
    np.testing.assert_array_equal(np.array(a[3]), np.array(b[3]))

    def untimed(m):
        return {k: untimed(v) if isinstance(v, dict) else v for k, v in m.items()
                if not any(w in k for w in ("time", "wall", "_ms", "real_time"))}

    assert untimed(a[0]) == untimed(b[0])
