"""The ``coopkin`` command as a user runs it: subprocesses, exit codes, refusals, servers probed."""

import signal
import socket
import subprocess
import sys
import time

import mujoco
import numpy as np
import open3d as o3d
import pytest
from sockets import interruptible

from coopkin.cli import main, subcommands
from coopkin.kinematics import ur5_document
from coopkin.sim.scene import SceneSpec, scene_xml
from coopkin.vision.camera import backproject, look_at
from coopkin.vision.sim_camera import SimDepthCamera


def coopkin(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "coopkin", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_help_lists_every_subcommand_and_the_exit_codes():
    res = coopkin("--help")
    assert res.returncode == 0
    for name in ("run", "experiment", "ursim", "localize"):
        assert name in subcommands() and name in res.stdout
    assert "2 refused input" in res.stdout and "3 stopped by a fault" in res.stdout


def test_an_option_that_does_not_apply_is_refused_with_exit_2():
    res = coopkin("run", "--backend", "ur", "--robot", "127.0.0.2")
    assert res.returncode == 2 and "unrecognized arguments: --backend ur" in res.stderr
    res = coopkin("experiment", "dual-arm", "--backend", "ursim", "--robot", "127.0.0.2")
    assert res.returncode == 2 and "two different addresses" in res.stderr
    assert not res.stdout


@pytest.mark.parametrize("argv, message", [
    (["experiment", "dual-arm", "--backend", "ur", "--robot", "127.0.0.2"], "cannot drive external"),
    (["experiment", "dual-arm", "--backend", "ursim", "--period", "0.002"], "--period applies only"),
    (["experiment", "dual-arm", "--backend", "ursim", "--delay-cycles", "2"], "--delay-cycles applies"),
    (["experiment", "dual-arm", "--backend", "ursim", "--perception"], "--perception applies only"),
    (["experiment", "dual-arm", "--robot", "127.0.0.2,127.0.0.3"], "--robot applies only"),
    (["experiment", "dual-arm", "--backend", "ursim", "--robot", "10.0.0.1,10.0.0.2"], "not a loopback"),
    (["experiment", "step", "--robot", "127.0.0.5"], "--robot applies only with --backend ur"),
    (["experiment", "tracking", "--trials", "0"], "--trials must be"),
    (["localize", "--box", "0.2", "0.2", "0.2"], "exactly one scene"),
    (["localize", "--cloud", "x.pcd"], "exactly one object model"),
    (["localize", "--box", "1", "1", "1", "--depth", "d.png"], "go together"),
])
def test_refused_combinations(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["experiment", "step", "--kp", "5"], ["experiment", "tracking", "--v", "1"],
                                  ["run", "--period", "0.002"], ["ursim", "--robot", "127.0.0.2"],
                                  ["experiment", "dual-arm", "--trials", "3"]])
def test_options_of_other_subcommands_are_unknown(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2


def test_quiet_hides_messages_and_verbose_works_after_the_subcommand():
    res = coopkin("-q", "experiment", "strategies", "--kp", "-5")
    assert res.returncode == 2 and "kp must be finite" in res.stderr
    assert coopkin("experiment", "step", "-v", "--help").returncode == 0


def free_address() -> str:
    """A loopback address in 127.0.0.0/8 with the dashboard port free (tests of other modules use
    low host numbers)."""
    for host in range(200, 250):
        addr = f"127.0.0.{host}"
        with socket.socket() as s:
            if s.connect_ex((addr, 29999)) != 0:
                return addr
    raise RuntimeError("no free loopback address")


@pytest.mark.realtime
def test_ursim_serves_with_its_own_options_and_stops_on_ctrl_c():
    addr = free_address()
    proc = subprocess.Popen([sys.executable, "-m", "coopkin", "ursim", "--address", addr, "--version", "5"],
                            preexec_fn=interruptible, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                with socket.create_connection((addr, 29999), timeout=1.0) as s:
                    assert b"Dashboard" in s.recv(256)
                    break
            except ConnectionRefusedError:
                assert proc.poll() is None and time.monotonic() < deadline
                time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert f"500 Hz on {addr}" in out and "overruns" in out


def write_scene_pcd(path, box_xy=(0.05, -0.03)):
    """A depth frame of the simulated cell (box at ``box_xy`` on the table) as a PCD cloud in the
    camera frame, and the true camera->box transform."""
    spec = SceneSpec()
    arm = ur5_document().with_tool(spec.pad.T_flange_tool())
    mj = mujoco.MjModel.from_xml_string(scene_xml(spec, arm))
    d = mujoco.MjData(mj)
    park = [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]
    for name in ("arm1", "arm2"):
        for j in range(6):
            d.qpos[mj.joint(f"{name}_joint{j + 1}").qposadr[0]] = park[j]
    d.qpos[0:3] = [*box_xy, 0.1]
    mujoco.mj_forward(mj, d)
    T_world_camera = look_at((0.0, -1.3, 0.85), (0.0, 0.0, 0.1))
    frame = SimDepthCamera(mj, d, T_world_camera, seed=1).capture(0.0)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(backproject(frame.depth, frame.intrinsics)))
    o3d.io.write_point_cloud(str(path), pcd)
    return np.linalg.inv(T_world_camera) @ np.array([[1, 0, 0, box_xy[0]], [0, 1, 0, box_xy[1]],
                                                      [0, 0, 1, 0.1], [0, 0, 0, 1.0]])
