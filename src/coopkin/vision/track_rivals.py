"""Orientation rivals of a tracked pose. A box turned 90 degrees about one of its axes can fit the
depth image about as well as the right pose where an occluder hides the faces that differ (the
verification scores both near 1), but it leaves part of the object's measured points unexplained
(:func:`coopkin.vision.verify.segment_explained`, the localizer's test): the model's other distinct
axis turns (modulo its symmetries) about its centre, at the same place and refined by the tracker's
ICP, are the rivals; the one that explains the most is the candidate. Two smaller rivals: the pose
slid along the translation the ICP leaves weak (:func:`slid`), and the pose set resting on the
support plane (:func:`settled`)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..spatial import make_transform
from .camera import DepthFrame
from .hypotheses import distinct_turns
from .se3 import so3_exp
from .track_measure import FrameMeasurement
from .verify import segment_explained, verify


class Rival(NamedTuple):
    """A turned, refined pose, the fraction of the segment it explains and its verification score."""

    T_camera_object: np.ndarray
    explained: float
    score: float


def explained(measure: FrameMeasurement, frame: DepthFrame, T_camera_object: np.ndarray,
              plane: np.ndarray | None) -> float:
    """The fraction of the last refined segment's points (every k-th, at most ``explain_points``)
    that the model at the pose explains (1 when there are none)."""
    pts = measure.segment
    step = max(1, -(-pts.shape[0] // measure.params.explain_points))
    return segment_explained(measure.renderer, pts[::step], frame.intrinsics, T_camera_object, plane)


def slid(measure: FrameMeasurement, frame: DepthFrame, T_camera_object: np.ndarray, u: np.ndarray,
         offsets: tuple[float, ...], plane: np.ndarray | None) -> Rival:
    """The pose moved by each of ``offsets`` [m] along the object-frame unit direction u (a
    translation the ICP leaves weak) that verifies best against the whole depth image."""
    best: Rival | None = None
    for d in offsets:
        T = T_camera_object.copy()
        T[:3, 3] += d * (T[:3, :3] @ u)
        v = verify(measure.renderer, frame.depth, frame.intrinsics, T, plane, measure.params.verify_rays)
        if best is None or v.score > best.score:
            best = Rival(T, float("nan"), v.score)
    return best


def settled(T_camera_object: np.ndarray, points: np.ndarray,
            plane: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The pose resting on the support ``plane`` (n, d): turned about the centre of the model's
    ``points`` (object frame) so that its axis nearest the plane's normal is along it, then moved
    along the normal until its lowest point touches the plane; with the tilt [rad] and the height
    [m] of the lowest point above the plane (negative: below) that this removed."""
    k = math.sqrt(plane[0] ** 2 + plane[1] ** 2 + plane[2] ** 2)
    n, d = plane[:3] / k, plane[3] / k
    R, t = T_camera_object[:3, :3], T_camera_object[:3, 3]
    along = R.T @ n
    i = int(np.argmax(np.abs(along)))
    a = R[:, i] * np.sign(along[i])
    axis = np.array([a[1] * n[2] - a[2] * n[1], a[2] * n[0] - a[0] * n[2], a[0] * n[1] - a[1] * n[0]])
    s = min(math.sqrt(axis @ axis), 1.0)
    tilt = math.asin(s)
    A = so3_exp((axis / s * tilt)[None])[0] if s > 1e-12 else np.eye(3)
    c = R @ (points.T @ np.full(points.shape[0], 1.0 / points.shape[0])) + t  # a mean; @ is ~10x faster
    T = np.eye(4)
    T[:3, :3] = A @ R
    T[:3, 3] = A @ (t - c) + c
    # The lowest point: min over the points of their height (n . x + d) at the turned pose.
    height = float((points @ (T[:3, :3].T @ n)).min() + T[:3, 3] @ n + d)
    T[:3, 3] -= height * n
    return T, tilt, height


class RivalTurns:
    """The distinct axis turns of a model about its centre (the identity left out)."""

    def __init__(self, measure: FrameMeasurement) -> None:
        self.measure = measure
        c = measure.renderer.centre
        self.turns = [make_transform(A, c - A @ c) for A in distinct_turns(measure.model.symmetries)
                      if not np.allclose(A, np.eye(3))]

    def best(self, frame: DepthFrame, T_camera_object: np.ndarray, plane: np.ndarray | None) -> Rival | None:
        """The turned pose (refined on ``frame``) that explains the most of its segment, with its
        verification score; None for a model without distinct turns (a cube)."""
        m = self.measure
        best: Rival | None = None
        for turn in self.turns:
            T, _ = m.refine(frame, T_camera_object @ turn, plane)
            e = explained(m, frame, T, plane)
            if best is None or e > best.explained:
                best = Rival(T, e, float("nan"))
        if best is None:
            return None
        v = verify(m.renderer, frame.depth, frame.intrinsics, best.T_camera_object, plane,
                   m.params.verify_rays)
        return best._replace(score=v.score)
