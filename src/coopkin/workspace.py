"""Checks made before any motion: every sample of a trajectory must be reachable on the arm's current
IK branch, away from singularities, inside the joint position limits and within the speed limits."""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

from .errors import ConfigError, WorkspaceError
from .kinematics._path_kernel import NO_SOLUTION, OK, SINGULAR, TOO_FAST, follow_path
from .kinematics.model import ArmModel
from .trajectory import SampledTrajectory


def joint_path(model: ArmModel, traj: SampledTrajectory, q0: np.ndarray, *, w_min: float = 0.01,
               speed_margin: float = 1.0, label: str = "") -> np.ndarray:
    """The joint path (N, 6) that follows ``traj`` continuously from ``q0``; see :func:`pose_path`."""
    return pose_path(model, traj.t, traj.poses(), q0, w_min=w_min, speed_margin=speed_margin, label=label)


#: Walks made in this process, by a digest of every input of the (pure) walk: a Monte Carlo worker
#: checks the same nominal plan before each of its trials. The newest few are kept.
_WALKS: OrderedDict[bytes, tuple] = OrderedDict()
WALKS_KEPT = 8


def _walk(*inputs) -> tuple[tuple[int, int, int, float], np.ndarray]:
    """:func:`follow_path` on ``inputs`` (its arguments but ``out``): (status, k, j, value) and the
    joint path, from the cache when every input is equal to the byte."""
    h = hashlib.blake2b(digest_size=20)
    for x in inputs:
        x = np.ascontiguousarray(x)
        h.update(f"{x.dtype}{x.shape}".encode())
        h.update(x.tobytes())
    key = h.digest()
    if key not in _WALKS:
        out = np.empty((inputs[1].shape[0], inputs[7].shape[0]))
        _WALKS[key] = (follow_path(*inputs, out), out)
        while len(_WALKS) > WALKS_KEPT:
            _WALKS.popitem(last=False)
    _WALKS.move_to_end(key)
    result, out = _WALKS[key]
    return result, out.copy()


def _check_poses(T: np.ndarray) -> np.ndarray:
    T = np.ascontiguousarray(T, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or not np.isfinite(T).all():
        raise ConfigError(f"tool poses must be finite (N, 4, 4) transforms, got shape {T.shape}")
    R = T[:, :3, :3]
    if T.shape[0] and np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max() > 1e-6:
        raise ConfigError("a tool pose's rotation part is not orthonormal")
    return T


def pose_path(model: ArmModel, t: np.ndarray, T_base_tcp: np.ndarray, q0: np.ndarray, *,
              w_min: float = 0.01, speed_margin: float = 1.0, label: str = "") -> np.ndarray:
    """The joint path (N, 6) that follows the tool poses ``T_base_tcp`` (N, 4, 4) at times ``t``
    continuously from ``q0``, or WorkspaceError.

    Each sample takes the closed-form solution nearest the previous one; the path is refused at the
    first sample where no solution exists, where the nearest solution needs a joint speed above
    ``speed_margin`` times the limit (a branch change: the path crosses a singularity), where the
    manipulability drops below ``w_min``, or where a joint leaves its position limits. The walk is
    one compiled pass (made once for equal inputs, :data:`WALKS_KEPT` kept); the message is only
    formatted for the sample that fails.
    """
    if not model.ur_geometry:
        raise ConfigError(f"closed-form IK needs the UR DH structure; {model.name!r} does not have it")
    T_base_tcp = _check_poses(T_base_tcp)
    t = np.ascontiguousarray(t, dtype=float)
    if t.shape != (T_base_tcp.shape[0],):
        raise ConfigError(f"need one time per pose, got {t.shape} times for {T_base_tcp.shape[0]} poses")
    q0 = model.check_q(q0, "q0")
    lim = model.limits
    (status, k, j, value), out = _walk(T_base_tcp @ model.T_tool_flange, t, model.d, model.a, model.alpha,
                                       model.theta_offset, model.T_flange_tool, q0, lim.q_min, lim.q_max,
                                       speed_margin * lim.qd_max, float(w_min), 1e-9)
    if status == OK:
        return out
    who = f"{label}: " if label else ""
    pk = T_base_tcp[k, :3, 3]
    where = f"t = {t[k]:.3f} s, position {np.array2string(pk, precision=4)} m"
    if status == NO_SOLUTION:
        raise WorkspaceError(f"{who}trajectory leaves the workspace at {where} in the base frame "
                             f"({np.linalg.norm(pk):.3f} m from the base, reach {model.reach} m)")
    if status == TOO_FAST:
        raise WorkspaceError(f"{who}trajectory needs joint {j + 1} at {value:.2f} rad/s "
                             f"(limit {lim.qd_max[j]:.2f}) at {where}: it passes a singularity or a "
                             "branch change")
    if status == SINGULAR:
        raise WorkspaceError(f"{who}trajectory comes too close to a singularity at {where}: "
                             f"manipulability {value:.4f} < {w_min}")
    raise WorkspaceError(f"{who}trajectory violates a joint limit at t = {t[k]:.3f} s: joint {j + 1}: "
                         f"{value:.4f} rad outside [{lim.q_min[j]:.4f}, {lim.q_max[j]:.4f}]")
