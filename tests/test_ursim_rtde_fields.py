"""Each pinned version's RTDE variable table: a CB3 3.15 answers NOT_FOUND for the outputs of e-Series
hardware (as a real CB3 does), an e-Series 5.11 serves them, both serve the rest of UR's RTDE guide.
The names are spelled here from the guide, not imported from ursim."""

from __future__ import annotations

import numpy as np
import pytest
from test_ursim import Client

from coopkin.ur.rtde import FieldType as T
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


#: Outputs of e-Series hardware, with their types: the tool's configurable output modes (guide: 5.2)
#: and the built-in F/T sensor's raw wrench (5.9); a CB3 has neither.
E_SERIES_ONLY = {"tool_output_mode": T.UINT8, "tool_digital_output0_mode": T.UINT8,
                 "tool_digital_output1_mode": T.UINT8, "ft_raw_wrench": T.VECTOR6D}
#: Outputs both generations have (a sample across the guide's table, CB3 3.x / e-Series 5.x versions).
BOTH = {"timestamp": T.DOUBLE, "actual_q": T.VECTOR6D, "elbow_position": T.VECTOR3D,
        "safety_status": T.INT32, "tcp_offset": T.VECTOR6D, "payload": T.DOUBLE, "payload_cog": T.VECTOR3D,
        "script_control_line": T.UINT32, "euromap67_input_bits": T.UINT32,
        "joint_position_deviation_ratio": T.DOUBLE, "output_double_register_24": T.DOUBLE}


@pytest.mark.parametrize(("series", "address"), [(3, "127.0.0.133"), (5, "127.0.0.134")])
def test_each_version_serves_its_own_rtde_outputs(series, address):
    names = [*BOTH, *E_SERIES_ONLY]
    with serve(address, series):
        client = Client(address)
        version = client.handshake()
        assert version.major == series
        reply = client.outputs(names, 10)
        expected = {**BOTH, **(E_SERIES_ONLY if series == 5 else dict.fromkeys(E_SERIES_ONLY, T.NOT_FOUND))}
        assert dict(zip(names, reply.types, strict=True)) == expected
        if series == 3:
            assert reply.recipe_id == 0  # the setup fails as a whole
            reply = client.outputs(list(BOTH), 10)  # what a CB3 has streams
        assert reply.recipe_id > 0
        client.start()
        row = client.data()
        client.close()
    assert row["timestamp"] > 0 and len(row["actual_q"]) == 6
    if series == 5:
        assert row["ft_raw_wrench"] == (0.0,) * 6 and row["tool_output_mode"] == 0


def test_e_series_streams_at_500_hz_with_timestamps_one_period_apart():
    with serve("127.0.0.135", 5):
        client = Client("127.0.0.135")
        client.handshake()
        assert client.outputs(["timestamp"], 500).recipe_id > 0
        client.start()
        stamps = np.array([client.data()["timestamp"] for _ in range(250)])
        client.close()
    steps = np.diff(stamps) / 0.002
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # whole controller periods of 2 ms
    assert np.mean(np.round(steps) == 1) >= 0.95  # every cycle sent (a loaded reader may skip a few)
