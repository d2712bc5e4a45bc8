"""Each script in examples/ runs as a user would run it and prints what it says it does."""

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_cli import write_scene_pcd

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(name: str, *args: str, cwd) -> str:
    res = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                         timeout=180, cwd=cwd)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


def test_one_arm_follows_a_path(tmp_path):
    out = run("one_arm_path.py", cwd=tmp_path)
    rms, peak = map(float, re.search(r"RMS ([\d.]+) mm, peak ([\d.]+) mm", out).groups())
    assert rms < 0.5 and peak < 3.0 and "stopped: no" in out


def test_two_arm_carry_of_a_custom_box(tmp_path):
    out = run("custom_box_carry.py", "box", cwd=tmp_path)
    assert "dropped False" in out
    m = json.loads((tmp_path / "box" / "metrics.json").read_text())
    assert m["provenance"]["cell"]["object"]["size"] == [0.16, 0.24, 0.12]
    assert m["object_position_peak_mm"] < 5.0 and (tmp_path / "box" / "run.mcap").stat().st_size > 10_000


def test_localize_a_box_in_a_pcd_file(tmp_path):
    T = write_scene_pcd(tmp_path / "scene.pcd")
    out = run("localize_pcd.py", "scene.pcd", cwd=tmp_path)
    assert ": ok," in out
    rows = out.split("T_camera_object =\n")[1].replace("[", " ").replace("]", " ").split()
    assert abs(float(rows[3]) - T[0, 3]) < 0.01 and abs(float(rows[11]) - T[2, 3]) < 0.01


@pytest.mark.realtime
@pytest.mark.skipif(importlib.util.find_spec("rtde_receive") is None, reason="ur_rtde is not installed")
def test_drive_ursim_with_ur_rtde(tmp_path):
    out = run("ursim_ur_rtde.py", "127.0.0.252", cwd=tmp_path)
    moved = float(re.search(r"base joint moved ([-+\d.]+) rad", out).group(1))
    assert abs(moved - 0.3) < 1e-3 and "robot mode 7" in out
