"""Internal (squeeze) force regulation in the null space of the object motion.

With pads pushing along their face normals n_i at contact points r_i (object frame), the normal
forces f (M,) act on the object through the grasp map W = [n_i; r_i x n_i] (6, M). Forces in the null
space of W are internal: they squeeze without moving the object. The loop regulates only the internal
part P f (P the projector on null(W)) to the target pattern, and moves the pads by a depth pattern
in the same null space (sum n_i d_i = 0: the object's estimated pose does not move), with a PI law so
the steady-state error vanishes: d = k_p P (f_t - f) + k_i int P (f_t - f) dt, clamped to a band of
+-bound about a centre (no integration towards a clamp it is held at).

While the object rests on its support the rest of the error, (I - P)(f_t - f), can be regulated too,
at a fraction ``balance`` of the gains (:meth:`SqueezeController.update`): the pads then find faces
that are not where the model says (calibration errors) and slide the object on its support until
their forces match — slowly, so that the support's stick-slip friction and the command delays leave
no limit cycle. In the air only the internal part is regulated, the rest being the object's own
dynamics."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._period_kernel import squeeze_update
from .errors import ConfigError


def grasp_map(normals_object: npt.ArrayLike, points_object: npt.ArrayLike) -> np.ndarray:
    """W (6, M): column i = (n_i, r_i x n_i), n_i the direction pad i pushes the object."""
    n = np.asarray(normals_object, dtype=float)
    r = np.asarray(points_object, dtype=float)
    return np.concatenate([n.T, np.cross(r, n).T], axis=0)


def internal_projector(W: np.ndarray) -> np.ndarray:
    """Projector (M, M) on the null space of W (the internal forces)."""
    _, s, Vt = np.linalg.svd(W)
    rank = int(np.sum(s > 1e-9 * max(s.max(), 1.0)))
    N = Vt[rank:].T
    return N @ N.T


class SqueezeController:
    """PI regulation of the internal normal force to ``target`` [N] (one for every pad, or one per
    pad); gains [m/N], [m/(N s)]. The law is compiled (:func:`coopkin._period_kernel.squeeze_update`)
    and updates :attr:`integral` in place.

    When the target forces on the faces are not internal (e.g. equal forces on -x, +x and +y: the +y
    pad's push is carried by the side pads' friction, which the normal-force grasp map does not
    model), ``per_pad=True`` regulates each pad's own normal force instead; otherwise such faces are
    refused. :attr:`internal_only` says which law runs."""

    def __init__(self, normals_object: npt.ArrayLike, points_object: npt.ArrayLike,
                 target: float | npt.ArrayLike, kp: float, ki: float, max_depth: float, *,
                 per_pad: bool = False) -> None:
        self.P = internal_projector(grasp_map(normals_object, points_object))
        M = self.P.shape[0]
        self.f_target = np.broadcast_to(np.asarray(target, dtype=float), (M,)).copy()
        self.internal_only = bool(np.linalg.norm(self.P @ self.f_target - self.f_target)
                                  <= 1e-6 * self.f_target.max() * M)
        if not self.internal_only:
            if not per_pad:
                raise ConfigError(f"squeeze forces {self.f_target.round(2).tolist()} N on these faces "
                                  "would push the object: the pads cannot squeeze it without moving it "
                                  "(no internal force pattern)")
            self.P = np.eye(M)
        for name, v in (("force gain", kp), ("force integral gain", ki), ("max depth", max_depth)):
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"squeeze {name} must be finite and >= 0, got {v}")
        self.kp, self.ki, self.max_depth = float(kp), float(ki), float(max_depth)
        #: What the loop regulates: the internal part for two pads; every pad's own force for three or
        #: more, whose grasp is statically indeterminate (the internal forces leave the moments that
        #: balance the pads' forces against each other to nobody).
        self.regulated = np.ascontiguousarray(self.P if M <= 2 else np.eye(M))
        self.integral = np.zeros(M)
        self.center = np.zeros(M)
        self.bound = np.full(M, self.max_depth)

    def reset(self, depth: npt.ArrayLike, center: npt.ArrayLike = 0.0, bound: float | None = None) -> None:
        """Start the integral at the pads' current depth [m] (positive: inside the face); from now on
        each command stays within ``bound`` (default ``max_depth``) of ``center`` [m]."""
        M = self.integral.shape[0]
        b = self.max_depth if bound is None else float(bound)
        if not (np.isfinite(b) and b >= 0):
            raise ConfigError(f"squeeze bound must be finite and >= 0 [m], got {b}")
        self.integral[:] = np.broadcast_to(np.asarray(depth, dtype=float), (M,))  # in place: the compiled
        self.center[:] = np.broadcast_to(np.asarray(center, dtype=float), (M,))   # loop holds these arrays
        self.bound[:] = b

    def internal(self, forces: npt.ArrayLike) -> np.ndarray:
        """The internal part P f of the measured normal forces [N]."""
        return self.P @ np.asarray(forces, dtype=float)

    def update(self, forces: npt.ArrayLike, dt: float, balance: float = 0.0) -> np.ndarray:
        """Depths (M,) [m] for the measured normal forces, ``balance`` (0-1) the gain fraction on the
        part of the error the internal forces leave; the pads' standoffs are their negatives."""
        if balance != 0.0 and not 0.0 < balance <= 1.0:
            raise ConfigError(f"squeeze balance must be in [0, 1], got {balance}")
        out = np.empty(self.integral.shape[0])
        squeeze_update(self.f_target, np.ascontiguousarray(forces, dtype=float), self.regulated,
                       self.integral, self.center, self.bound, self.kp, self.ki, float(dt), float(balance),
                       out)
        return out
