"""Every `coopkin` command the README shows, run as written (subprocess, in a temporary folder with
the fixture files it names; servers probed in a real browser or on their ports, then stopped), and
the README's results table against the figures those fresh runs produce."""

import json
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest
from sockets import interruptible
from test_cli import write_scene_pcd
from test_logs import read
from test_view import CHROMIUM, NODES, assert_moving_scene, canvas_shots, listening

from coopkin.logs.carry import held_mask
from coopkin.report import results

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: The README's commands this module runs (each exactly as written).
HERE = {"coopkin run", "coopkin run --no-camera", "coopkin run --view --no-camera",
        "coopkin view runs/carry/run.mcap",
        "coopkin experiment step", "coopkin experiment singular", "coopkin experiment strategies",
        "coopkin localize --box 0.2 0.2 0.2 --cloud scene.pcd"}


def readme_commands() -> set[str]:
    """Every `coopkin ...` command in the README: inline code and lines of code blocks."""
    found = {m.strip() for m in re.findall(r"`(coopkin [^`]+)`", README)}
    for lang, block in re.findall(r"```([a-z]*)\n(.*?)```", README, flags=re.S):
        if lang not in ("", "bash", "sh"):
            continue
        for line in block.splitlines():
            m = re.match(r"(?:.*&&\s*)?(?:\.venv/bin/)?(coopkin\s[^#]*)", line.strip())
            if m:
                found.add(m.group(1).strip())
    return found


def coopkin(cmd: str, cwd, timeout: float = 300) -> subprocess.CompletedProcess:
    argv = shlex.split(cmd)[1:]
    return subprocess.run([sys.executable, "-m", "coopkin", *argv], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def test_every_readme_command_is_run_by_a_test():
    tests = "\n".join(p.read_text() for p in (ROOT / "tests").glob("test_*.py"))
    tests = re.sub(r'",\s+"', '", "', tests)  # argv lists wrapped over lines
    missing = []
    for cmd in sorted(readme_commands()):
        argv = [a for a in shlex.split(cmd)[1:] if a not in ("-q", "-v", "--quiet", "--verbose")]
        # as an argv list, with or without the subcommand (helpers that prepend it)
        forms = {", ".join(f'"{a}"' for a in args) for args in (argv, argv[1:]) if args}
        if cmd not in HERE and not any(f in tests for f in forms):
            missing.append(cmd)
    assert not missing, f"README commands no test runs: {missing}"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A fresh folder in which the README's commands ran (as a user would: runs/ under it)."""
    cwd = tmp_path_factory.mktemp("readme")
    res = coopkin("coopkin run --no-camera", cwd)
    assert res.returncode == 0, res.stderr[-3000:]
    for cmd in ("coopkin experiment step", "coopkin experiment singular", "coopkin experiment strategies"):
        res = coopkin(cmd, cwd)
        assert res.returncode == 0, (cmd, res.stderr[-3000:])
    return cwd


def test_headline_main_job_with_the_camera_in_the_loop(tmp_path):
    """The README's headline command, as written: the grasp planned from the camera's estimate
    within the grasp's tolerance, the carry held, the tracker's frames scored against the truth."""
    res = coopkin("coopkin run", tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((tmp_path / "runs" / "carry" / "metrics.json").read_text())
    p = m["perception"]
    assert p["grasp_pose_error_mm"] <= 3.0 and p["grasp_pose_error_deg"] <= 1.0
    assert p["grasp_pose_error_mm"] > 0  # scored against the truth, not the estimate itself
    for run in ("carry", "carry_speedj_hold_72ms"):
        assert not m[run]["dropped"] and not m[run]["contact_lost"]
    assert m["tracking"]["frames"] > 100 and m["tracking"]["lost_frames"] < m["tracking"]["frames"] // 10


def test_main_job_log_reproduces_its_rms_and_report_has_stills_and_video(runs):
    carry = runs / "runs" / "carry"
    msgs, _ = read(carry / "run.mcap")
    starts = {m.msg.removeprefix("phase "): s for s, m in msgs["/rosout"]}
    t = np.array([s for s, _ in msgs["/object/pose/measured"]])
    err = [np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in msgs[k]])
           for k in ("/object/pose/measured", "/object/pose/desired")]
    e = 1e3 * np.linalg.norm(err[0] - err[1], axis=1)[held_mask(t, starts)]
    rms = json.loads((carry / "carry" / "metrics.json").read_text())["object_position_rms_mm"]
    assert abs(np.sqrt(np.mean(e ** 2)) - rms) <= 1e-6
    html = (carry / "index.html").read_text()
    stills = sorted((carry / "media").glob("still_*.png"))
    assert len(stills) == 7 and all(f"media/{p.name}" in html for p in stills)
    for p in stills:
        assert iio.imread(p).std() > 20
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(carry / "media" / "carry.mp4"))
    assert frames == json.loads((carry / "metrics.json").read_text())["carry"]["media"]["video_frames"] > 50
    assert "<video src='media/carry.mp4'" in html


def test_readme_results_table_matches_the_fresh_run(runs):
    fresh = results.generate(runs / "runs")
    written = results.parse(README)
    assert len(fresh) >= 7
    problems = {label: results.disagreements(written.get(label, ""), cell) for label, cell in fresh.items()}
    assert not {k: v for k, v in problems.items() if v}, problems


def test_localize_as_in_the_readme(tmp_path):
    write_scene_pcd(tmp_path / "scene.pcd")
    res = coopkin("coopkin localize --box 0.2 0.2 0.2 --cloud scene.pcd", tmp_path)
    assert res.returncode == 0 and res.stdout.startswith("status: ok"), res.stderr


def serve(cmd: str, cwd, probe: tuple[str, int]) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "coopkin", *shlex.split(cmd)[1:]], cwd=cwd,
                            preexec_fn=interruptible, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 90
    while True:
        try:
            socket.create_connection(probe, timeout=1.0).close()
            return proc
        except OSError:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, f"{cmd} did not listen on {probe}"
            time.sleep(0.3)


def stop(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM,
                              args=["--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-sandbox"])
        yield b
        b.close()


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed")
def test_live_view_as_in_the_readme(browser, tmp_path):
    proc = serve("coopkin run --view --no-camera", tmp_path, ("127.0.0.1", 8080))
    try:
        assert listening(8080) == {"127.0.0.1"}
        a, b = canvas_shots(browser, 8080)
        assert proc.poll() is None  # the carry is still running (paced to real time)
        assert_moving_scene(a, b)
    finally:
        stop(proc)
    log = proc.stderr.read()
    assert all(n in log for n in [*NODES, "/camera"])


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed")
def test_replay_as_in_the_readme(browser, runs):
    proc = serve("coopkin view runs/carry/run.mcap", runs, ("127.0.0.1", 8080))
    try:
        assert listening(8080) == {"127.0.0.1"}
        assert_moving_scene(*canvas_shots(browser, 8080))
    finally:
        assert stop(proc) == 0
    log = proc.stderr.read()
    assert all(n in log for n in NODES)
