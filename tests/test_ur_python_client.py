"""UR's own RTDE Python client (tests/data/ur_rtde_python_client, unmodified) against ``coopkin ursim``:
its record.py example at 10, 50 and 125 Hz with UR's full example recipe."""

from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


EXAMPLES = Path(__file__).parent / "data" / "ur_rtde_python_client" / "examples"
CB3_PERIOD = 0.008


def _record(address: str, hz: int, samples: int, out: Path) -> list[dict[str, str]]:
    run = subprocess.run([sys.executable, "record.py", "--host", address, "--frequency", str(hz),
                          "--samples", str(samples), "--output", str(out)],
                         cwd=EXAMPLES, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert "Complete!" in run.stdout, (run.stdout, run.stderr)
    with out.open() as f:
        return list(csv.DictReader(f, delimiter=" "))


@pytest.mark.parametrize(("hz", "samples", "steps"), [(10, 12, {12, 13}), (50, 40, {2, 3}), (125, 100, {1})])
def test_record_py_at_10_50_and_125_hz(tmp_path: Path, hz: int, samples: int, steps: set[int]) -> None:
    address = f"127.0.0.{150 + hz % 50}"
    with serve(address, 3) as sim:
        rows = _record(address, hz, samples, tmp_path / "robot_data.csv")
        q_now = np.array(sim.controller.snapshot["actual_q"])
    # record.py's counter starts at 1 and its last, non-blocking read adds a row only when a package is
    # already buffered then: samples - 1 or samples rows, depending on timing
    assert len(rows) in (samples - 1, samples)
    stamps = np.array([float(r["timestamp"]) for r in rows])
    cycles = np.diff(stamps) / CB3_PERIOD
    np.testing.assert_allclose(cycles, np.round(cycles), atol=1e-6)  # on controller cycles
    assert set(np.round(cycles).astype(int)) == steps  # the nearest cycles to 1/hz, as UR sends them
    assert abs(np.mean(cycles) - 125 / hz) < 0.5  # average rate: hz
    q = np.array([[float(rows[-1][f"actual_q_{j}"]) for j in range(6)]])
    np.testing.assert_allclose(q[0], q_now, atol=1e-6)  # the arm at rest: the recorded joints are its own
    assert int(rows[-1]["robot_mode"]) == 7 and int(rows[-1]["runtime_state"]) == 1


def test_control_loop_example_drives_the_arm_through_its_setpoints():
    """examples/example_control_loop.py (hard-wired to localhost:30004) with its PolyScope program
    translated to URScript (tests/data/rtde_control_loop.script), loaded and played over the dashboard."""
    import os
    import signal
    import socket

    from coopkin.kinematics import ik_ur, ur5
    from coopkin.spatial import urpose_to_pose

    setp1 = [-0.12, -0.43, 0.14, 0, 3.11, 0.04]
    setp2 = [-0.12, -0.51, 0.21, 0, 3.11, 0.04]
    model = ur5()
    q0 = ik_ur(model, urpose_to_pose(setp1), np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0]))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with serve("127.0.0.1", 3, arm=model, q0=q0, programs_dir=Path(__file__).parent / "data") as sim:
        with socket.create_connection(("127.0.0.1", 29999), timeout=3.0) as dash:
            f = dash.makefile("rb")
            f.readline()
            dash.sendall(b"load rtde_control_loop.script\n")
            assert f.readline() == b"Loading program: rtde_control_loop.script\n"
        proc = subprocess.Popen([sys.executable, "example_control_loop.py"], cwd=EXAMPLES, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            time.sleep(0.5)  # the example sets up its recipes, then the program starts
            with socket.create_connection(("127.0.0.1", 29999), timeout=3.0) as dash:
                f = dash.makefile("rb")
                f.readline()
                dash.sendall(b"play\n")
                assert f.readline() == b"Starting program\n"
            confirmed, visited = [], set()
            deadline = time.monotonic() + 40.0
            while len(visited) < 2 and len(confirmed) < 8 and time.monotonic() < deadline:
                line = proc.stdout.readline()
                assert line, proc.stderr.read()
                if line.startswith("Move to confirmed pose"):
                    confirmed.append(line)
                    tcp = np.array(sim.controller.snapshot["actual_TCP_pose"])
                    # at rest on one of the setpoints (the example's program copies the registers into
                    # its setpoint in a thread, so a move may start from the previous one: same pose)
                    dist = [np.linalg.norm(tcp[:3] - s[:3]) for s in (setp1, setp2)]
                    assert min(dist) < 1e-3, (tcp, dist)
                    visited.add(int(np.argmin(dist)))
            assert visited == {0, 1}, confirmed
            assert sim.controller.last_error is None, sim.controller.last_error
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
