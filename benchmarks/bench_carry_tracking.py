"""The camera-in-the-loop carry of `coopkin run`, recorded once and replayed through the tracker.

``--record DIR`` runs the main job's tracked carry on the document's cell (``--seed``, default 0):
the camera pose from arm1's hand-eye routine, the box localized before any motion, the grasp
planned from that estimate, the particle filter started from it (forced loss at 12 s), the arms'
pixels blanked by the self-filter. It keeps every depth frame the tracker was fed (as fed: filtered
and labelled with the estimated camera pose), the tracker's start pose and the true box poses
(scoring only). ``--replay DIR`` feeds the same frames to a fresh tracker (params from
``--params JSON``) with the same forced loss and prints the carry's tracking figures, so a tracker
change is measured on the carry's frames in a minute instead of a full run.

    python benchmarks/bench_carry_tracking.py --record /tmp/carry_frames
    python benchmarks/bench_carry_tracking.py --replay /tmp/carry_frames [--params '{"particles": 1}']
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

import numpy as np

from coopkin.cell.shipped import document_cell
from coopkin.experiments import tracking
from coopkin.experiments.camera_loop import CameraLoop, perceive
from coopkin.experiments.dual_arm import carry
from coopkin.vision import tracker as tracker_module
from coopkin.vision.camera import DepthFrame
from coopkin.vision.model import box_model
from coopkin.vision.tracker import ParticleTracker, TrackerParams
from coopkin.vision.verified import VerifiedLocalizer

T_LOSS = 12.0


def record(out: Path, seed: int) -> dict:
    """Run the camera-in-the-loop carry and keep the frames its tracker was fed."""
    frames, fed = [], {}
    update = tracker_module.ParticleTracker.update

    def keep(self, frame):
        frames.append((frame.t, frame.depth.astype(np.float32)))
        fed.setdefault("intrinsics", frame.intrinsics)
        fed.setdefault("T_world_camera", frame.T_world_camera)
        return update(self, frame)

    perception = perceive(document_cell(), seed)
    loop = CameraLoop(perception, seed, t_loss=T_LOSS)
    tracker_module.ParticleTracker.update = keep
    try:
        m = carry(perception.plan, out / "carry", figures=False, mcap=False, truth=perception.truth,
                  camera=loop, seed=seed)
    finally:
        tracker_module.ParticleTracker.update = update
    log = loop.tap.log
    T_wc = perception.T_world_camera
    np.savez(out / "frames.npz", t=np.array([f[0] for f in frames]), depth=np.stack([f[1] for f in frames]),
             truth=np.stack(log.true))
    assert np.array_equal(fed["T_world_camera"], T_wc)  # the frames carry the estimated camera pose
    first = {"T_world_camera": T_wc, "intrinsics": fed["intrinsics"],
             "T_camera_object": np.linalg.inv(T_wc) @ perception.estimate.T_world_object}
    (out / "first.pkl").write_bytes(pickle.dumps(first))
    return {"seed": seed, "grasp_pose_error_mm": m["grasp_pose_error_mm"],
            "grasp_pose_error_deg": m["grasp_pose_error_deg"],
            **{k: v for k, v in m["tracking"].items() if not isinstance(v, dict)}}


def replay(src: Path, params: dict) -> dict:
    """The carry's tracking figures of a fresh tracker on the recorded frames."""
    z = np.load(src / "frames.npz")
    first = pickle.loads((src / "first.pkl").read_bytes())
    K, T_wc = first["intrinsics"], first["T_world_camera"]
    obj = box_model(document_cell().object.size)
    trk = ParticleTracker(obj, VerifiedLocalizer(obj), TrackerParams(**params))
    trk.initialize(first["T_camera_object"], 0.0)
    log = tracking.TrackLog()
    forced = False
    for t, depth, truth in zip(z["t"], z["depth"], z["truth"], strict=True):
        if t >= T_LOSS and not forced:
            trk.force_loss()
            forced = True
        r = trk.update(DepthFrame(float(t), depth, K, T_wc))
        log.t.append(float(t))
        log.status.append(r.status)
        log.true.append(truth)
        log.est.append(None if r.T_camera_object is None else T_wc @ r.T_camera_object)
        log.commanded.append(truth[:3, 3])
        log.ms.append(1e3 * r.time_s)
    return log.summary(obj, T_LOSS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--record", type=Path, help="run the tracked carry and keep its frames here")
    mode.add_argument("--replay", type=Path, help="replay the frames kept here")
    ap.add_argument("--params", default="{}", help="TrackerParams fields as JSON (replay only)")
    ap.add_argument("--seed", type=int, default=None, help="the run's seed (record only; default 0)")
    a = ap.parse_args()
    tracking.one_core()
    if a.record is not None:
        if a.params != "{}":
            ap.error("--params applies to --replay only")
        print(json.dumps(record(a.record, 0 if a.seed is None else a.seed), indent=1))
        return
    if a.seed is not None:
        ap.error("--seed applies to --record only")
    try:
        params = json.loads(a.params)
        TrackerParams(**params)
    except (json.JSONDecodeError, TypeError) as exc:
        ap.error(f"--params: {exc}")
    print(json.dumps({"params": params, **replay(a.replay, params)}, indent=1))


if __name__ == "__main__":
    main()
