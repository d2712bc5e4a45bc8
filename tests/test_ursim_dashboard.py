"""The dashboard server against ur_rtde's DashboardClient (pip ur_rtde 1.6, unmodified, in its own
process), for CB3 and e-Series: every method of the Python binding, and what the controller did."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time

import pytest

from coopkin.ursim.main import serve
from coopkin.ursim.modes import RobotMode, RuntimeState

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = [pytest.mark.realtime,
              pytest.mark.skipif(importlib.util.find_spec("dashboard_client") is None,
                                 reason="ur_rtde (dev extra) is not installed")]

CLIENT = r"""
import json, sys, time
import dashboard_client

def call(fn, *args):
    try:
        return fn(*args)
    except Exception as exc:
        return "raised: " + str(exc)

d = dashboard_client.DashboardClient(sys.argv[1])
d.connect()
out = {"connected": d.isConnected()}
for step in json.loads(sys.argv[2]):
    name, args = step[0], step[1:]
    if name == "sleep":
        time.sleep(args[0])
        continue
    out.setdefault(name, []).append(call(getattr(d, name), *args))
print(json.dumps(out))
d.disconnect()
"""


def run_client(address: str, steps: list[list[object]]) -> dict[str, list[object]]:
    out = subprocess.run([sys.executable, "-c", CLIENT, address, json.dumps(steps)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


PROGRAM = "def waiting():\n  while True:\n    sync()\n  end\nend\n"


@pytest.mark.parametrize(("series", "address"), [(3, "127.0.0.101"), (5, "127.0.0.102")])
def test_every_dashboard_client_method(tmp_path, series, address):
    (tmp_path / "waiting.script").write_text(PROGRAM)
    (tmp_path / "polyscope.urp").write_bytes(b"\x1f\x8b not a program this controller can run")
    with serve(address, series, programs_dir=tmp_path) as sim:
        c = sim.controller
        r = run_client(address, [
            ["robotmode"], ["safetymode"], ["safetystatus"], ["polyscopeVersion"], ["getSerialNumber"],
            ["getRobotModel"], ["isInRemoteControl"], ["programState"], ["running"], ["getLoadedProgram"],
            ["loadURP", "polyscope.urp"], ["loadURP", "missing.script"], ["loadURP", "waiting.script"],
            ["getLoadedProgram"], ["isProgramSaved"], ["play"], ["sleep", 0.3], ["running"], ["programState"],
            ["pause"], ["programState"], ["play"], ["stop"], ["running"],
            ["popup", "hello"], ["closePopup"], ["closeSafetyPopup"], ["addToLog", "from ur_rtde"],
            ["powerOff"], ["robotmode"], ["powerOn"], ["sleep", 0.1], ["robotmode"], ["brakeRelease"],
            ["sleep", 0.1], ["robotmode"], ["unlockProtectiveStop"], ["restartSafety"], ["sleep", 0.1],
            ["robotmode"], ["brakeRelease"], ["send", "is in remote control\n"], ["receive"],
            ["send", "isProgramSaved\n"], ["receive"], ["quit"],
        ])
        assert r["connected"] is True
        assert r["robotmode"][:1] == ["Robotmode: RUNNING"]
        assert r["safetymode"] == ["Safetymode: NORMAL"] and r["safetystatus"] == ["Safetystatus: NORMAL"]
        assert r["polyscopeVersion"] == [".".join(map(str, c.spec.version))]  # ur_rtde parses the reply
        if series == 5:
            assert r["getSerialNumber"][0].isdigit() and r["getRobotModel"] == ["UR5"]
        else:  # PolyScope 3 has neither command; ur_rtde refuses the first itself
            assert "not supported" in r["getSerialNumber"][0]
            assert r["getRobotModel"] == ["could not understand: 'get robot model'"]
        assert r["programState"][0] == "STOPPED <unnamed>" and r["running"][0] is False
        assert r["getLoadedProgram"][0] == "No program loaded"
        urp, missing, script = r["loadURP"]
        assert "Error while loading program: polyscope.urp" in urp  # ur_rtde raises on UR's refusal
        assert "File not found: missing.script" in missing
        assert script is None  # accepted
        assert r["getLoadedProgram"][1] == f"Loaded program: {tmp_path / 'waiting.script'}"
        assert r["isProgramSaved"] == [False]  # ur_rtde 1.6 reads UR's "true <name>" as False
        assert r["running"][1] is True and r["programState"][1] == "PLAYING waiting"
        assert r["programState"][2] == "PAUSED waiting" and r["running"][2] is False
        for name in ("play", "pause", "stop", "popup", "closePopup", "closeSafetyPopup", "addToLog",
                     "powerOff", "powerOn", "brakeRelease", "unlockProtectiveStop", "restartSafety"):
            assert all(v is None for v in r[name]), (name, r[name])
        assert r["robotmode"][1:] == ["Robotmode: POWER_OFF", "Robotmode: IDLE", "Robotmode: RUNNING",
                                      "Robotmode: POWER_OFF"]  # a safety restart powers the arm off
        assert r["isInRemoteControl"] == ([True] if series == 5 else [False])
        assert r["receive"][0] == ("true" if series == 5 else "could not understand: 'is in remote control'")
        assert r["receive"][1] == "true waiting.script"
        assert "dashboard log: from ur_rtde" in c.messages
        deadline = time.monotonic() + 2.0
        while c.robot_mode is not RobotMode.RUNNING and time.monotonic() < deadline:
            time.sleep(0.02)
        assert c.robot_mode is RobotMode.RUNNING and c.runtime_state is RuntimeState.STOPPED


def test_shutdown_sets_the_event_that_stops_the_process():
    with serve("127.0.0.103", 3) as sim:
        assert not sim.shutdown_event.is_set()
        r = run_client("127.0.0.103", [["shutdown"]])
        assert r["shutdown"] == [None] and sim.shutdown_event.is_set()
