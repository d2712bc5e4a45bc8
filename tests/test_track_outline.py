"""The outline offset: a long box seen with its end faces hidden slides along its length without
costing a point-to-plane fit anything; the outline of its image says where it is."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, transform_inverse
from coopkin.vision.camera import Intrinsics, look_at
from coopkin.vision.model import box_model
from coopkin.vision.outline import outline_offset
from coopkin.vision.track_kernels import ClosestPointGrid
from coopkin.vision.verify import ModelRenderer

K = Intrinsics.from_fov()
MODEL = box_model((0.30, 0.10, 0.12))
RENDERER = ModelRenderer(MODEL)
GRID = ClosestPointGrid.build(MODEL.points, 0.025)


def _view(occluded: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box 1 m away on a table, seen broadside from 30 deg above (its x ends face away from the
    camera), as a noise-free depth image, and the table plane (n, d) in the camera frame; with
    ``occluded`` a plate in front hides a band across the middle of the box."""
    eye = np.array([0.0, -np.cos(np.radians(30.0)), np.sin(np.radians(30.0))])
    T_world_camera = look_at(eye, np.zeros(3))
    T_camera_object = transform_inverse(T_world_camera) @ make_transform()
    depth = RENDERER.render(T_camera_object, K, slice(None), slice(None))
    rays = K.ray_directions() @ T_world_camera[:3, :3].T  # world-frame rays with camera z = 1
    with np.errstate(divide="ignore"):
        table = (-0.06 - eye[2]) / rays[..., 2]
    depth = np.fmin(depth, np.where(table > 0, table, np.inf))
    depth = np.where(np.isfinite(depth), depth, np.nan)
    if occluded:
        depth[:, np.abs(np.arange(K.width) - K.cx) < 20] = 0.5
    n = T_world_camera[:3, :3].T @ [0.0, 0.0, 1.0]
    return T_camera_object, depth, np.append(n, 0.06 + eye[2])


@pytest.mark.parametrize("occluded", [False, True])
@pytest.mark.parametrize("slide", [-0.004, 0.0, 0.003])
def test_the_outline_gives_the_slide_along_the_weak_axis(slide, occluded):
    T_true, depth, plane = _view(occluded)
    u = np.array([1.0, 0.0, 0.0])
    T = T_true.copy()
    T[:3, 3] -= slide * (T[:3, :3] @ u)  # the estimate lags the object by ``slide`` along x
    fix = outline_offset(RENDERER, GRID, MODEL.normals, MODEL.points, depth, K, T, u, 0.006, 0.015, 3000,
                         plane, 0.003, 0.0025)
    assert fix is not None and fix.measured > 200 and fix.rendered > 200
    assert abs(fix.offset - slide) < 0.0006


def test_no_outline_off_the_image():
    T_true, depth, plane = _view()
    T = T_true.copy()
    T[:3, 3] = [5.0, 0.0, 1.0]
    assert outline_offset(RENDERER, GRID, MODEL.normals, MODEL.points, depth, K, T, np.array([1.0, 0, 0]),
                          0.006, 0.015, 3000, plane, 0.003, 0.0025) is None
