"""RTDE inputs as UR applies them, driven by ur_rtde's RTDEIOInterface and read back by
RTDEReceiveInterface (pip ur_rtde 1.6, unmodified, each interface in its own process): digital and
analog outputs show in the state, and the speed slider scales the arm's motion."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = [pytest.mark.realtime,
              pytest.mark.skipif(importlib.util.find_spec("rtde_io") is None,
                                 reason="ur_rtde (dev extra) is not installed")]

IO_CLIENT = r"""
import json, sys, time
import rtde_io
io = rtde_io.RTDEIOInterface(sys.argv[1])
steps = json.loads(sys.argv[2])
done = {}
for name, *args in steps:
    done[name] = getattr(io, name)(*args)
time.sleep(0.3)  # the interface sends without START; give the controller a few cycles
print(json.dumps(done))
io.disconnect()
"""

RECEIVE_CLIENT = r"""
import json, sys
import rtde_receive
r = rtde_receive.RTDEReceiveInterface(sys.argv[1])
print(json.dumps({"digital_out": r.getActualDigitalOutputBits(), "analog_out0": r.getStandardAnalogOutput0(),
                  "analog_out1": r.getStandardAnalogOutput1(), "speed_scaling": r.getSpeedScaling(),
                  "target_speed_fraction": r.getTargetSpeedFraction(), "qd": r.getActualQd()}))
r.disconnect()
"""


def _wait(condition, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.01)


def _run(code: str, *args: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(("series", "address"), [(3, "127.0.0.121"), (5, "127.0.0.122")])
def test_rtde_io_setters_show_in_the_received_state(series, address):
    with serve(address, series) as sim:
        done = _run(IO_CLIENT, address, json.dumps([
            ["setStandardDigitalOut", 1, True], ["setStandardDigitalOut", 6, True],
            ["setConfigurableDigitalOut", 2, True], ["setToolDigitalOut", 1, True],
            ["setAnalogOutputVoltage", 0, 0.25], ["setAnalogOutputCurrent", 1, 0.75],
        ]))
        assert all(v is True for v in done.values()), done
        bits = 1 << 1 | 1 << 6 | 1 << (8 + 2) | 1 << (16 + 1)
        _wait(lambda: sim.controller.snapshot["actual_digital_output_bits"] == bits)
        state = _run(RECEIVE_CLIENT, address)
        assert state["digital_out"] == bits
        assert state["analog_out0"] == pytest.approx(0.25) and state["analog_out1"] == pytest.approx(0.75)
        assert int(sim.controller.snapshot["actual_digital_output_bits"]) == bits
        _run(IO_CLIENT, address, json.dumps([["setStandardDigitalOut", 6, False]]))
        _wait(lambda: sim.controller.snapshot["actual_digital_output_bits"] == bits & ~(1 << 6))
        assert _run(RECEIVE_CLIENT, address)["digital_out"] == bits & ~(1 << 6)


def test_a_half_speed_slider_halves_a_speedj_observed_over_rtde():
    qd = [0.2, -0.1, 0.0, 0.0, 0.1, 0.0]
    with serve("127.0.0.123", 3) as sim:
        sim.controller.submit_program(f"def turn():\n  speedj({qd}, 2.0, 30)\nend\n")
        time.sleep(0.5)
        full = _run(RECEIVE_CLIENT, "127.0.0.123")
        done = _run(IO_CLIENT, "127.0.0.123", json.dumps([["setSpeedSlider", 0.5]]))
        assert done == {"setSpeedSlider": True}
        _wait(lambda: abs(sim.controller.snapshot["actual_qd"][0] - qd[0] / 2) < 1e-3)
        half = _run(RECEIVE_CLIENT, "127.0.0.123")
    np.testing.assert_allclose(full["qd"], qd, atol=2e-3)
    np.testing.assert_allclose(half["qd"], np.array(qd) / 2, atol=2e-3)
    assert full["speed_scaling"] == 1.0 and half["speed_scaling"] == pytest.approx(0.5)
    assert half["target_speed_fraction"] == pytest.approx(0.5)


def test_the_slider_scales_tool_space_motion_too():
    with serve("127.0.0.124", 3) as sim:
        c = sim.controller
        c.apply_inputs({"speed_slider_mask": 1, "speed_slider_fraction": 0.5})
        c.submit_program("def slide():\n  speedl([0.04, 0, 0, 0, 0, 0], 0.5, 30)\nend\n")
        _wait(lambda: c.runtime_state.name == "PLAYING")
        time.sleep(0.5)
        np.testing.assert_allclose(c.snapshot["actual_TCP_speed"][:3], [0.02, 0.0, 0.0], atol=1e-3)
        assert c.snapshot["speed_scaling"] == 0.5
