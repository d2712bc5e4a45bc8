"""Speed of the camera + tracker carry, as `coopkin run` runs it (experiments.camera_loop): the
document's two-arm carry planned from the camera's estimate, the depth camera at 30 Hz, 640 x 480,
each frame rendered by MuJoCo's OpenGL renderer (EGL; Mesa's llvmpipe without a GPU), given the
Kinect noise, the arms' own pixels blanked by the self-filter, and tracked by the particle filter
to a pose. Reports the real-time factor (simulated time / wall time of the carry loop) and where
the time goes: render (the depth image and its incidence angles), noise (the Kinect model),
self-filter, tracker (one update per frame, to the pose), physics (``SimWorld.advance``: the arms'
servos and ``mj_step``), compiled (the control periods and their physics run between frames in one
compiled call each, :mod:`coopkin.carry_loop`, where the runner allows it) and control (the rest of
the loop: sensing, the cooperative step, logging, in Python). A self-filter the tracker's global
localization asks for (the whole image, see ``CameraLoop``) counts as tracker time.
Wall and CPU time are both given (CPU: this process's own, every thread; llvmpipe renders on
``LP_NUM_THREADS`` threads, by default one per core). Perception before the carry (hand-eye,
global localization) is not part of the loop and not timed here; a 1 cm lift with the camera runs
first, untimed, so that numba's kernels are compiled (and cached) before the timed carry. With
``--window`` the camera simulates only the window around the tracked object on most frames
(``CameraLoop.window``: the whole image every 10th frame and whenever the tracker has no pose).

One core, one rendering thread, and the default (run both; the README reports both):
    LP_NUM_THREADS=1 PYTHONPATH=src taskset -c 0 .venv/bin/python benchmarks/bench_camera_carry.py
    PYTHONPATH=src .venv/bin/python benchmarks/bench_camera_carry.py [--quick] [--seed S] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from coopkin.carry_loop import CompiledPeriod
from coopkin.cell.shipped import document_cell
from coopkin.cell.world import with_document_run
from coopkin.experiments import camera_loop, dual_arm
from coopkin.robots.sim import SimWorld
from coopkin.sim.scene import scene_spec
from coopkin.vision.camera import Intrinsics
from coopkin.vision.kinect import KinectNoise
from coopkin.vision.pipeline import GraspRefused
from coopkin.vision.render import DepthRenderer, incidence_angles
from coopkin.vision.self_filter import SelfFilter
from coopkin.vision.sim_camera import SimDepthCamera
from coopkin.vision.tracker import ParticleTracker

#: Wrapped callables and their labels; "control" is the loop's time outside all of them.
PARTS = [(SimDepthCamera, "true_depth", "render"), (KinectNoise, "apply", "noise"),
         (SelfFilter, "apply", "self-filter"), (ParticleTracker, "update", "tracker"),
         (SimWorld, "advance", "physics"), (CompiledPeriod, "run", "compiled")]


class Split:
    """Wall and CPU seconds spent inside wrapped callables, by label, while ``armed``; a call
    inside another wrapped call counts once, in the outer one's label."""

    def __init__(self) -> None:
        self.armed, self._depth = False, 0
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def wrap(self, owner: object, name: str, label: str) -> None:
        f = getattr(owner, name)

        def timed(*a, **k):
            if not self.armed or self._depth:
                return f(*a, **k)
            t, c = time.perf_counter(), time.process_time()
            self._depth += 1
            try:
                return f(*a, **k)
            finally:
                self._depth -= 1
                self.wall[label] = self.wall.get(label, 0.0) + time.perf_counter() - t
                self.cpu[label] = self.cpu.get(label, 0.0) + time.process_time() - c
                self.calls[label] = self.calls.get(label, 0) + 1

        setattr(owner, name, timed)


def reference(seen: camera_loop.Perception, rays: int = 3, renders: int = 20) -> dict:
    """CPU ms per 640 x 480 true depth frame (depth and incidence angles, before the noise) of the
    true scene (arms parked): MuJoCo's ray casting through every pixel centre with the surface
    normals (``mj_multiRay``: the camera before the renderer) against the renderer, and the largest
    difference of their depths on the box's pixels [mm]."""
    mj = scene_spec(seen.truth).compile()
    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    T, K = seen.truth.T_world_camera, Intrinsics.from_fov()
    r = K.ray_directions().reshape(-1, 3)
    z_per_dist = 1.0 / np.linalg.norm(r, axis=1)
    dirs = np.ascontiguousarray((r * z_per_dist[:, None]) @ T[:3, :3].T).ravel()
    n = r.shape[0]
    geom, dist, normal = np.zeros(n, np.int32), np.zeros(n), np.zeros(3 * n)
    c = time.process_time()
    for _ in range(rays):
        mujoco.mj_multiRay(mj, d, T[:3, 3], dirs, None, 1, -1, geom, dist, normal, n, 2 * K.z_max)
    ray_ms = 1e3 * (time.process_time() - c) / rays
    renderer = DepthRenderer(mj, K)
    renderer.depth(d, T)
    c = time.process_time()
    for _ in range(renders):
        depth = renderer.depth(d, T)
        incidence_angles(depth, K)
    render_ms = 1e3 * (time.process_time() - c) / renders
    box = geom == mj.geom("box_geom").id
    err = 1e3 * float(np.abs(depth.ravel()[box] - (dist * z_per_dist)[box]).max())
    return {"mj_multiRay_cpu_ms": ray_ms, "render_cpu_ms": render_ms, "box_depth_max_difference_mm": err}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 3 cm lift instead of the document's path")
    ap.add_argument("--seed", type=int, default=1, help="placement, hand-eye and camera noise seed "
                    "(default 1: the document cell's default seed 0 is refused before motion today)")
    ap.add_argument("--window", action="store_true", help="simulate only the window around the tracked "
                    "object on most frames (CameraLoop.window)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args()
    cell = document_cell()
    if args.quick:
        cell = with_document_run(cell, 0.0, 0.03, 0.0)
    try:
        seen = camera_loop.perceive(cell, args.seed)
    except GraspRefused as exc:
        print(f"bench_camera_carry: seed {args.seed} refused before motion: {exc}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:  # compiles numba's kernels (cached on disk) untimed
        dual_arm.carry(with_document_run(seen.plan, 0.0, 0.01, 0.0), Path(tmp), truth=seen.truth,
                       camera=camera_loop.CameraLoop(seen, args.seed, window=args.window), figures=False,
                       mcap=False,
                       label="warm-up")
    ref = reference(seen)
    split = Split()
    for owner, name, label in PARTS:
        split.wrap(owner, name, label)
    loop = camera_loop.CameraLoop(seen, args.seed, window=args.window)
    load0 = os.getloadavg()[0]
    attach = loop.attach

    def attach_and_arm(cw) -> None:
        attach(cw)
        split.armed = True

    loop.attach = attach_and_arm
    c0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        m = dual_arm.carry(seen.plan, Path(tmp), truth=seen.truth, camera=loop, figures=False, mcap=False,
                           label="bench")
    cpu = time.process_time() - c0
    wall, simulated = m["wall_time_s"], m["simulated_time_s"]
    frames = len(loop.tap.log.t)
    labels = list(dict.fromkeys(label for *_, label in PARTS))
    split.wall["control"] = wall - sum(split.wall.get(k, 0.0) for k in labels)
    split.cpu["control"] = cpu - sum(split.cpu.get(k, 0.0) for k in labels)  # includes metrics
    tracking, sim = m["tracking"], loop.tap.camera
    res = {"seed": args.seed, "quick": args.quick, "window": args.window, "frames": frames,
           "simulated_s": simulated,
           "loop_wall_s": wall, "real_time_factor": simulated / wall, "cpu_s": cpu,
           "real_time_factor_cpu": simulated / cpu, "loop_cpu_s": m["cpu_time_s"],
           "real_time_factor_loop_cpu": simulated / m["cpu_time_s"],
           "lp_num_threads": os.environ.get("LP_NUM_THREADS", "default"),
           "cpus": sorted(os.sched_getaffinity(0)), "load_average_start": load0,
           "load_average_end": os.getloadavg()[0],
           "split_wall_s": {k: split.wall.get(k, 0.0) for k in [*labels, "control"]},
           "split_cpu_s": {k: split.cpu.get(k, 0.0) for k in [*labels, "control"]},
           "ms_per_frame_wall": {k: 1e3 * split.wall.get(k, 0.0) / frames for k in [*labels, "control"]},
           "tracking_position_error_mm_median": tracking["tracking_position_error_mm_median"],
           "tracking_position_error_mm_p95": tracking["tracking_position_error_mm_p95"],
           "simulated_pixel_fraction": sim.pixels / (frames * sim.camera.K.width * sim.camera.K.height),
           "lost_frames": tracking["lost_frames"], "dropped": m["dropped"], "stopped": m.get("stopped"),
           "reference": ref}
    print(f"camera carry (seed {args.seed}{', window' if args.window else ''}): {simulated:.1f} s simulated, "
          f"{frames} frames at 30 Hz "
          f"640x480 in {wall:.1f} s wall: {res['real_time_factor']:.2f}x real time "
          f"({res['real_time_factor_cpu']:.2f}x in CPU time with the carry's setup and metrics, "
          f"{res['real_time_factor_loop_cpu']:.2f}x in the loop's own; "
          f"LP_NUM_THREADS {res['lp_num_threads']}, "
          f"CPUs {res['cpus']}, load average {load0:.1f} -> {res['load_average_end']:.1f})")
    for k in [*labels, "control"]:
        w, c = split.wall.get(k, 0.0), split.cpu.get(k, 0.0)
        print(f"  {k:12s} {w:7.2f} s wall ({100 * w / wall:4.1f} %, {1e3 * w / frames:6.2f} ms per frame), "
              f"CPU {c:7.2f} s")
    print(f"  budget for 2x real time: {1e3 / 30 / 2:.1f} ms per frame; tracking error median "
          f"{res['tracking_position_error_mm_median']:.2f} mm, p95 "
          f"{res['tracking_position_error_mm_p95']:.2f} mm, lost frames {res['lost_frames']}; pixels "
          f"simulated {100 * res['simulated_pixel_fraction']:.1f} % of the frames' 640x480")
    print(f"  one true depth frame (+ incidence), same run, CPU: mj_multiRay "
          f"{ref['mj_multiRay_cpu_ms']:.1f} ms, renderer {ref['render_cpu_ms']:.1f} ms (box depths within "
          f"{ref['box_depth_max_difference_mm']:.4f} mm)")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
