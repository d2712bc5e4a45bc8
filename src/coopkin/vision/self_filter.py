"""Robot self-filtering of depth images (as ROS's robot_self_filter does): the arms' model, posed at
the joint angles the arms measure, is rendered from the estimated camera pose, and every pixel at or
behind an arm's surface is blanked, so the tracker never takes a pad or a link for the object. It
reads only what the robot knows (its model, its joint angles, the camera estimate), never the
simulator's state."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
from numba import njit, prange

from ..errors import ConfigError
from .camera import Intrinsics
from .render import DepthRenderer, Window

#: The group the copy puts every geom that is not an arm's in, and the groups it renders.
_HIDDEN = 5
_SHOWN = np.array([1, 1, 1, 1, 1, 0], np.uint8)


class SelfFilter:
    """Blanks the pixels of the arms named ``arms`` (geoms or bodies prefixed ``<arm>_``) in depth
    images of camera ``K`` at ``T_world_camera``; the arms alone (a copy of ``mj_model`` with every
    other geom hidden) are rendered at every ``stride``-th pixel and each pixel within ``margin``
    [m] in front of an arm's surface, or behind it, is blanked."""

    def __init__(self, mj_model: mujoco.MjModel, arms: list[str], T_world_camera: np.ndarray,
                 K: Intrinsics, margin: float = 0.02, stride: int = 2) -> None:
        names = [mj_model.geom(i).name or mj_model.body(mj_model.geom_bodyid[i]).name
                 for i in range(mj_model.ngeom)]
        bodies = [mj_model.body(mj_model.geom_bodyid[i]).name for i in range(mj_model.ngeom)]
        robot = np.array([any(n.startswith(f"{a}_") or b.startswith(f"{a}_") for a in arms)
                          for n, b in zip(names, bodies, strict=True)])
        self.model = copy.copy(mj_model)  # the arms' own model: every other geom in the hidden group
        self.model.geom_group[:] = np.where(robot, 0, _HIDDEN)
        self.data = mujoco.MjData(self.model)  # only the arms' joints are set here
        self.adr = [[mj_model.joint(f"{a}_joint{j + 1}").qposadr[0] for j in range(6)] for a in arms]
        self.T_world_camera = np.asarray(T_world_camera, dtype=float)
        self.margin, self.stride = float(margin), int(stride)
        s = self.stride
        self.K = Intrinsics(-(-K.width // s), -(-K.height // s), K.fx / s, K.fy / s, K.cx / s, K.cy / s,
                            K.z_min, K.z_max)  # pixel k here is pixel s k of the full image
        self.renderer = DepthRenderer(self.model, self.K)

    def apply(self, depth: np.ndarray, q: np.ndarray, window: Window | None = None,
              in_place: bool = False) -> np.ndarray:
        """``depth`` with the arms' pixels blanked; ``q`` (arms, 6): measured joint angles [rad];
        ``window``: only the pixels in it, widened to whole ``stride`` x ``stride`` blocks, are
        filtered (the others are returned as they are); ``in_place``: blanked in ``depth`` itself
        (float32, C-contiguous), which is returned, instead of in a copy."""
        f = depth.flags
        if in_place and not (depth.dtype == np.float32 and f.c_contiguous and f.writeable):
            raise ConfigError(f"in-place self-filtering needs a writeable C-contiguous float32 image, "
                              f"got {depth.dtype}, C-contiguous {f.c_contiguous}, writeable {f.writeable}")
        for adr, qa in zip(self.adr, q, strict=True):
            self.data.qpos[adr] = qa
        mujoco.mj_kinematics(self.model, self.data)
        coarse = None if window is None else window.strided(self.stride)
        arms = self.renderer.depth(self.data, self.T_world_camera, _SHOWN, coarse)
        r0, c0 = (0, 0) if coarse is None else (coarse.row * self.stride, coarse.col * self.stride)
        out = depth if in_place else np.array(depth, dtype=np.float32, order="C")
        _blank(out, arms, self.stride, self.margin, r0, c0)
        return out


@njit(cache=True, parallel=True)
def _blank(depth, arms, stride, margin, r0, c0):  # pragma: no cover - compiled
    """NaN in ``depth`` where it is at or beyond the ``arms``' depth (NaN: no arm) less
    ``margin``; ``arms`` has one pixel per ``stride`` x ``stride`` block of ``depth``, its first
    at row ``r0``, column ``c0``."""
    h, w = depth.shape
    for r in prange(arms.shape[0]):
        for c in range(arms.shape[1]):
            limit = arms[r, c] - margin
            if np.isnan(limit):  # no arm in this block
                continue
            for i in range(r0 + r * stride, min(r0 + r * stride + stride, h)):
                for j in range(c0 + c * stride, min(c0 + c * stride + stride, w)):
                    if depth[i, j] >= limit:
                        depth[i, j] = np.nan
