"""The camera in the loop of `coopkin run`, before any motion, over seeds: the document's cell, the
camera from arm1's hand-eye routine, the box set down a seeded offset and yaw from the cell's pose
and localized; the error of the planar pose the grasp is planned from (x, y, yaw) against the
truth, and the expected error.

    python benchmarks/bench_camera_loop.py --seed0 100 --seeds 20 --out calib.json   # calibration seeds
    python benchmarks/bench_camera_loop.py --seed0 100 --seeds 20 --given-camera --out loc.json
    python benchmarks/bench_camera_loop.py --fit calib.json loc.json   # the model's constants
    python benchmarks/bench_camera_loop.py --seed0 0 --seeds 10 --out report.json    # reporting seeds

--given-camera gives the localization the true camera pose (the cell's camera without hand-eye):
its error is the localization's alone. --fit prints the expected-error model's constants
(coopkin.vision.pipeline.CELL_ERROR_MODEL): the localization term and the scales of the camera's
propagated error with which the expected error covers the true error on every seed of the files.
A run over seeds prints how often the expected error covers the true one (its coverage).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from coopkin.cell.shipped import document_cell
from coopkin.experiments.camera_loop import grasp_scores, perceive
from coopkin.vision.pipeline import GraspRefused


def one(seed: int, given_camera: bool = False) -> dict:
    cell = document_cell()
    if given_camera:
        cell = replace(cell, camera=replace(cell.camera, handeye=False))
    try:
        p = perceive(cell, seed, tolerance=(math.inf, math.inf))
    except GraspRefused as exc:
        return {"seed": seed, "refused": str(exc)}
    return {"seed": seed, **grasp_scores(p)}


def fit(rows: list[dict]) -> tuple[float, float, float, float]:
    """(L_mm, L_deg, K_mm, K_deg): the localization term, the largest error of the rows with a given
    camera (the localization's alone), and the smallest scales of the camera's propagated error
    (``handeye.object_sigma_mm``, ``_deg``) with which sqrt(L^2 + (K sigma)^2) covers the true
    error of every hand-eye row."""
    ok = [r for r in rows if "grasp_pose_error_mm" in r]
    given = [r for r in ok if "handeye" not in r]
    if not given or len(given) == len(ok):
        raise SystemExit("--fit needs rows with a given camera and rows with hand-eye")
    L_mm = max(r["grasp_pose_error_mm"] for r in given)
    L_deg = max(r["grasp_pose_error_deg"] for r in given)
    K_mm = K_deg = 0.0
    for r in ok:
        if "handeye" in r:
            he = r["handeye"]
            cam_mm = np.sqrt(max(0.0, r["grasp_pose_error_mm"] ** 2 - L_mm**2))
            cam_deg = np.sqrt(max(0.0, r["grasp_pose_error_deg"] ** 2 - L_deg**2))
            K_mm = max(K_mm, cam_mm / he["object_sigma_mm"])
            K_deg = max(K_deg, cam_deg / he["object_sigma_deg"])
    return float(L_mm), float(L_deg), float(K_mm), float(K_deg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("bench_camera_loop.json"))
    ap.add_argument("--given-camera", action="store_true", help="the true camera pose, no hand-eye")
    ap.add_argument("--fit", type=Path, nargs="+", default=None,
                    help="fit the localization term on these files' rows")
    a = ap.parse_args()
    if a.fit is not None:
        rows = [r for f in a.fit for r in json.loads(f.read_text())]
        L_mm, L_deg, K_mm, K_deg = fit(rows)
        print(f"over {len(rows)} rows: localization {L_mm:.3f} mm, {L_deg:.3f} deg; hand-eye scale "
              f"{K_mm:.3f} (position), {K_deg:.3f} (rotation)")
        return
    rows = []
    for s in range(a.seed0, a.seed0 + a.seeds):
        rows.append(one(s, a.given_camera))
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        a.out.write_text(json.dumps(rows, indent=1))
    ok = [r for r in rows if "grasp_pose_error_mm" in r]
    covered = sum(r["grasp_pose_error_mm"] <= r["grasp_expected_error_mm"]
                  and r["grasp_pose_error_deg"] <= r["grasp_expected_error_deg"] for r in ok)
    accepted = [r for r in ok if r["grasp_expected_error_mm"] <= 3.0 and r["grasp_expected_error_deg"] <= 1.0]
    e = np.array([[r[f"grasp_{k}"] for k in ("pose_error_mm", "pose_error_deg", "expected_error_mm")]
                  for r in ok])
    print(f"{len(ok)} of {len(rows)} localized; expected error covers the true error on {covered} "
          f"(coverage {covered / max(len(ok), 1):.0%}); {len(accepted)} within the 3 mm / 1 deg grasp "
          f"tolerance (accepted); grasp error median / max {np.median(e[:, 0]):.2f} / "
          f"{e[:, 0].max():.2f} mm, "
          f"{np.median(e[:, 1]):.3f} / {e[:, 1].max():.3f} deg; expected median {np.median(e[:, 2]):.2f} mm")


if __name__ == "__main__":
    main()
