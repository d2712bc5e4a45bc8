"""The camera in the loop inside a Monte Carlo trial: ``coopkin run``'s path
(:mod:`coopkin.experiments.camera_loop`: the camera's pose from the cell's simulated hand-eye
routine, the box from verified global localization on a simulated depth frame, the grasp planned
from that estimate, the particle filter tracking the box during the carry) in the perturbed world.

No estimator reads the draw: the hand-eye arm stands on its perturbed base and reads its encoder
zero offsets, the camera hangs on its perturbed mount, and the estimates are formed with the cell
file's base poses. The truth only scores: the grasp pose error, whether the expected error covered
it, the camera's calibration error and the tracker's error."""

from __future__ import annotations

import numpy as np

from ..cell import Cell
from ..cell.path import object_start
from ..cell.world import CarryWorld
from ..experiments.camera_loop import CameraLoop, Perception, TrueWorld, grasp_scores, handeye_arm, perceive
from ..sim.scene import SceneSpec
from ..spatial import make_transform, rot_z
from ..vision.pipeline import check_graspable
from .perturbation import Perturbation


def perceive_trial(cell: Cell, perturbation: Perturbation, truth: SceneSpec, seed: int,
                   row: dict) -> Perception:
    """Calibrate the camera and localize the box in ``truth`` (the perturbed scene) as the cell's
    camera loop does, seeded ``seed``; add the grasp columns to ``row`` and then decide:
    GraspRefused (a refusal before any motion) when the estimate is not found, ambiguous or its
    expected error exceeds the cell's grasp tolerance."""
    world = TrueWorld(truth, tuple(np.asarray(o, float) for o in perturbation.encoder_offset_rad),
                      perturbation.encoder_tolerance_rad)
    row["grasp_accepted"] = False
    seen = perceive(cell, seed, world=world, check=False)
    row.update(grasp_columns(cell, seen))
    check_graspable(seen.estimate, cell.grasp.tolerance_mm, cell.grasp.tolerance_deg)
    row["grasp_accepted"] = True
    return seen


def grasp_columns(cell: Cell, seen: Perception) -> dict:
    """The perception figures of a trial row (see the README): the grasp pose's error against the
    true box (``grasp_pose_error_{mm,deg}``; ``grasp_pose_error_arm_mm``: its horizontal part seen
    from the hand-eye arm's base, nominal for the plan and true for the box, i.e. without that
    base's own error), the expected error and whether it covered the true one (both errors;
    ``grasp_error_arm_covered``: the arm's position error), the localization's
    status and score, the box's seeded placement offset and the hand-eye camera's error."""
    s = grasp_scores(seen)
    out = {k: s[k] for k in ("grasp_pose_error_mm", "grasp_pose_error_deg", "grasp_expected_error_mm",
                             "grasp_expected_error_deg")}
    out["grasp_error_covered"] = bool(s["grasp_pose_error_mm"] <= s["grasp_expected_error_mm"]
                                      and s["grasp_pose_error_deg"] <= s["grasp_expected_error_deg"])
    i = handeye_arm(cell)
    T_true = make_transform(rot_z(seen.truth.box_yaw), seen.truth.box_start())
    p_plan = np.linalg.solve(cell.arms[i].T_world_base, object_start(seen.plan)[:, 3])
    p_true = np.linalg.solve(np.asarray(seen.truth.mounts[i].T_world_base, float), T_true[:, 3])
    out["grasp_pose_error_arm_mm"] = 1e3 * float(np.linalg.norm((p_plan - p_true)[:2]))
    out["grasp_error_arm_covered"] = bool(out["grasp_pose_error_arm_mm"] <= s["grasp_expected_error_mm"])
    loc = s["localization"]
    out.update(localization_status=loc["status"], localization_score=loc["score"],
               box_placement_dx_mm=s["box_placement_offset_mm"][0],
               box_placement_dy_mm=s["box_placement_offset_mm"][1])
    if "handeye" in s:
        out["handeye_camera_error_mm"] = s["handeye"]["camera_error_mm"]
        out["handeye_camera_error_deg"] = s["handeye"]["camera_error_deg"]
    return out


def track(seen: Perception, cw: CarryWorld, seed: int) -> CameraLoop:
    """The tracker fed by the simulated camera during ``cw``'s carry (seeded ``seed``)."""
    camera = CameraLoop(seen, seed)
    camera.attach(cw)
    return camera


def tracking_columns(camera: CameraLoop) -> dict:
    """The tracker's figures over the carry (true box pose against its estimate, frames with a
    pose): position [mm] and rotation (modulo the box's symmetries) [deg] median and p95, frames,
    lost frames, and the median processing time per frame (a timing field)."""
    t = camera.tap.log.summary(camera.perception.model)
    out = {k: t[k] for k in ("tracking_position_error_mm_median", "tracking_position_error_mm_p95",
                             "tracking_rotation_error_deg_median", "tracking_rotation_error_deg_p95")}
    out.update(tracking_frames=t["frames"], tracking_lost_frames=t["lost_frames"],
               tracking_frame_median_wall_s=1e-3 * t["tracking_ms_per_frame_median"])
    return out
