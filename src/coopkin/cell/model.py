"""The immutable description of a cooperative cell: arms (preset, base pose, name), the object
(box size or mesh, mass, friction, start), the grasp (faces, squeeze force), the path (the
document's or waypoints with poses), the camera (pose or hand-eye routine) and the controller (law,
gains, inverse, period). Lengths [m], masses [kg], forces [N], times [s]; angles in degrees only in
the file (``*_deg`` keys)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..spatial import euler_zyx_to_matrix


class CellError(ConfigError):
    """A cell file is malformed or describes a cell that cannot run; the message names the file,
    the key path (``arms[1].preset``) and, where one is concerned, the arm."""

    def __init__(self, source: Path | str | None, key: str, message: str, arm: str = "") -> None:
        self.source, self.key, self.arm = source, key, arm
        where = f"{source}: " if source else ""
        who = f" ({arm})" if arm else ""
        super().__init__(f"{where}{key}{who}: {message}")


@dataclass(frozen=True)
class ArmCell:
    """One arm: its name (scene prefix), UR preset and base pose T_world_base, and its joint speed
    limits as a fraction of the preset's (a UR safety configuration's reduced joint speed limits)."""

    name: str
    preset: str
    T_world_base: np.ndarray
    joint_speed_scale: float = 1.0


@dataclass(frozen=True)
class ObjectCell:
    """The carried object: box edge lengths (the mesh's bounding box when ``mesh`` is set), mass,
    friction, start position of its centre on the table (x, y), its start yaw about the vertical
    [rad] (0 in cell files; the camera in the loop plans with the yaw it measured) and the support
    under it."""

    size: tuple[float, float, float] = (0.20, 0.20, 0.20)
    mass: float = 0.5
    friction: float = 0.8
    mesh: Path | None = None
    xy: tuple[float, float] = (0.0, 0.0)
    support_height: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class GraspCell:
    """The face of the object each arm holds (in arm order), the pad squeeze force [N] (one for
    every pad, or one per arm), where each pad sits on its face (offset of the face's centre in
    the object frame [m]; none: the centres) and, with the camera in the loop, the largest expected
    error of the object's estimate the grasp is planned from [mm], [deg] (else refused)."""

    faces: tuple[str, ...] = ("-x", "+x")
    squeeze_force: float | tuple[float, ...] = 15.0
    offsets: tuple[tuple[float, float, float], ...] = ()
    tolerance_mm: float = 3.0
    tolerance_deg: float = 1.0


@dataclass(frozen=True)
class Waypoint:
    """An object pose to reach: position [m] and orientation (world), ``time`` [s] after the
    previous waypoint (None: as fast as the path's speed limits allow)."""

    p: np.ndarray
    R: np.ndarray
    time: float | None = None


@dataclass(frozen=True)
class PathCell:
    """The document's path (lift ``lift``, §7 line-and-arc radius ``radius``, 0 = lift only, at
    ``speed`` [m/s]), or object waypoints (SE(3) poses; segments limited by ``speed`` and
    ``angular_speed`` [rad/s] where no time is given); both start with a lift-off and end with a
    place phase. ``blend``: jerk-limited corner blends (:mod:`coopkin.blend`)."""

    kind: str = "document"
    lift: float = 0.10
    radius: float = 0.20
    speed: float = 0.05
    angular_speed: float = float(np.radians(15.0))
    waypoints: tuple[Waypoint, ...] = ()
    blend: bool = True


@dataclass(frozen=True)
class CameraCell:
    """Camera pose T_world_camera (optical frame, z forward; ``None``: no camera). With ``handeye``
    that pose is only where the simulated camera is mounted: the carry uses the estimate of the
    simulated hand-eye routine, in which arm ``handeye_arm`` (default: the first) shows a marker
    to the camera from ``handeye_views`` poses."""

    T_world_camera: np.ndarray | None = None
    handeye: bool = False
    handeye_arm: str = ""
    handeye_views: int = 40


@dataclass(frozen=True)
class ControllerCell:
    """Control law (P, PI, PFF), gains [1/s], [1/s^2], Jacobian inverse (the damped one's lambda0,
    w0 of eq. 5.12), control period [s], team coordination (``cooperative`` task space or the
    document's virtual ``sticks``) and the force sensor on each pad (a model of
    :data:`coopkin.ftsensor.SENSORS`, or ``exact``: the simulator's contact force)."""

    law: str = "PFF"
    kp: float = 5.0
    ki: float = 31.25
    inverse: str = "damped"
    period: float = 0.008
    coordination: str = "cooperative"
    force_sensor: str = "pad"
    lambda0: float = 0.01
    w0: float = 0.02


@dataclass(frozen=True)
class Cell:
    """A whole cell; ``source`` is the file it came from (for messages), ``overrides`` lists the
    settings that the command line changed: key path -> {"cell": value, "override": value}."""

    name: str
    arms: tuple[ArmCell, ...]
    object: ObjectCell = field(default_factory=ObjectCell)
    grasp: GraspCell = field(default_factory=GraspCell)
    path: PathCell = field(default_factory=PathCell)
    camera: CameraCell = field(default_factory=CameraCell)
    controller: ControllerCell = field(default_factory=ControllerCell)
    source: Path | None = None
    overrides: dict = field(default_factory=dict, compare=False)
    description: str = ""

    def error(self, key: str, message: str, arm: str = "") -> CellError:
        """A CellError naming this cell's file."""
        return CellError(self.source, key, message, arm)

    def arm_key(self, name: str) -> str:
        """Key path of the arm called ``name`` (``arms[i]``)."""
        return next(f"arms[{i}]" for i, a in enumerate(self.arms) if a.name == name)

    def override(self, key: str, value: object) -> Cell:
        """Copy with the setting ``key`` (``section.field``, or ``arms.preset`` for every arm)
        replaced by ``value``; the change is recorded in ``overrides``."""
        section, _, name = key.partition(".")
        if section == "arms":
            old = [getattr(a, name) for a in self.arms]
            new = replace(self, arms=tuple(replace(a, **{name: value}) for a in self.arms))
            old_value: object = old[0] if len(set(old)) == 1 else old
        else:
            part = getattr(self, section)
            old_value = getattr(part, name)
            new = replace(self, **{section: replace(part, **{name: value})})
        if old_value == value:
            return self
        overrides = {**self.overrides, key: {"cell": old_value, "override": value}}
        return replace(new, overrides=overrides)

    def summary(self) -> dict:
        """What a run records about its cell (metrics.json)."""
        return {"name": self.name, "file": str(self.source) if self.source else None,
                "arms": {a.name: a.preset for a in self.arms}, "object_mass_kg": self.object.mass,
                "squeeze_force_n": self.grasp.squeeze_force, "path": self.path.kind,
                "blend": self.path.blend, "period_s": self.controller.period,
                "coordination": self.controller.coordination, "force_sensor": self.controller.force_sensor,
                "overrides": dict(self.overrides)}


def check_faces(cell: Cell) -> None:
    """One face (and, when given, one squeeze force and one offset) per arm; raise naming the key."""
    g, n = cell.grasp, len(cell.arms)
    for key, values in (("faces", g.faces), ("squeeze_force", np.atleast_1d(g.squeeze_force)),
                        ("offsets", g.offsets)):
        if len(values) not in ((n,) if key == "faces" else (0, 1, n) if key == "offsets" else (1, n)):
            raise cell.error(f"grasp.{key}", f"{len(values)} values for {n} arms (one per arm, in the order "
                             "of [[arms]])")


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) of (roll, pitch, yaw) [rad] (the file's ``rpy_deg``)."""
    return euler_zyx_to_matrix(np.asarray(rpy, dtype=float)[::-1])
