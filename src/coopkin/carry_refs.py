"""The carry's references and their pre-motion check: each phase's object poses sampled once per
period, the pads' standoff ramps, the object held still, each arm's ready configuration, and every
arm's whole reference (approach to release) followed in IK before any motion."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import UnreachableError
from .grasp import GraspParams
from .kinematics.inverse import ik_ur_all
from .team import Team
from .trajectory import Trajectory, minjerk, sample
from .workspace import pose_path


def _minjerk(a: float, b: float, duration: float, t: float) -> tuple[float, float]:
    s, ds = minjerk(duration, t)
    return a + (b - a) * s, (b - a) * ds


def ramp(start: Sequence[float], end: float, duration: float, dt: float, ahead: int) -> tuple[np.ndarray,
                                                                                           np.ndarray]:
    """Each pad's standoff (n, M) [m] and its rate from ``start`` to ``end`` over ``duration`` [s],
    one row per period of ``dt`` [s], ``ahead`` periods ahead."""
    rows = [[_minjerk(float(a), end, duration, (k + ahead) * dt) for a in start]
            for k in range(int(np.ceil(duration / dt)))]
    out = np.array(rows, dtype=float).reshape(len(rows), len(start), 2)
    return np.ascontiguousarray(out[..., 0]), np.ascontiguousarray(out[..., 1])


def still(T: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` periods of the object held still at ``T``: references ahead, twists, current poses."""
    poses = np.ascontiguousarray(np.broadcast_to(np.asarray(T, dtype=float), (n, 4, 4)))
    return poses, np.zeros((n, 6)), poses


class PhaseSamples:
    """Each phase's poses (N, 4, 4) and twists (N, 6) at every period of ``period`` [s], sampled
    once (the plan's check and the run share them)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self._cache: dict[int, tuple] = {}

    def __call__(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        key = id(traj)
        if key not in self._cache or self._cache[key][0] is not traj:
            s = sample(traj, self.period)
            self._cache[key] = (traj, s.poses(), np.concatenate([s.v, s.w], axis=1))
        return self._cache[key][1:]


def ready_configurations(team: Team, params: GraspParams, T_world_object: np.ndarray,
                         seeds: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each arm's configuration at its ready pose (IK nearest its seed), or UnreachableError."""
    out = []
    for i, m in enumerate(team.members):
        T = m.T_base_world @ T_world_object @ team.stick(i, params.ready_standoff)
        sols = ik_ur_all(m.robot.model, T, seeds[i])
        if sols.shape[0] == 0:
            raise UnreachableError(f"{m.name}: the ready pose for the box at "
                                   f"{np.round(T_world_object[:3, 3], 3)} m is out of reach "
                                   f"(tool at {np.round(T[:3, 3], 3)} m in its base frame)")
        out.append(sols[0])
    return out


def check_plan(team: Team, params: GraspParams, samples: PhaseSamples, T_world_object0: np.ndarray,
               obj_phases: Sequence[tuple[str, Trajectory]], q0: Sequence[np.ndarray],
               w_min: float = 0.01) -> dict[str, np.ndarray]:
    """Follow every arm's whole reference (approach to release) in IK before any motion; returns
    each arm's joint path. Raises WorkspaceError naming the arm, time and position of the first bad
    sample."""
    p, dt = params, team.period
    deepest = p.search_depth + p.max_depth
    standoffs = np.concatenate([
        np.linspace(p.ready_standoff, p.contact_standoff, int((p.approach_time + p.pregrasp_time) / dt)),
        np.linspace(p.contact_standoff, -deepest, int(p.squeeze_timeout / dt))])
    held = [samples(traj)[0] for _, traj in obj_phases]
    if obj_phases:  # the place phase may lower on to find the support
        end = held[-1][-1]
        dz = np.linspace(0.0, p.place_search, max(2, int(p.place_search / (p.search_speed * dt))))
        search = np.broadcast_to(end, (dz.shape[0], 4, 4)).copy()
        search[:, 2, 3] -= dz
        held.append(search)
    objects = np.concatenate([np.broadcast_to(T_world_object0, (standoffs.shape[0], 4, 4)), *held])
    standoffs = np.concatenate([standoffs, np.full(len(objects) - standoffs.shape[0], -deepest)])
    rel = np.linspace(-deepest, p.release_standoff, int(p.release_time / dt))
    objects = np.concatenate([objects, np.broadcast_to(objects[-1], (rel.shape[0], 4, 4))])
    standoffs = np.concatenate([standoffs, rel])
    t = np.arange(len(objects)) * dt
    paths = {}
    for i, m in enumerate(team.members):
        poses = m.T_base_world @ objects @ team.sticks_of(i, standoffs)
        paths[m.name] = pose_path(m.robot.model, t, poses, q0[i], w_min=w_min, label=m.name)
    return paths
