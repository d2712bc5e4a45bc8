"""Orientation rivals of a tracked pose. A box turned 90 degrees about one of its axes can fit the
depth image about as well as the right pose where an occluder hides the faces that differ (the
verification scores both near 1), but it leaves part of the object's measured points unexplained
(:func:`coopkin.vision.verify.segment_explained`, the localizer's test): the model's other distinct
axis turns (modulo its symmetries) about its centre, at the same place and refined by the tracker's
ICP, are the rivals; the one that explains the most is the candidate."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..spatial import make_transform
from .camera import DepthFrame
from .hypotheses import distinct_turns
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
