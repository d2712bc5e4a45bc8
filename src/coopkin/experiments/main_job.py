"""``coopkin run``: a cell's carry on the simulation (the document's by default), once as coopkin runs
it and once with the document's 72 ms speedj hold for contrast, with figures, metrics and a one-page
HTML summary."""

from __future__ import annotations

import logging
from pathlib import Path

from ..cell import Cell
from ..cell.shipped import document_cell
from ..kinematics.model import ArmModel
from ..report.html import Check, write_summary
from ..robots.latency import LatencyModel
from .common import write_metrics
from .dual_arm import carry

FIGURES = ["xyz_path.png", "z_path.png", "arm_errors.png", "object_error.png", "forces.png"]
_log = logging.getLogger(__name__)
DOCUMENT_HOLD_S = 0.072
#: The tracker's state is dropped this far into the tracked carry [s] (recovery is scored).
TRACKING_LOSS_S = 12.0
#: Checks that depend on computing speed: shown in the report, never a reason for a non-zero exit
#: code (the recovery time adds the processing time of the frames after the loss).
TIMING_CHECKS = ("real-time factor", "time per frame median (one core)", "recovery after a forced loss")


def _at_most(m: dict, label: str, key: str, unit: str, bound: float, judged: bool = True) -> Check:
    """A check "measured <= bound" on metric ``key``; ``judged=False`` shows it without a verdict."""
    return Check(label, f"{m[key]:.3g} {unit}", f"<= {bound:g} {unit}", (m[key] <= bound) if judged else None)


def _checks(m: dict, with_targets: bool) -> list[Check]:
    forces = m["min_normal_force_n"]
    limits = [("object position RMS", "object_position_rms_mm", "mm", 2.0),
              ("object position peak", "object_position_peak_mm", "mm", 5.0),
              ("object rotation peak", "object_rotation_peak_deg", "deg", 1.0),
              ("relative TCP drift", "relative_tcp_drift_mm", "mm", 1.0)]
    return [
        *(_at_most(m, *row, judged=with_targets) for row in limits),
        Check("min normal force per pad", ", ".join(f"{k} {v:.1f} N" for k, v in forces.items()),
              "> 0 (contact kept)", all(v > 0 for v in forces.values()) if with_targets else None),
        Check("slip box vs pad", ", ".join(f"{k} {v:.2f} mm" for k, v in m["slip_mm"].items()), "", None),
        Check("max joint speed", f"{m['max_joint_speed_rad_s']:.3g} rad/s", "within each joint's limit",
              m["joint_speeds_within_limits"] if with_targets else None),
        Check("dropped", str(m["dropped"]), "False", (not m["dropped"]) if with_targets else None),
        Check("real-time factor",
              f"{m['real_time_factor']:.3g} x ({m['real_time_factor_cpu']:.3g} x in CPU time)", ">= 20 x",
              (m["real_time_factor"] >= 20) if with_targets else None),
        Check("stopped", m["stopped"] or "no", "", None),
    ]


def _tracking_checks(m: dict) -> list[Check]:
    limits = [("position error median", "tracking_position_error_mm_median", "mm", 2.0),
              ("position error p95", "tracking_position_error_mm_p95", "mm", 5.0),
              ("rotation error median (mod symmetry)", "tracking_rotation_error_deg_median", "deg", 1.0),
              ("rotation error p95 (mod symmetry)", "tracking_rotation_error_deg_p95", "deg", 2.0),
              ("time per frame median (one core)", "tracking_ms_per_frame_median", "ms", 20.0),
              ("recovery after a forced loss", "recovery_s", "s", 1.0)]
    return [
        *(_at_most(m, *row) for row in limits),
        Check("lost frames", str(m["lost_frames"]), "", None),
        Check("document", "update every ~0.08 s, cm-level error, rotation lost", "", None),
    ]


def _perception_checks(p: dict) -> list[Check]:
    camera = p["camera"]
    if "handeye" in p:
        he = p["handeye"]
        camera += f", {he['camera_error_mm']:.2g} mm / {he['camera_error_deg']:.2g} deg off"
    expected = f"{p['grasp_expected_error_mm']:.2g} mm / {p['grasp_expected_error_deg']:.2g} deg"
    return [_at_most(p, "grasp pose error (position)", "grasp_pose_error_mm", "mm", 3.0),
            _at_most(p, "grasp pose error (rotation, mod symmetry)", "grasp_pose_error_deg", "deg", 1.0),
            Check("expected grasp pose error", expected, "within the grasp tolerance (else refused)", None),
            Check("camera pose", camera, "", None)]


def missed_targets(results: dict) -> list[str]:
    """The accuracy and physics checks of the coopkin carry (and of the tracking run) that failed,
    as "label: value (target)"; timing figures are never judged here."""
    checks = _checks(results["carry"], True)
    if "tracking" in results:
        checks += _tracking_checks(results["tracking"])
    if "perception" in results:
        checks += _perception_checks(results["perception"])
    return [f"{c.label}: {c.value} ({c.target})" for c in checks
            if c.ok is False and c.label not in TIMING_CHECKS]


def run(model: ArmModel | None, out_dir: Path, with_camera: bool = True, view=None,
        cell: Cell | None = None, seed: int = 0) -> dict:
    """Run ``cell``'s carry (default: the document's) twice and write ``out_dir/index.html``; the
    first carry's ROS 2 log is ``out_dir/run.mcap``. With the camera both carries are planned from
    what the camera saw (:mod:`coopkin.experiments.camera_loop`: the box set down ``seed``-offset
    from the cell's position, the camera from the cell's hand-eye routine when it asks for one)
    and the first is tracked by the camera; GraspRefused before any motion when the estimate is too
    uncertain; ``seed`` also seeds the force sensors' noise and is recorded in metrics.json.
    ``model`` overrides the cell's presets; ``view`` (a
    :class:`~coopkin.view.live.LiveView`) shows both carries in the browser."""
    cell = cell or document_cell()
    if model is not None:
        cell = cell.override("arms.preset", model.name)
    presets = ", ".join(sorted({a.preset for a in cell.arms}))
    title = (f"cell {cell.name!r}: {len(cell.arms)} arms ({presets}), {cell.object.mass:g} kg box, "
             f"{cell.path.kind} path")
    plan, truth, tracked, held = cell, None, None, None
    if with_camera:
        from .camera_loop import CameraLoop, perceive
        from .tracking import one_core

        perception = perceive(cell, seed)
        plan, truth = perception.plan, perception.truth
        one_core()  # the tracker's time per frame is a one-core figure
        tracked = CameraLoop(perception, seed, t_loss=TRACKING_LOSS_S)
        held = CameraLoop(perception, seed, track=False)
        title += ", camera in the loop"
    coopkin = carry(plan, out_dir / "carry", mcap_path=out_dir / "run.mcap", view=view, title=title,
                    label="carry", truth=truth, camera=tracked, seed=seed)
    hold = carry(plan, out_dir / "carry_speedj_hold_72ms", latency=LatencyModel(0, DOCUMENT_HOLD_S),
                 view=view, title=f"{title}, 72 ms speedj hold", label="carry_speedj_hold_72ms", truth=truth,
                 camera=held, seed=seed)
    results = {"seed": seed, "carry": coopkin, "carry_speedj_hold_72ms": hold}
    from ..report.media import carry_media

    media = carry_media(out_dir / "run.mcap", out_dir / "media")
    coopkin["media"] = {"stills": [p.name for p in media["stills"]], "video_frames": media["video_frames"]}
    sections = [("the carry, rendered by MuJoCo from run.mcap (one still per phase; video at 4x real time)",
                 [], [f"media/{p.name}" for p in media["stills"]] + ["media/carry.mp4"])]
    if with_camera:
        from . import tracking

        track = coopkin["tracking"]
        (out_dir / "tracking").mkdir(parents=True, exist_ok=True)
        tracking._figures(out_dir / "tracking", tracked.tap.log, "two-arm carry")
        results["tracking"], results["perception"] = track, coopkin["perception"]
        sections.append((f"the camera in the loop: grasp planned from the camera's estimate, tracked at "
                         f"30 Hz (Kinect noise, forced loss at {TRACKING_LOSS_S:g} s)",
                         _perception_checks(coopkin["perception"]) + _tracking_checks(track),
                         [f"tracking/{f}" for f in ("tracked_path.png", "tracking_error.png",
                                                    "tracking_time.png")]))
    write_metrics(out_dir, results)
    phases = ", ".join(f"{k} {v:.2f} s" for k, v in coopkin["phases_start_s"].items())
    write_summary(
        out_dir / "index.html", f"coopkin — {len(cell.arms)} arms carry a box (simulation, cell "
        f"{cell.name!r})",
        f"{title}; {cell.controller.coordination} coordination, {cell.controller.law} with K_p = "
        f"{cell.controller.kp:g} 1/s, {cell.controller.inverse} inverse, "
        f"{1 / cell.controller.period:.0f} Hz, squeeze {coopkin['squeeze_force_n']} N per pad. "
        f"Phase start times: {phases}.",
        [("coopkin: command renewed every cycle", _checks(coopkin, True), [f"carry/{f}" for f in FIGURES]),
         (f"the document's speedj loop: each command held {1e3 * DOCUMENT_HOLD_S:.0f} ms "
          f"(document: about 3.5 cm steady error)", _checks(hold, False),
          [f"carry_speedj_hold_72ms/{f}" for f in FIGURES]), *sections])
    print(f"\ncarry: object RMS {coopkin['object_position_rms_mm']:.2f} mm, peak "
          f"{coopkin['object_position_peak_mm']:.2f} mm, "
          f"rotation {coopkin['object_rotation_peak_deg']:.3f} deg, "
          f"drift {coopkin['relative_tcp_drift_mm']:.2f} mm, dropped {coopkin['dropped']}, "
          f"{coopkin['real_time_factor']:.1f}x real time "
          f"({coopkin['real_time_factor_cpu']:.1f}x in CPU time)")
    print(f"with the 72 ms speedj hold: object peak {hold['object_position_peak_mm']:.2f} mm, arm peaks "
          f"{', '.join(f'{v:.1f}' for v in hold['arm_tracking_error_peak_mm'].values())} mm, "
          f"dropped {hold['dropped']} (document: about 3.5 cm)")
    if with_camera:
        t, p = results["tracking"], results["perception"]
        print(f"grasp planned from the camera: {p['grasp_pose_error_mm']:.2f} mm / "
              f"{p['grasp_pose_error_deg']:.2f} deg off the true box (expected "
              f"{p['grasp_expected_error_mm']:.2f} mm / {p['grasp_expected_error_deg']:.2f} deg)")
        print(f"tracking: median {t['tracking_position_error_mm_median']:.2f} mm / "
              f"{t['tracking_rotation_error_deg_median']:.2f} deg, "
              f"p95 {t['tracking_position_error_mm_p95']:.2f} mm / "
              f"{t['tracking_rotation_error_deg_p95']:.2f} deg, "
              f"{t['tracking_ms_per_frame_median']:.1f} ms per frame, recovery {t['recovery_s']:.2f} s "
              "(document: ~80 ms per update, cm-level error)")
    print(f"summary: {out_dir / 'index.html'}")
    return results
