"""The object's phases for a cell: a gentle lift-off that moves the weight onto the pads, the
carry (the document's lift and §7 line-and-arc, or the cell's SE(3) waypoints) and the place phase
(straight down onto the support below the end point, slowly over its last centimetre), with
jerk-limited corner blends unless the cell turns them off."""

from __future__ import annotations

import numpy as np

from ..blend import blend_phases, limits_for_path
from ..errors import ConfigError
from ..spatial import make_transform, rot_z
from ..trajectory import Chain, Hold, Lift, LiftLineArc, MinJerk, Trajectory
from ..waypoints import WaypointPath
from .model import Cell

#: The place phase stops this far [m] above the support, so the arms never press the box into it.
PLACE_CLEARANCE = 0.001
#: Height [m] and time [s] of the gentle lift-off before the path starts.
LIFTOFF = 0.005
LIFTOFF_TIME = 0.5
#: Largest speed of the place phase [m/s]: the object is set down gently whatever the path's speed.
PLACE_SPEED = 0.05
#: The place phase's last ``TOUCHDOWN_HEIGHT`` [m] above its end are lowered at ``TOUCHDOWN_SPEED``
#: [m/s]: the support may be met that much early (base, encoder and size errors, the object's slip in
#: the pads), and meeting it at the place speed unloads a pad (Monte Carlo seed 1, trial 284).
TOUCHDOWN_HEIGHT = 0.01
TOUCHDOWN_SPEED = 0.01


def box_start(cell: Cell) -> np.ndarray:
    """Object centre at rest [m]: on the table or on its support."""
    o = cell.object
    return np.array([*o.xy, o.support_height + o.size[2] / 2])


def object_start(cell: Cell) -> np.ndarray:
    """T_world_object at rest: :func:`box_start`, turned by the object's yaw."""
    return make_transform(rot_z(cell.object.yaw), box_start(cell))


def _waypoints(cell: Cell, p1: np.ndarray, R: np.ndarray) -> Trajectory:
    path = cell.path
    wps = path.waypoints
    poses = np.tile(np.eye(4), (len(wps) + 1, 1, 1))
    poses[0, :3, :3], poses[0, :3, 3] = R, p1
    for k, w in enumerate(wps, start=1):
        poses[k, :3, :3], poses[k, :3, 3] = w.R, w.p
    timed = [w.time is not None for w in wps]
    if any(timed) and not all(timed):
        raise cell.error(f"path.waypoints[{timed.index(False)}].time", "give a time for every waypoint, "
                         "or for none (then path.speed and path.angular_speed_deg set the pace)")
    times = np.concatenate([[0.0], np.cumsum([w.time for w in wps])]) if all(timed) else None
    try:
        return WaypointPath(poses, times, v_max=path.speed, w_max=path.angular_speed, hold=0.5)
    except ConfigError as exc:
        raise cell.error("path.waypoints", str(exc)) from None


def object_phases(cell: Cell) -> list[tuple[str, Trajectory]]:
    """Lift-off, carry and place of the cell's object, in world coordinates."""
    p0 = box_start(cell)
    R = rot_z(cell.object.yaw)
    lift_off = MinJerk(p0, p0 + [0, 0, LIFTOFF], R, LIFTOFF_TIME)
    p1 = p0 + [0, 0, LIFTOFF]
    path = cell.path
    if path.kind == "waypoints":
        carry = _waypoints(cell, p1, R)
    elif path.radius > 0:
        base = cell.arms[0].T_world_base[:3, 3]
        u = np.array([base[0], base[1], 0.0]) - p0
        carry = LiftLineArc(p1, R, u, z_d=path.lift - LIFTOFF, r=path.radius, v=path.speed, hold=0.5)
    else:
        carry = Chain((Lift(p1, R, path.lift - LIFTOFF, path.speed), Hold(p0 + [0, 0, path.lift], R, 0.5)))
    end = carry.at(carry.duration)
    if end.R[2, 2] < 1 - 1e-6:
        raise cell.error(f"path.waypoints[{len(path.waypoints) - 1}].rpy_deg", "the object must end upright "
                         "(roll = pitch = 0) to be placed on its support")
    o = cell.object
    on_support = o.support_height > 0 and np.all(np.abs(end.p[:2] - p0[:2]) < 0.45 * np.asarray(o.size[:2]))
    support = o.size[2] / 2 + (o.support_height if on_support else 0.0) + PLACE_CLEARANCE
    slow = min(TOUCHDOWN_HEIGHT, end.p[2] - support)
    p_slow = np.array([*end.p[:2], support + slow])
    down = ([Lift(end.p, end.R, p_slow[2] - end.p[2], min(path.speed, PLACE_SPEED))]
            if end.p[2] - support > slow else [])
    place: Trajectory = Chain((*down, Lift(p_slow, end.R, -slow, min(path.speed, TOUCHDOWN_SPEED)),
                               Hold(np.array([*end.p[:2], support]), end.R, 0.3)))
    phases = [("lift-off", lift_off), ("carry", carry), ("place", place)]
    return blend_phases(phases, limits_for_path(path.speed, path.angular_speed)) if path.blend else phases
