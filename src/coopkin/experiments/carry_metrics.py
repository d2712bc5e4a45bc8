"""Scores of one carry from its log and the simulation's ground truth (never fed back): object
errors, drift between the pads, forces, slip, joint speeds, positions and torques against each
arm's ratings, and two separate facts: "dropped" (the box centre moved more than 30 mm relative to
the pads, or the box reached its support before the place phase) and "contact lost" (a pad's force
below the threshold for the runner's number of periods)."""

from __future__ import annotations

import numpy as np

from ..carry import CarryLog
from ..cooperative import relative_pose
from ..grasp import GraspParams
from ..kinematics.model import ArmModel
from ..kinematics.presets import ratings
from ..spatial import orientation_error, rotation_angle

#: The box is dropped when its centre moves more than this [m] relative to the pads.
DROP_DISTANCE = 0.030
HELD = ("lift-off", "carry", "place")


def contact_lost(log: CarryLog, names: list[str], params: GraspParams) -> dict | None:
    """First pad whose force stayed below ``lost_fraction`` of the squeeze for ``lost_periods``
    periods while the box was held: arm, phase and time; None if contact was kept."""
    phase = np.asarray(log.phase)
    forces = np.asarray(log.forces)
    low = (forces < params.lost_fraction * np.asarray(params.squeeze_force)) & np.isin(phase, HELD)[:, None]
    run = np.zeros(len(names), dtype=int)
    for k in range(low.shape[0]):
        run = np.where(low[k], run + 1, 0)
        if np.any(run >= params.lost_periods):
            i = int(np.argmax(run))
            return {"arm": names[i], "phase": str(phase[k]), "t_s": float(log.t[k])}
    if log.stopped.startswith("contact lost") and len(phase):  # the runner stopped at the last period
        return {"arm": names[int(np.argmax(run))], "phase": str(phase[-1]), "t_s": float(log.t[-1])}
    return None


def _dropped(phase: np.ndarray, held: np.ndarray, k0: int, box: np.ndarray, tcp: np.ndarray,
             support: np.ndarray) -> tuple[bool, str, float]:
    rel = box[:, :3, 3] - tcp[:, :, :3, 3].mean(axis=1)
    moved = np.linalg.norm(rel - rel[k0], axis=1)
    moved_mm = float(1e3 * moved[held].max())
    if moved_mm > 1e3 * DROP_DISTANCE:
        k = int(np.argmax(held & (moved > DROP_DISTANCE)))
        return True, f"box moved {1e3 * moved[k]:.0f} mm relative to the pads during {phase[k]}", moved_mm
    lifted = np.cumsum(held & (support <= 0)) > 0  # the box has left its support at least once
    touched = (phase == "carry") & (support > 0) & lifted
    if np.any(touched):
        return True, "box reached its support during the carry, before the place phase", moved_mm
    return False, "", moved_mm


def carry_metrics(log: CarryLog, names: list[str], models: list[ArmModel], params: GraspParams,
                  period: float) -> dict:
    """Every score of a carry; ``models`` in the order of ``names``."""
    phase = np.asarray(log.phase)
    held = np.isin(phase, HELD)
    lost = contact_lost(log, names, params)
    out: dict = {"phases_start_s": dict(log.phases), "stopped": log.stopped, "contact_lost": lost or False}
    if not np.any(held) or not log.observed:
        return {**out, "dropped": False, "dropped_reason": "the box was never held"}
    box = np.array([o["box"] for o in log.observed])
    tcp = np.array([o["tcp"] for o in log.observed])
    p_d = np.asarray(log.p_object_d)
    err = 1e3 * np.linalg.norm(box[:, :3, 3] - p_d, axis=1)
    k0 = int(np.argmax(held))
    rel0 = [relative_pose(tcp[k0, 0], tcp[k0, i]) for i in range(len(names))]
    drift = [max(1e3 * np.linalg.norm(relative_pose(tcp[k, 0], tcp[k, i])[:3, 3] - rel0[i][:3, 3])
                 for k in np.flatnonzero(held)) for i in range(1, len(names))]
    dist = np.linalg.norm(tcp[:, 1:, :3, 3] - tcp[:, :1, :3, 3], axis=2)
    # Scored on the true contact forces where the world provides them (else on what the loop read).
    forces = (np.array([o["forces_true"] for o in log.observed]) if "forces_true" in log.observed[0]
              else np.asarray(log.forces))
    slips = {}
    for i, n in enumerate(names):
        rel = np.array([relative_pose(tcp[k, i], box[k])[:3, 3] for k in range(len(box))])
        slips[n] = float(1e3 * np.linalg.norm(rel[held] - rel[k0], axis=1).max())
    qd = np.asarray(log.qd_cmd)
    q = np.asarray(log.q)
    torque = np.abs(np.array([o["torque"] for o in log.observed]))
    e_arm = 1e3 * np.linalg.norm(np.asarray(log.e)[:, :, :3], axis=2)
    support = np.array([o.get("support_force", 0.0) for o in log.observed])
    dropped, reason, moved_mm = _dropped(phase, held, k0, box, tcp, support)
    # How far the box turned from its pose at the first sample (it may rest turned by its yaw).
    rot = np.array([np.degrees(rotation_angle(box[0, :3, :3].T @ T[:3, :3])) for T in box])
    # The box's rotation away from its reference orientation (the identity on the document's paths).
    ori = np.degrees(np.array([np.linalg.norm(orientation_error(Rd, T[:3, :3], full=True))
                               for Rd, T in zip(log.R_object_d, box, strict=True)]))
    carry = phase == "carry"
    f_err = (forces - np.asarray(log.squeeze_target)).mean(axis=1)
    if len(log.T_object_measured):
        est = np.asarray(log.T_object_measured)
        est_err = 1e3 * np.linalg.norm(est[:, :3, 3] - box[-est.shape[0]:, :3, 3], axis=1)
        out["object_estimate_error_peak_mm"] = float(est_err[held[-est.shape[0]:]].max())
    speed_ratio = {n: float((np.abs(qd[:, i]) / m.limits.qd_max).max()) for i, (n, m) in
                   enumerate(zip(names, models, strict=True))}
    margin = {n: float(np.min(np.minimum(q[:, i] - m.limits.q_min, m.limits.q_max - q[:, i])))
              for i, (n, m) in enumerate(zip(names, models, strict=True))}
    torque_ratio = {n: float((torque[:, i] / np.asarray(ratings(m.name).torque)).max())
                    for i, (n, m) in enumerate(zip(names, models, strict=True))}
    out.update({
        "object_orientation_rms_deg": float(np.sqrt(np.mean(ori[held] ** 2))),
        "object_orientation_peak_deg": float(ori[held].max()),
        "carry_error_median_mm": float(np.median(err[carry])) if carry.any() else None,
        "corner_spike_mm": float(err[carry].max() - np.median(err[carry])) if carry.any() else None,
        "squeeze_error_median_n": float(np.median(f_err[carry])) if carry.any() else None,
        "squeeze_within_0_5n_fraction": float(np.mean(np.abs(f_err[carry]) <= 0.5)) if carry.any() else None,
        "object_position_rms_mm": float(np.sqrt(np.mean(err[held] ** 2))),
        "object_position_peak_mm": float(err[held].max()),
        "object_rotation_peak_deg": float(rot[held].max()),
        "relative_tcp_drift_mm": float(max(drift, default=0.0)),
        "pad_distance_drift_mm": float(1e3 * np.abs(dist[held] - dist[k0]).max()) if len(names) > 1 else 0.0,
        "min_normal_force_n": {n: float(forces[held, i].min()) for i, n in enumerate(names)},
        "mean_normal_force_n": {n: float(forces[held, i].mean()) for i, n in enumerate(names)},
        "slip_mm": slips,
        "box_moved_relative_to_pads_mm": moved_mm,
        "arm_tracking_error_peak_mm": {n: float(e_arm[held, i].max()) for i, n in enumerate(names)},
        "arm_tracking_error_median_mm": {n: float(np.median(e_arm[held, i])) for i, n in enumerate(names)},
        "max_joint_speed_rad_s": float(np.abs(qd).max()),
        "joint_speed_ratio_peak": speed_ratio,
        "joint_speeds_within_limits": bool(max(speed_ratio.values()) <= 1.0),
        "joint_limit_margin_rad": margin,
        "joints_within_limits": bool(min(margin.values()) >= 0.0),
        "joint_torque_peak_n_m": {n: np.round(torque[:, i].max(axis=0), 2).tolist()
                                  for i, n in enumerate(names)},
        "joint_torque_ratio_peak": torque_ratio,
        "torques_within_ratings": bool(max(torque_ratio.values()) <= 1.0),
        "pads_in_contact_whole_carry": bool(np.all(forces[held] > 0)),
        "dropped": dropped,
        "dropped_reason": reason,
        "simulated_time_s": float(log.t[-1] + period),
    })
    return out
