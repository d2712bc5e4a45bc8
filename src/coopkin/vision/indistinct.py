"""Ground truth for scoring only: which look-alike distractors no camera could tell from the object.

A look-alike box differs from the object by 20-60 mm in one dimension, but when the side where it
differs is hidden (facing away, or behind a pad) its depth image is the object's. The test: the
object's model is put where the distractor stands (its axes along the distractor's, anchored at
either end of the dimension that differs, resting on the table) and composed into the noise-free
depth image of the scene without the distractor; the distractor is *indistinguishable* when, for
some such placement, at most ``max_differ`` of the distractor's visible pixels (and of the pixels
the placed model covers) differ from the true scene by more than the verifier's noise tolerance.
Like an identical twin it must also be in view (at least half as many pixels as the object alone);
the right answer for such a scene is ``ambiguous``. The localizer never sees this label."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..spatial import make_transform, transform_inverse
from .camera import Intrinsics
from .hypotheses import distinct_turns
from .kinect import KinectNoise
from .model import ObjectModel
from .sim_camera import SimDepthCamera
from .verify import ModelRenderer, VerifyParams

#: Resolution of the test's renders (the twin test's too).
TRUTH_INTRINSICS = Intrinsics.from_fov(320, 240)


def placements(model: ObjectModel, half_extent: np.ndarray, max_delta: float = 0.07) -> list[np.ndarray]:
    """T_distractor_model for every axis turn of the model (modulo its symmetries) whose bounding
    box matches a box of ``half_extent`` [m] in all dimensions but at most one (by at most
    ``max_delta`` [m]), anchored at either end of that one and centred in the others."""
    V = np.asarray(model.vertices, dtype=float)
    size_d = 2 * np.asarray(half_extent, dtype=float)
    out = []
    for S in distinct_turns(model.symmetries):
        W = V @ S.T
        lo, hi = W.min(axis=0), W.max(axis=0)
        diff = np.abs((hi - lo) - size_d)
        if np.count_nonzero(diff > 1e-6) > 1 or diff.max() > max_delta:
            continue
        centred = -(lo + hi) / 2
        offsets = [centred]
        if diff.max() > 1e-6:
            k = int(np.argmax(diff))
            offsets = []
            for end in (-half_extent[k] - lo[k], half_extent[k] - hi[k]):
                off = centred.copy()
                off[k] = end
                offsets.append(off)
        out += [make_transform(S, off) for off in offsets]
    return out


def indistinguishable(scene, camera: Callable[..., SimDepthCamera], alone: int,
                      max_differ: float = 0.02, intrinsics: Intrinsics = TRUTH_INTRINSICS,
                      params: VerifyParams | None = None) -> list[int]:
    """Indices of the scene's look-alike distractors (not the twin) that the object's model, placed
    there, would show the camera within the noise tolerance (see the module's docstring).
    ``camera(scene, noise, intrinsics)`` builds the scene's simulated camera
    (:func:`coopkin.vision.scenes.camera`); ``alone``: the pixels the object alone covers at
    ``intrinsics``."""
    params = params or VerifyParams()
    off = KinectNoise(enabled=False)
    cam = camera(scene, off, intrinsics)
    truth, _ = cam.true_depth()
    ids = cam.geom_ids()
    model = scene.model()
    renderer = ModelRenderer(model, params)
    T_camera_world = transform_inverse(scene.T_world_camera)
    rows, cols = slice(0, intrinsics.height), slice(0, intrinsics.width)
    out = []
    for i, d in enumerate(scene.distractors):
        if scene.twin and i == 0:
            continue
        gids = [cam.model.geom(f"distractor{i}_{j}").id for j in range(len(d.parts))]
        seen = np.isin(ids, gids)
        if seen.sum() < 0.5 * alone:
            continue
        others = replace(scene, distractors=[x for j, x in enumerate(scene.distractors) if j != i])
        without, _ = camera(others, off, intrinsics).true_depth()
        for T_dm in placements(model, d.half_extent):
            T_world_model = d.T_world @ T_dm
            low = float((model.vertices @ T_world_model[:3, :3].T + T_world_model[:3, 3])[:, 2].min())
            if abs(low) > 1e-3:
                continue
            r = renderer.render(T_camera_world @ T_world_model, intrinsics, rows, cols)
            composed = np.fmin(without, np.where(np.isfinite(r), r, np.nan))
            covered = np.isfinite(r) & (r <= np.nan_to_num(without, nan=np.inf))
            region = seen | covered
            z = np.where(np.isfinite(truth), truth, composed)
            differ = region & ~(np.abs(composed - truth) <= params.tolerance(np.nan_to_num(z, nan=1.0)))
            if differ.sum() <= max_differ * max(int(seen.sum()), int(covered.sum())):
                out.append(i)
                break
    return out
