"""coopkin ursim's real-time interface (30003) per pinned version, read by a decoder written here from
UR's real-time tables ("Remote Control Via TCP/IP"), not from ursim's code: the message size and the
documented column of each field (gnuplot column k is the double at byte 4 + 8 (k - 1)). Values are
checked against RTDE's view of the same cycles (matched by controller time) and against physics."""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
import pytest
from sockets import recv_exact

from coopkin.ur.client import RTDEClient
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


#: Message size by version: CB3 3.10+ ends at safety status (column 139); e-Series 5.10+ at the
#: payload inertia (column 152).
SIZE = {3: 1116, 5: 1220}
#: Field -> (first column, count), as UR's table numbers them.
COLUMNS = {"time": (1, 1), "q_target": (2, 6), "q_actual": (32, 6), "tool_vector_actual": (56, 6),
           "tool_vector_target": (74, 6), "robot_mode": (95, 1), "joint_modes": (96, 6),
           "safety_mode": (102, 1), "speed_scaling": (118, 1), "program_state": (132, 1),
           "elbow_position": (133, 3), "elbow_velocity": (136, 3), "safety_status": (139, 1)}
E_SERIES_COLUMNS = {"payload_mass": (143, 1), "payload_cog": (144, 3), "payload_inertia": (147, 6)}
RTDE_NAMES = {"time": "timestamp", "q_target": "target_q", "q_actual": "actual_q",
              "tool_vector_actual": "actual_TCP_pose", "tool_vector_target": "target_TCP_pose",
              "robot_mode": "robot_mode", "joint_modes": "joint_mode", "safety_mode": "safety_mode",
              "speed_scaling": "speed_scaling", "program_state": "runtime_state",
              "elbow_position": "elbow_position", "elbow_velocity": "elbow_velocity",
              "safety_status": "safety_status", "payload_mass": "payload", "payload_cog": "payload_cog",
              "payload_inertia": "payload_inertia"}


def decode(package: bytes, series: int) -> dict[str, np.ndarray]:
    (size,) = struct.unpack_from(">i", package)
    assert size == len(package) == SIZE[series]
    columns = {**COLUMNS, **(E_SERIES_COLUMNS if series == 5 else {})}
    return {name: np.array(struct.unpack_from(f">{n}d", package, 4 + 8 * (first - 1)))
            for name, (first, n) in columns.items()}


@pytest.mark.parametrize(("series", "address"), [(3, "127.0.0.141"), (5, "127.0.0.142")])
def test_realtime_package_has_each_versions_layout_and_rtdes_values(series, address):
    names = sorted({RTDE_NAMES[k] for k in {**COLUMNS, **E_SERIES_COLUMNS}})
    rtde_rows: dict[float, dict] = {}
    lock = threading.Lock()

    def keep(values: dict, _arrival: float) -> None:
        with lock:
            rtde_rows[round(values["timestamp"], 6)] = values

    with serve(address, series) as sim:
        with socket.create_connection((address, 30002), timeout=3.0) as s:
            s.sendall(b"def moving():\n  set_payload(1.25, [0.01, 0.02, 0.03])\n"
                      b"  speedj([0.2, -0.1, 0.15, 0, 0, 0], 2.0, 5.0)\nend\n")
            deadline = time.monotonic() + 10.0  # closing with unread state would reset the link
            while sim.controller.program_name != "moving" and time.monotonic() < deadline:
                time.sleep(0.01)
        client = RTDEClient(address, names)
        client.on_data.append(keep)
        client.connect()
        try:
            with socket.create_connection((address, 30003), timeout=3.0) as sock:
                deadline = time.monotonic() + 30.0
                packages: list[dict[str, np.ndarray]] = []
                while len(packages) < 200 and time.monotonic() < deadline:
                    (size,) = struct.unpack(">i", recv_exact(sock, 4))
                    p = decode(struct.pack(">i", size) + recv_exact(sock, size - 4), series)
                    if p["program_state"][0] == 2:  # the program runs
                        packages.append(p)
            time.sleep(0.1)
        finally:
            client.close()
        period = sim.controller.period
    assert len(packages) == 200
    t = np.array([p["time"][0] for p in packages])
    steps = np.round(np.diff(t) / period)
    np.testing.assert_allclose(np.diff(t), steps * period, atol=1e-9)
    assert np.median(steps) == 1  # one package per control cycle
    matched = 0
    for p in packages:
        row = rtde_rows.get(round(p["time"][0], 6))
        if row is None:
            continue
        matched += 1
        for field, value in p.items():
            if field in E_SERIES_COLUMNS and series == 3:
                continue
            np.testing.assert_allclose(value, np.atleast_1d(row[RTDE_NAMES[field]]), atol=1e-9, err_msg=field)
    assert matched >= 100  # RTDE at the controller rate saw most of the same cycles
    last = packages[-1]
    assert last["robot_mode"][0] == 7 and last["safety_mode"][0] == 1 and last["safety_status"][0] == 1
    assert list(last["joint_modes"]) == [253] * 6
    # the elbow moves: its velocity is its position's rate of change (central differences)
    e = np.array([p["elbow_position"] for p in packages])
    v = np.array([p["elbow_velocity"] for p in packages])
    rate = (e[2:] - e[:-2]) / (t[2:] - t[:-2])[:, None]
    assert np.linalg.norm(v[-1]) > 0.05
    np.testing.assert_allclose(rate[-20:], v[-21:-1], atol=5e-3)
    if series == 5:
        np.testing.assert_allclose(last["payload_mass"], [1.25])
        np.testing.assert_allclose(last["payload_cog"], [0.01, 0.02, 0.03])


def test_a_client_that_never_reads_stays_connected_and_its_script_still_runs():
    # ur_rtde's script client sends programs on a script port and never reads the state stream
    with serve("127.0.0.138", 5) as sim, socket.create_connection(("127.0.0.138", 30003)) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        time.sleep(9.0)  # 4,500 unread packages (5.5 MB): more than the sender's socket buffer holds
        sock.sendall(b'def late():\n  textmsg("still connected")\nend\n')
        deadline = time.monotonic() + 5.0
        while "still connected" not in sim.controller.messages and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "still connected" in sim.controller.messages
