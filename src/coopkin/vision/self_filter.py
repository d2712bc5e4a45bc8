"""Robot self-filtering of depth images (as ROS's robot_self_filter does): the arms' model, posed at
the joint angles the arms measure, is rendered from the estimated camera pose, and every pixel at or
behind an arm's surface is blanked, so the tracker never takes a pad or a link for the object. It
reads only what the robot knows (its model, its joint angles, the camera estimate), never the
simulator's state."""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from .camera import Intrinsics
from .render import DepthRenderer


class SelfFilter:
    """Blanks the pixels of the arms named ``arms`` (geoms or bodies prefixed ``<arm>_``) in depth
    images of camera ``K`` at ``T_world_camera``; the arms are rendered at every ``stride``-th pixel
    and each pixel within ``margin`` [m] in front of an arm's surface, or behind it, is blanked."""

    def __init__(self, mj_model: mujoco.MjModel, arms: list[str], T_world_camera: np.ndarray,
                 K: Intrinsics, margin: float = 0.02, stride: int = 2) -> None:
        self.model, self.data = mj_model, mujoco.MjData(mj_model)  # only the arms' joints are set here
        self.adr = [[mj_model.joint(f"{a}_joint{j + 1}").qposadr[0] for j in range(6)] for a in arms]
        box = mj_model.joint("box_free").qposadr[0]
        self.data.qpos[box:box + 3] = (0.0, 0.0, -10.0)  # the object is what the camera looks for
        names = [mj_model.geom(i).name or mj_model.body(mj_model.geom_bodyid[i]).name
                 for i in range(mj_model.ngeom)]
        bodies = [mj_model.body(mj_model.geom_bodyid[i]).name for i in range(mj_model.ngeom)]
        robot = [any(n.startswith(f"{a}_") or b.startswith(f"{a}_") for a in arms)
                 for n, b in zip(names, bodies, strict=True)]
        self.robot = np.array([*robot, False])  # indexed by geom id; -1 (nothing) is not the robot
        self.T_world_camera = np.asarray(T_world_camera, dtype=float)
        self.margin, self.stride = float(margin), int(stride)
        s = self.stride
        self.K = Intrinsics(-(-K.width // s), -(-K.height // s), K.fx / s, K.fy / s, K.cx / s, K.cy / s,
                            K.z_min, K.z_max)  # pixel k here is pixel s k of the full image
        self.renderer = DepthRenderer(mj_model, self.K)

    def apply(self, depth: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``depth`` with the arms' pixels blanked; ``q`` (arms, 6): measured joint angles [rad]."""
        for adr, qa in zip(self.adr, q, strict=True):
            self.data.qpos[adr] = qa
        mujoco.mj_kinematics(self.model, self.data)
        arm_depth, ids = self.renderer.depth_and_geoms(self.data, self.T_world_camera)
        arm_depth = np.where(self.robot[ids], arm_depth, np.inf).astype(np.float32)
        return _blank(np.ascontiguousarray(depth, dtype=np.float32), arm_depth, self.stride, self.margin)


@njit(cache=True)
def _blank(depth, arm_depth, stride, margin):  # pragma: no cover - compiled
    """``depth`` with NaN where it is at or beyond the arm's depth (sampled every ``stride`` px)."""
    h, w = depth.shape
    out = depth.copy()
    for i in range(h):
        for j in range(w):
            if depth[i, j] >= arm_depth[i // stride, j // stride] - margin:
                out[i, j] = np.nan
    return out
