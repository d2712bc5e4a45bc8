""":class:`LiveView`: a running carry shown in the browser as it happens, paced to be watchable."""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco
import numpy as np

from ..spatial import make_transform
from .server import SceneViewer


def pad_forces(model: mujoco.MjModel, data: mujoco.MjData, arms: Sequence[str],
               normal_forces: Sequence[float]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(pad centre, force the box exerts on the pad [N]) per arm, world frame: along -z of the pad."""
    out = []
    for arm, f in zip(arms, normal_forces, strict=True):
        g = model.geom(f"{arm}_pad").id
        out.append((data.geom_xpos[g].copy(), -float(f) * data.geom_xmat[g].reshape(3, 3)[:, 2]))
    return out


class LiveView:
    """Shows each carry attached to it on one :class:`SceneViewer` (created at the first attach),
    at most ``fps`` frames per wall-clock second, the simulation slowed to ``speed`` x real time.

    ``waited_s`` is the wall time spent pacing, which the carry's own timing excludes.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *, speed: float = 1.0, fps: float = 30.0,
                 allow_non_loopback: bool = False, T_world_camera: np.ndarray | None = None) -> None:
        if not (np.isfinite(speed) and speed > 0):
            raise ValueError(f"view speed must be > 0 (x real time), got {speed}")
        self.host, self.port, self.speed, self.fps = host, port, speed, fps
        self.allow_non_loopback = allow_non_loopback
        self.T_world_camera = T_world_camera
        self.viewer: SceneViewer | None = None
        self.waited_s = 0.0

    def open(self, model: mujoco.MjModel, arms: Sequence[str]) -> SceneViewer:
        """The viewer (started on first use, for ``model``'s shapes)."""
        if self.viewer is None:
            self.viewer = SceneViewer(model, arms, host=self.host, port=self.port,
                                      allow_non_loopback=self.allow_non_loopback,
                                      T_world_camera=self.T_world_camera)
        return self.viewer

    def attach(self, runner, world, arms: Sequence[str]) -> None:
        """Wrap ``runner.observe`` so that every control period may update the view."""
        viewer = self.open(world.mj_model, arms)
        inner = runner.observe
        start = {"wall": None, "t": 0.0}
        last = [-np.inf]
        self.waited_s = 0.0

        def observe() -> dict:
            out = inner() if inner is not None else {}
            now = time.perf_counter()
            if start["wall"] is None:
                start["wall"], start["t"] = now, runner.t
            ahead = (runner.t - start["t"]) / self.speed - (now - start["wall"])
            if ahead > 0:
                time.sleep(ahead)
                self.waited_s += ahead
                now = time.perf_counter()
            if now - last[0] >= 1.0 / self.fps:
                last[0] = now
                lg = runner.log
                desired = make_transform(lg.R_object_d[-1], lg.p_object_d[-1]) if len(lg.p_object_d) else None
                forces = (pad_forces(world.mj_model, world.mj_data, arms, lg.forces[-1]) if len(lg.forces)
                          else ())
                viewer.show(runner.t, world.mj_data, phase=lg.phase[-1] if len(lg.phase) else "",
                            poses={"desired": desired, "measured": out.get("box")}, forces=forces)
            return out

        runner.observe = observe

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
