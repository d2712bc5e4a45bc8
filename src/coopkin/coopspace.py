"""Cooperative task space (Chiacchio, Chiaverini & Siciliano 1996; Caccavale et al. 2000) for M >= 2
arms holding one rigid object.

Each arm i, through its virtual stick S_i, implies an object pose T_o_i = T_world_tcp_i S_i^-1 and an
object twist y_i = G_i^-1 (V_i - c_i), where V_i = J_i q_dot_i is its TCP twist (world axes),
G_i^-1 = [[I, [r_i]x], [0, I]] undoes the rigid-body map (r_i from the implied object origin to the
TCP) and c_i is the twist of a changing stick (the squeeze moving the pad along its face normal).

- absolute variables: the object pose estimated from every arm (mean of the T_o_i, optionally fused
  with a camera estimate) and its twist x_a_dot = (1/M) sum_i y_i, Jacobian J_a = (1/M) [A_1 .. A_M];
- relative variables: for i = 2..M the pose of T_o_i seen from T_o_1 (identity for a rigid grasp) and
  its twist x_r_i_dot = y_i - y_1, Jacobian J_r = rows [-A_1 .. A_i ..], with A_i = G_i^-1 J_i.

The relative task (the grasp) has priority; the absolute task (the object) acts in its null space:
q_dot = J_r# x_r_dot + (J_a N_r)# (x_a_dot - J_a J_r# x_r_dot), N_r = I - J_r+ J_r the exact
projector on the null space of J_r. Each inverse is damped (eq. 5.12) on its own task's
manipulability: the absolute one on the worst arm's w_i = |det J_i| (an arm near a singularity
cannot move the object along its degenerate direction), the relative one on the relative Jacobian's
own w_r = det(J_r J_r^T)^(1/(2(M-1))), which stays large while the other arms are well conditioned
(the grasp is kept by moving the others). The joint limits scale the whole team's command by one
factor, so the relative motion keeps its direction too.

With two 6-joint arms, equal gains and no damping or limit acting, the stacked task is square and
the solution equals the virtual sticks' (each arm on its own target): the schemes differ only where
the priority acts, when a joint limit scales the team or an arm is damped near a singularity.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _coop_kernel as _kernel
from .errors import ConfigError, SafetyStop
from .kinematics.model import ArmModel


class TaskVariables(NamedTuple):
    """Implied object poses (M, 4, 4), their mean T_world_object (4, 4) and the relative pose errors
    (M-1, 6) [m, rad] of arms 2..M with respect to arm 1."""

    T_world_objects: np.ndarray
    T_world_object: np.ndarray
    e_relative: np.ndarray


def implied_objects(T_world_tcps: np.ndarray, sticks: np.ndarray) -> np.ndarray:
    """T_o_i = T_world_tcp_i (T_object_tcp_i)^-1 for every arm (M, 4, 4) (eq. 4.7 per arm)."""
    T = np.ascontiguousarray(T_world_tcps, dtype=float)
    out = np.empty_like(T)
    _kernel.implied_objects(T, np.ascontiguousarray(sticks, dtype=float), out)
    return out


def mean_pose(T: np.ndarray) -> np.ndarray:
    """Mean of poses (M, 4, 4): average position, chordal mean rotation."""
    out = np.empty((4, 4))
    _kernel.mean_pose(np.ascontiguousarray(T, dtype=float), out)
    return out


def task_variables(T_world_tcps: np.ndarray, sticks: np.ndarray) -> TaskVariables:
    """Absolute (object) and relative (grasp) variables measured from the TCP poses."""
    T = np.ascontiguousarray(T_world_tcps, dtype=float)
    T_o, T_mean, e = np.empty_like(T), np.empty((4, 4)), np.empty((T.shape[0] - 1, 6))
    _kernel.task_variables(T, np.ascontiguousarray(sticks, dtype=float), T_o, T_mean, e)
    return TaskVariables(T_o, T_mean, e)


def object_twist_maps(T_world_tcps: np.ndarray, T_world_objects: np.ndarray) -> np.ndarray:
    """G_i^-1 (M, 6, 6): TCP twist -> twist of the object frame it implies (v_o = v - omega x r)."""
    T = np.ascontiguousarray(T_world_tcps, dtype=float)
    G = np.empty((T.shape[0], 6, 6))
    _kernel.object_twist_maps(T, np.ascontiguousarray(T_world_objects, dtype=float), G)
    return G


def task_jacobians(J_world: np.ndarray, G_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J_a (6, 6M), J_r (6(M-1), 6M)) from the arms' world Jacobians (M, 6, 6) and G_i^-1."""
    J = np.ascontiguousarray(J_world, dtype=float)
    M, n = J.shape[0], J.shape[2]
    J_a, J_r = np.empty((6, n * M)), np.empty((6 * (M - 1), n * M))
    _kernel.task_jacobians(J, np.ascontiguousarray(G_inv, dtype=float), J_a, J_r)
    return J_a, J_r


#: Smallest damping [same units as J] of the task inverses: it keeps the null-space task's inverse
#: defined when the projected Jacobian loses rank and is negligible otherwise.
LAMBDA_FLOOR = 1e-5


def relative_manipulability(J_r: np.ndarray) -> float:
    """w_r = det(J_r J_r^T)^(1/(2(M-1))) of the relative task Jacobian (6(M-1), 6M): for two arms
    sqrt(det(A_1 A_1^T + A_2 A_2^T)) >= max_i w_i, so it vanishes only when every arm loses the same
    direction; the root keeps the units of one arm's w for any M."""
    return float(_kernel.relative_manipulability(np.ascontiguousarray(J_r, dtype=float)))


def prioritized_solve(J_r: np.ndarray, xd_r: np.ndarray, J_a: np.ndarray, xd_a: np.ndarray,
                      lam_r: float, lam_a: float | None = None) -> np.ndarray:
    """Two-level task priority (relative first, absolute in its null space) with damped inverses,
    ``lam_r`` on the relative task and ``lam_a`` (default ``lam_r``) on the absolute one (one
    compiled kernel, :func:`coopkin._coop_kernel.prioritized_solve`)."""
    lam_a = lam_r if lam_a is None else lam_a
    try:
        qd = _kernel.prioritized_solve(np.ascontiguousarray(J_r), np.ascontiguousarray(xd_r, dtype=float),
                                       np.ascontiguousarray(J_a), np.ascontiguousarray(xd_a, dtype=float),
                                       max(lam_r, LAMBDA_FLOOR) ** 2, max(lam_a, LAMBDA_FLOOR) ** 2)
    except np.linalg.LinAlgError:
        raise SafetyStop("cooperative task Jacobian is singular: raise lambda0 or w0") from None
    return qd


@dataclass(frozen=True)
class CooperativeGains:
    """K_a (absolute, P + feedforward) and K_r (relative, P) [1/s]; the damping of eq. 5.12 applied
    to each arm's own manipulability (lambda0, w0)."""

    kp_absolute: float = 5.0
    kp_relative: float = 5.0
    lambda0: float = 0.01
    w0: float = 0.02

    def __post_init__(self) -> None:
        for name in ("kp_absolute", "kp_relative", "w0"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"cooperative gain {name} must be positive, got {v}")
        if not (np.isfinite(self.lambda0) and self.lambda0 >= 0):
            raise ConfigError(f"lambda0 must be finite and >= 0, got {self.lambda0}")


    def damping(self, w: float) -> float:
        """lambda(w) of eq. 5.12 with this lambda0 and w0."""
        return float(_kernel.damping(self.lambda0, self.w0, float(w)))


class CooperativeStep(NamedTuple):
    """One team step: joint speeds (M, 6) [rad/s] before the joint limits, the absolute error (6,)
    and the relative errors (M-1, 6) [m, rad], the object pose the loop closed on, the damping of
    the absolute and of the relative task."""

    qd: np.ndarray
    e_absolute: np.ndarray
    e_relative: np.ndarray
    T_world_object: np.ndarray
    lam: float
    lam_relative: float


class CooperativeController:
    """The cooperative task-space controller of M arms (one state object: Jacobian buffers)."""

    def __init__(self, models: Sequence[ArmModel], T_world_bases: Sequence[np.ndarray],
                 gains: CooperativeGains | None = None) -> None:
        if len(models) < 2:
            raise ConfigError(f"a cooperative task space needs M >= 2 arms, got {len(models)}")
        if len(models) != len(T_world_bases):
            raise ConfigError("one base pose per arm is needed")
        self.models = list(models)
        self.gains = gains or CooperativeGains()
        self.M = len(models)
        self.T_world_bases = np.array([np.asarray(T, float) for T in T_world_bases])
        self._frames = np.empty((self.M, 8, 4, 4))
        self._J_base = np.empty((self.M, 6, 6))
        self._J_world = np.empty((self.M, 6, 6))
        self._w = np.empty(self.M)
        if any(m.dof != 6 for m in models):
            raise ConfigError("the cooperative task space needs 6-joint arms")
        self._dh = tuple(np.array([getattr(m, k) for m in models], dtype=float)
                         for k in ("d", "a", "alpha", "theta_offset", "T_flange_tool"))
        self._R_bases = np.ascontiguousarray(self.T_world_bases[:, :3, :3])
        M = self.M
        self._buf = {"T_o": np.empty((M, 4, 4)), "T_mean": np.empty((4, 4)), "e_r": np.empty((M - 1, 6)),
                     "G": np.empty((M, 6, 6)), "J_a": np.empty((6, 6 * M)),
                     "J_r": np.empty((6 * (M - 1), 6 * M))}


    def step(self, qs: Sequence[np.ndarray], T_world_tcps: np.ndarray, sticks: np.ndarray,
             stick_rates: np.ndarray, T_world_object_d: np.ndarray, twist_object_d: np.ndarray,
             estimate: Callable[[np.ndarray], np.ndarray] | None = None) -> CooperativeStep:
        """Joint speeds of every arm (before joint limits) from the measured TCP poses (M, 4, 4),
        the current sticks (M, 4, 4) and their rates (M, 3) [m/s, object frame], and the object
        reference (pose, twist in world axes). ``estimate`` maps the arms' own estimate of the object
        pose to the one the absolute error uses (e.g. fused with a camera); the grasp (relative
        task) always stays on the arms' measurements. Two compiled calls
        (:func:`coopkin._coop_kernel.measure`, :func:`coopkin._coop_kernel.command`)."""
        b = self._buf
        _kernel.measure(*self._dh, np.ascontiguousarray(qs, dtype=float), self._R_bases,
                        np.ascontiguousarray(T_world_tcps, dtype=float),
                        np.ascontiguousarray(sticks, dtype=float),
                        self._frames, self._J_base, self._J_world, self._w, b["T_o"], b["T_mean"], b["e_r"],
                        b["G"], b["J_a"], b["J_r"])
        lam = self.gains.damping(float(self._w.min()))
        lam_r = self.gains.damping(relative_manipulability(b["J_r"])) if lam > 0.0 else 0.0
        T_mean = b["T_mean"].copy()
        T_obj = T_mean if estimate is None else np.ascontiguousarray(estimate(T_mean), dtype=float)
        g = self.gains
        e_a, qd = np.empty(6), np.empty((self.M, 6))
        try:
            finite = _kernel.command(b["G"], b["J_a"], b["J_r"], b["e_r"], T_mean[:3, :3], T_obj,
                                     np.ascontiguousarray(T_world_object_d, dtype=float),
                                     np.ascontiguousarray(twist_object_d, dtype=float),
                                     np.ascontiguousarray(stick_rates, dtype=float), g.kp_absolute,
                                     g.kp_relative, max(lam_r, LAMBDA_FLOOR) ** 2,
                                     max(lam, LAMBDA_FLOOR) ** 2, e_a, qd)
        except np.linalg.LinAlgError:
            raise SafetyStop("cooperative task Jacobian is singular: raise lambda0 or w0") from None
        if not finite:
            raise SafetyStop("cooperative joint velocity command is not finite")
        return CooperativeStep(qd, e_a, b["e_r"].copy(), T_obj, lam, lam_r)
