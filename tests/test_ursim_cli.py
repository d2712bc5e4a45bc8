"""The ``coopkin ursim`` commands of the README, run as a user runs them: started in a subprocess,
probed over RTDE and the dashboard, stopped (Ctrl-C or the dashboard's ``shutdown``): exit 0."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest
from sockets import interruptible

from coopkin.cli import main as cli_main
from coopkin.ur import rtde
from coopkin.ur.rtde_framing import PacketReader

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "coopkin", "ursim", *args], preexec_fn=interruptible,
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def dashboard(address: str, command: str, proc: subprocess.Popen[str], timeout: float = 30.0) -> str:
    """One dashboard command's reply, waiting for the server to come up."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((address, 29999), timeout=2.0) as s:
                f = s.makefile("rb")
                assert f.readline().startswith(b"Connected: Universal Robots Dashboard Server")
                s.sendall(command.encode() + b"\n")
                return f.readline().decode().strip()
        except ConnectionRefusedError:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the dashboard never came up"
            time.sleep(0.2)


def rtde_version(address: str) -> rtde.ControllerVersion:
    with socket.create_connection((address, rtde.RTDE_PORT), timeout=2.0) as s:
        reader = PacketReader()
        s.sendall(rtde.encode_request_protocol_version(2) + rtde.encode_get_urcontrol_version())
        replies = {}
        while len(replies) < 2:
            reader.feed(s.recv(4096))
            for p in reader:
                replies[p.package_type] = p.payload
        assert rtde.decode_protocol_version_reply(replies[rtde.PackageType.REQUEST_PROTOCOL_VERSION])
        return rtde.decode_urcontrol_version_reply(replies[rtde.PackageType.GET_URCONTROL_VERSION])


def stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=20)
    return proc.returncode, out


def test_ursim_help():
    out = subprocess.run([sys.executable, "-m", "coopkin", "ursim", "--help"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0
    for option in ("--address", "--version", "--arm", "--q0", "--power-off", "--programs", "--duration"):
        assert option in out.stdout


def test_readme_cb3_command_serves_and_stops_on_ctrl_c():
    proc = start("--address", "127.0.0.2", "--version", "3")
    try:
        assert dashboard("127.0.0.2", "PolyscopeVersion", proc).startswith("URSoftware 3.15")
        version = rtde_version("127.0.0.2")
        assert (version.major, version.minor) == (3, 15)
        assert dashboard("127.0.0.2", "robotmode", proc) == "Robotmode: RUNNING"
        code, out = stop(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0 and "125 Hz on 127.0.0.2" in out and "overruns" in out


def test_readme_two_e_series_controllers_share_one_world_and_dashboard_shutdown_exits_0():
    proc = start("--address", "127.0.0.2,127.0.0.3", "--version", "5")
    try:
        for address in ("127.0.0.2", "127.0.0.3"):
            assert dashboard(address, "robotmode", proc) == "Robotmode: RUNNING"
            version = rtde_version(address)
            assert (version.major, version.minor) == (5, 11)
        assert dashboard("127.0.0.3", "shutdown", proc) == "Shutting down"
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert "2 x ur5e sharing one world" in out and out.count("overruns") == 2


def rtde_joints(address: str) -> tuple[float, tuple[float, ...]]:
    """(timestamp [s], actual_q) of one RTDE data package from the controller at ``address``."""
    names = ["timestamp", "actual_q"]
    with socket.create_connection((address, rtde.RTDE_PORT), timeout=5.0) as s:
        reader = PacketReader()
        s.sendall(rtde.encode_request_protocol_version(2) + rtde.encode_setup_outputs(125.0, names)
                  + rtde.encode_start())
        recipe = None
        while True:
            reader.feed(s.recv(65536))
            for p in reader:
                if p.package_type is rtde.PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS:
                    recipe = rtde.Recipe.from_setup_reply(names, rtde.decode_setup_outputs_reply(p.payload))
                elif p.package_type is rtde.PackageType.DATA_PACKAGE:
                    assert recipe is not None
                    values = rtde.decode_data_package(p.payload, recipe).values
                    return float(values["timestamp"]), tuple(values["actual_q"])


def test_three_controllers_share_one_world_from_the_command_line():
    addresses = ("127.0.0.2", "127.0.0.3", "127.0.0.4")
    proc = start("--address", "127.0.0.2,127.0.0.3,127.0.0.4", "--version", "3")
    try:
        seen = []
        for address in addresses:
            assert dashboard(address, "robotmode", proc) == "Robotmode: RUNNING"
            seen.append(rtde_joints(address))
        code, out = stop(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0 and "3 x ur5 sharing one world" in out and out.count("overruns") == 3
    from coopkin.kinematics import preset
    from coopkin.start_pose import start_configuration

    q0 = start_configuration(preset("ur5"))
    for timestamp, q in seen:  # every arm answers with its own state, at rest at the start pose
        assert timestamp > 0 and max(abs(a - b) for a, b in zip(q, q0, strict=True)) < 1e-3


def test_ursim_refuses_what_it_cannot_serve(capsys):
    seven = ",".join(f"127.0.0.{k}" for k in range(2, 9))
    for args, why in ((["--address", seven], "at most 6 arms, got 7"),
                      (["--address", "10.0.0.1"], "not a loopback address"),
                      (["--address", "127.0.0.2,127.0.0.2"], "repeats an address"),
                      (["--programs", "/no/such/folder"], "is not a folder")):
        assert cli_main(["ursim", *args]) == 2, args
        assert why in capsys.readouterr().err, args
    with pytest.raises(SystemExit) as exc:
        cli_main(["ursim", "--arm", "ur7"])  # not a preset (every preset has UR's published masses)
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err
