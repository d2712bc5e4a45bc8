"""Virtual sticks against the cooperative task space on the same carries: the document's path with
its corners and with jerk-limited blends, the document's 72 ms speedj hold, a 3-cycle transport delay
on both arms, and 3 cycles more on one, one arm at its joint speed limits, one arm near a
singularity (with the document's damping and with strong damping). Every case is one dual-arm carry
(pad force sensor, PI squeeze); the table and a figure compare what the coordination scheme and the
blends change."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..carry_refs import check_plan
from ..cell import Cell
from ..cell.world import arm_models, grasp_params, pad_offsets, plan
from ..control import ArmController
from ..errors import ConfigError
from ..kinematics.model import ArmModel
from ..report.figures import plot_bars
from ..robots.latency import LatencyModel
from ..sim.scene import PadSpec
from ..team import Member, Team
from . import dual_arm
from .common import print_table, write_metrics
from .dual_arm_ur import Placeholder

_log = logging.getLogger(__name__)


class Case(NamedTuple):
    """One comparison case: per-arm latency models, whether the corners are blended and whether the
    team compensates the (stated) transport delays; optionally the path's speed [m/s], arm2's joint
    speed limits set this fraction above what its planned path needs, a shift of arm2's base towards
    the box [m] and the damped inverse's lambda0 and w0 (eq. 5.12)."""

    title: str
    latency: tuple[LatencyModel, LatencyModel]
    blend: bool
    compensate: bool = False
    speed: float | None = None
    arm2_speed_margin: float | None = None
    arm2_closer_m: float = 0.0
    lambda0: float | None = None
    w0: float | None = None


CASES = {
    "corners": Case("document path, sharp corners", (LatencyModel(), LatencyModel()), False),
    "blends": Case("document path, blended corners", (LatencyModel(), LatencyModel()), True),
    "hold72": Case("72 ms speedj hold, blended", (LatencyModel(0, 0.072), LatencyModel(0, 0.072)), True),
    "hold72_corners": Case("72 ms speedj hold, sharp corners",
                           (LatencyModel(0, 0.072), LatencyModel(0, 0.072)), False),
    "delay3": Case("3-cycle delay on both arms, blended", (LatencyModel(3), LatencyModel(3)), True),
    "delay3_6": Case("3 cycles on arm1, 6 on arm2, blended", (LatencyModel(3), LatencyModel(6)), True),
    "delay3_6_comp": Case("3 cycles on arm1, 6 on arm2, blended, delays compensated",
                          (LatencyModel(3), LatencyModel(6)), True, True),
    # arm2's limits 1 % above its planned path's peak joint speed: its corrections reach the limit
    # while arm1 has room (the planner refuses a path above the limits).
    "saturate": Case("0.25 m/s, arm2's joint speed limits 1 % above its path's need, blended",
                     (LatencyModel(), LatencyModel()), True, speed=0.25, arm2_speed_margin=0.01),
    # 0.05 m closer, arm2's manipulability falls to 0.012 at the place phase (0.01 is refused).
    "singular": Case("arm2 0.05 m closer (w down to 0.012 < w0), document damping, blended",
                     (LatencyModel(), LatencyModel()), True, arm2_closer_m=0.05),
    "singular_damped": Case("same, strong damping (lambda0 = w0 = 0.1: both arms damped all along)",
                            (LatencyModel(), LatencyModel()), True, arm2_closer_m=0.05, lambda0=0.1, w0=0.1),
}
COORDINATIONS = ("sticks", "cooperative")
COLUMNS = ["object_position_rms_mm", "object_position_peak_mm", "corner_spike_mm", "relative_tcp_drift_mm",
           "squeeze_within_0_5n_fraction", "contact_kept", "dropped"]


def case_cell(case: Case, model: ArmModel | None, coordination: str, cell: Cell | None = None) -> Cell:
    """The document's cell on its full path, or ``cell`` on its own path (``model``: every arm's
    preset), as ``case`` changes it, with ``coordination``, the pad sensor and the case's corners."""
    if cell is None:
        c = dual_arm.run_cell(dual_arm.RUNS["path"], model)
    else:
        c = cell if model is None else cell.override("arms.preset", model.name)
    for key, value in (("controller.coordination", coordination), ("controller.force_sensor", "pad"),
                       ("path.blend", case.blend)):
        c = c.override(key, value)
    if case.speed is not None:
        c = c.override("path.speed", case.speed)
    for key in ("lambda0", "w0"):
        if getattr(case, key) is not None:
            c = c.override(f"controller.{key}", getattr(case, key))
    if case.arm2_closer_m:
        a = c.arms[1]
        T = a.T_world_base.copy()
        toward = np.asarray(c.object.xy, float) - T[:2, 3]
        T[:2, 3] += case.arm2_closer_m * toward / np.linalg.norm(toward)
        c = replace(c, arms=(*c.arms[:1], replace(a, T_world_base=T), *c.arms[2:]))
    if case.arm2_speed_margin is not None:
        scale = min(1.0, (1.0 + case.arm2_speed_margin) * planned_speed_ratios(c)[1])
        c = replace(c, arms=(*c.arms[:1], replace(c.arms[1], joint_speed_scale=scale), *c.arms[2:]))
    return c


def planned_speed_ratios(cell: Cell) -> list[float]:
    """Each arm's largest joint speed along its planned path (approach to release, the pre-motion
    check's IK path) as a fraction of its limits."""
    pad = PadSpec()
    models = arm_models(cell, pad)
    team = Team([Member(a.name, Placeholder(m, cell.controller.period), ArmController(m),
                        a.T_world_base, f, o)
                 for a, m, f, o in zip(cell.arms, models, cell.grasp.faces, pad_offsets(cell), strict=True)],
                cell.object.size)
    runner, phases, T0, q0 = plan(cell, team, grasp_params(cell))
    paths = check_plan(team, runner.params, runner.samples, T0, phases, q0)
    dt = cell.controller.period
    return [float((np.abs(np.diff(paths[a.name], axis=0)) / dt / m.limits.qd_max).max())
            for a, m in zip(cell.arms, models, strict=True)]


def run(model: ArmModel | None, out_dir: Path, *, cases: tuple[str, ...] = tuple(CASES),
        coordinations: tuple[str, ...] = COORDINATIONS, cell: Cell | None = None) -> dict:
    """Every case with every coordination on the document's cell (or ``cell``), each carry in
    ``out_dir/<case>/<coordination>``; writes ``out_dir/metrics.json`` (per case: both schemes'
    metrics side by side) and a figure."""
    bad = [c for c in cases if c not in CASES]
    if bad:
        raise ConfigError(f"unknown comparison case(s) {bad}; choose from {sorted(CASES)}")
    bad = [c for c in coordinations if c not in COORDINATIONS]
    if bad:
        raise ConfigError(f"unknown coordination(s) {bad}; choose from {list(COORDINATIONS)}")
    results: dict[str, dict] = {}
    for name in cases:
        case = CASES[name]
        results[name] = {"title": case.title}
        for coord in coordinations:
            c = case_cell(case, model, coord, cell)
            m = dual_arm.carry(c, out_dir / name / coord, latency=list(case.latency), title=case.title,
                               label=name, compensate_delay=case.compensate)
            m["joint_speed_scale"] = {a.name: a.joint_speed_scale for a in c.arms}
            lost = m.get("contact_lost") or m["stopped"].startswith("contact lost")
            m["contact_kept"] = not lost and min(m.get("min_normal_force_n", {"": 0.0}).values()) > 0.0
            results[name][coord] = {k: m.get(k) for k in ["stopped", "phases_start_s", *COLUMNS,
                                                            "pad_distance_drift_mm", "min_normal_force_n",
                                                            "joint_speed_ratio_peak", "joint_speed_scale",
                                                            "blend", "latency", "cell"]}
            _log.info("%s / %s: peak %.2f mm, stopped %r", name, coord,
                      m.get("object_position_peak_mm") or float("nan"), m["stopped"])
    rows = {f"{n}/{c[:5]}": results[n][c] for n in cases for c in coordinations}
    where = "document path" if cell is None else f"cell {cell.name}"
    print_table(f"virtual sticks vs cooperative task space ({where}, pad sensor, PI squeeze)", rows,
                COLUMNS)
    reduction = {}
    if "corners" in results and "blends" in results:
        for coord in coordinations:
            a, b = results["corners"][coord]["corner_spike_mm"], results["blends"][coord]["corner_spike_mm"]
            if a is not None and b:
                reduction[coord] = a / b
    out_dir.mkdir(parents=True, exist_ok=True)
    series = {c: [results[n][c].get("object_position_peak_mm") or np.nan for n in cases]
              for c in coordinations}
    plot_bars(out_dir / "peak_error.png", list(cases), series, "object position peak [mm]",
              "Object peak error: virtual sticks vs cooperative task space")
    write_metrics(out_dir, {"experiment": "coordination", "cases": results,
                            "corner_spike_reduction": reduction}, cell=cell)
    return results


def _scheme(m: dict) -> str:
    if m.get("object_position_rms_mm") is None:
        return f"stopped: {m['stopped']}"
    spike, speed = m.get("corner_spike_mm"), m.get("joint_speed_ratio_peak")
    text = (f"{m['object_position_rms_mm']:.2f} / {m['object_position_peak_mm']:.2f} mm, "
            f"{m['relative_tcp_drift_mm']:.2f} mm")
    text = text if spike is None else f"{text}, corner spike {spike:.2f} mm"
    return text if not speed else f"{text}, joint speed ≤ {100 * max(speed.values()):.0f} % of limit"


def _change(sticks: dict, coop: dict) -> str:
    """What the cooperative task space changes against the sticks (peak and pad drift)."""
    parts = []
    for key, label in (("object_position_peak_mm", "peak"), ("relative_tcp_drift_mm", "drift")):
        a, b = sticks.get(key), coop.get(key)
        if a is None or b is None:
            return "—"
        if abs(b - a) < 0.01:
            parts.append(f"{label} same")
        else:
            parts.append(f"{label} {'better' if b < a else 'WORSE'} ({100 * (b - a) / a:+.0f} %)")
    return ", ".join(parts)


def table(results: dict) -> list[str]:
    """The README's comparison table (Markdown rows) from :func:`run`'s results (or the
    ``cases`` of its metrics.json): per case both schemes' object RMS / peak, pad drift (the
    relative TCP drift), corner spike and peak joint speed, what the cooperative task space changes,
    and the contact."""
    lines = ["| carry | virtual sticks: object RMS / peak, pad drift, corner spike, peak joint speed | "
             "cooperative task space: "
             "same | cooperative vs sticks | contact (sticks / cooperative) |", "|---|---|---|---|---|"]
    for r in results.values():
        s, c = r.get("sticks"), r.get("cooperative")
        if s is None or c is None:
            continue
        kept = "/".join("kept" if m["contact_kept"] else "LOST" for m in (s, c))
        lines.append(f"| {r['title']} | {_scheme(s)} | {_scheme(c)} | {_change(s, c)} | {kept} |")
    return lines
