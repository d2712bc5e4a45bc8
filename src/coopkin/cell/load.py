"""Cells from TOML files (stdlib ``tomllib``): every key checked, every error naming the file and
the key path (``arms[1].preset``), syntax errors with their line."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..control import INVERSES, LAWS
from ..ftsensor import SENSORS
from ..kinematics.presets import PRESETS
from ..sim.scene import mesh_extent
from ..spatial import make_transform
from ..team import COORDINATIONS
from ..vision.camera import look_at
from .model import (
    ArmCell,
    CameraCell,
    Cell,
    CellError,
    ControllerCell,
    GraspCell,
    ObjectCell,
    PathCell,
    Waypoint,
    check_faces,
    rpy_matrix,
)

_MISSING = object()


class _Table:
    """A TOML table being read: each value checked, unknown keys refused, errors with key paths."""

    def __init__(self, data: Any, key: str, source: Path) -> None:
        self.key, self.source = key, source
        if not isinstance(data, dict):
            raise self.error("", f"must be a table, got {type(data).__name__}")
        self.data, self.used = data, set()

    def error(self, name: str, message: str) -> CellError:
        key = f"{self.key}.{name}" if self.key and name else (self.key or name)
        in_arm = self.key.startswith("arms[") and isinstance(self.data, dict)
        arm = str(self.data.get("name", "")) if in_arm else ""
        return CellError(self.source, key or "(top level)", message, arm)

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise self.error(name, "missing")
            return default
        return self.data[name]

    def number(self, name: str, default: Any = _MISSING, *, positive: bool = False,
               minimum: float | None = None) -> float:
        v = self.raw(name, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(name, f"must be a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.error(name, f"must be positive, got {v}")
        if minimum is not None and v < minimum:
            raise self.error(name, f"must be at least {minimum}, got {v}")
        return float(v)

    def vector(self, name: str, n: int, default: Any = _MISSING, *, positive: bool = False) -> np.ndarray:
        v = self.raw(name, default)
        ok = isinstance(v, list | tuple) and len(v) == n and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        if not ok:
            raise self.error(name, f"must be a list of {n} finite numbers, got {v!r}")
        if positive and min(v) <= 0:
            raise self.error(name, f"must be positive, got {v}")
        return np.array(v, dtype=float)

    def choice(self, name: str, choices: Any, default: Any = _MISSING) -> str:
        v = self.raw(name, default)
        if v not in choices:
            raise self.error(name, f"unknown value {v!r}; choose one of {sorted(choices)}")
        return str(v)

    def text(self, name: str, default: Any = _MISSING) -> str:
        v = self.raw(name, default)
        if not isinstance(v, str) or not v:
            raise self.error(name, f"must be a non-empty string, got {v!r}")
        return v

    def flag(self, name: str, default: Any = _MISSING) -> bool:
        v = self.raw(name, default)
        if not isinstance(v, bool):
            raise self.error(name, f"must be true or false, got {v!r}")
        return v

    def table(self, name: str) -> _Table:
        return _Table(self.raw(name, {}), f"{self.key}.{name}" if self.key else name, self.source)

    def tables(self, name: str, *, required: bool = True) -> list[_Table]:
        v = self.raw(name, _MISSING if required else [])
        if not isinstance(v, list) or (required and not v):
            raise self.error(name, "must be an array of tables ([[" + name + "]]) with at least one entry")
        prefix = f"{self.key}.{name}" if self.key else name
        return [_Table(x, f"{prefix}[{i}]", self.source) for i, x in enumerate(v)]

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise self.error(extra[0], f"unknown key; valid keys here: {sorted(self.used)}")

    def pose(self) -> np.ndarray:
        """``position`` [m] and ``rpy_deg`` (roll, pitch, yaw, applied as Rz Ry Rx)."""
        p = self.vector("position", 3)
        rpy = np.radians(self.vector("rpy_deg", 3, [0.0, 0.0, 0.0]))
        return make_transform(rpy_matrix(rpy), p)


def _arms(top: _Table) -> tuple[ArmCell, ...]:
    arms, names = [], set()
    for t in top.tables("arms"):
        name = t.text("name")
        if name in names:
            raise t.error("name", f"duplicate arm name {name!r}")
        names.add(name)
        scale = t.number("joint_speed_scale", 1.0, positive=True)
        if scale > 1.0:
            raise t.error("joint_speed_scale", f"must be at most 1 (a fraction of the preset's joint speed "
                          f"limits), got {scale}")
        arms.append(ArmCell(name, t.choice("preset", PRESETS), t.pose(), scale))
        t.done()
    return tuple(arms)


def _object(t: _Table) -> ObjectCell:
    mesh = t.raw("mesh", None)
    if mesh is not None:
        if not isinstance(mesh, str):
            raise t.error("mesh", f"must be a file name, got {mesh!r}")
        mesh = (t.source.parent / mesh).resolve()
        if not mesh.is_file():
            raise t.error("mesh", f"file {mesh} does not exist")
    if mesh is not None and "size" in t.data:
        raise t.error("size", "give either size or mesh (a mesh's size is its bounding box)")
    size = t.vector("size", 3, [0.2, 0.2, 0.2], positive=True)
    if mesh is not None:
        size, centre = mesh_extent(mesh)
        if np.abs(centre).max() > 1e-3:
            raise t.error("mesh", f"the mesh's bounding box must be centred on its origin (the grasp "
                          f"faces are its faces); its centre is at {np.round(centre, 4)} m")
    out = ObjectCell(tuple(size), t.number("mass", 0.5, positive=True),
                     t.number("friction", 0.8, positive=True), mesh,
                     tuple(t.vector("position", 2, [0.0, 0.0])),
                     t.number("support_height", 0.0, minimum=0.0))
    t.done()
    return out


def _path(t: _Table) -> PathCell:
    kind = t.choice("kind", ("document", "waypoints"), "document")
    speed = t.number("speed", 0.05, positive=True)
    blend = t.flag("blend", True)
    if kind == "document":
        out = PathCell(kind, t.number("lift", 0.10, positive=True), t.number("radius", 0.20, minimum=0.0),
                       speed, blend=blend)
    else:
        wps = []
        for w in t.tables("waypoints"):
            T = w.pose()
            time = w.number("time", positive=True) if "time" in w.data else None
            wps.append(Waypoint(T[:3, 3], T[:3, :3], time))
            w.done()
        out = PathCell(kind, speed=speed, angular_speed=np.radians(t.number("angular_speed_deg", 15.0,
                                                                            positive=True)),
                       waypoints=tuple(wps), blend=blend)
    t.done()
    return out


def _camera(t: _Table, arms: tuple[ArmCell, ...]) -> CameraCell:
    handeye = t.flag("handeye", False)
    arm = t.text("handeye_arm") if "handeye_arm" in t.data else ""
    views = t.number("handeye_views", 40, minimum=3)
    if not handeye and {"handeye_arm", "handeye_views"} & set(t.data):
        key = "handeye_arm" if "handeye_arm" in t.data else "handeye_views"
        raise t.error(key, "applies only with handeye = true")
    if arm and arm not in [a.name for a in arms]:
        raise t.error("handeye_arm", f"no arm named {arm!r} (arms: {', '.join(a.name for a in arms)})")
    if views != int(views):
        raise t.error("handeye_views", f"must be a whole number of views, got {views:g}")
    if handeye and not {"position", "target"} <= set(t.data):
        raise t.error("handeye", "needs camera.position and camera.target (where the simulated camera is "
                      "mounted; the carry uses the hand-eye estimate)")
    if "target" in t.data:
        T = look_at(t.vector("position", 3), t.vector("target", 3))
    elif "position" in t.data:
        T = t.pose()
    else:
        T = None
    t.done()
    return CameraCell(T, handeye, arm, int(views))


def _controller(t: _Table) -> ControllerCell:
    out = ControllerCell(t.choice("law", LAWS, "PFF"), t.number("kp", 5.0, positive=True),
                         t.number("ki", 31.25, minimum=0.0), t.choice("inverse", INVERSES, "damped"),
                         t.number("period", 0.008, positive=True),
                         t.choice("coordination", COORDINATIONS, "cooperative"),
                         t.choice("force_sensor", (*SENSORS, "exact"), "pad"),
                         t.number("lambda0", 0.01, minimum=0.0), t.number("w0", 0.02, positive=True))
    damping = [k for k in ("lambda0", "w0") if k in t.data]
    if damping and out.inverse != "damped":
        raise t.error(damping[0], f"applies only with inverse = \"damped\", got {out.inverse!r}")
    t.done()
    return out


def parse_cell(data: dict, source: Path) -> Cell:
    """A Cell from the parsed TOML ``data`` of file ``source``."""
    top = _Table(data, "", source)
    name = top.text("name", source.stem)
    description = top.raw("description", "")
    if not isinstance(description, str):
        raise top.error("description", f"must be a string, got {description!r}")
    arms = _arms(top)
    obj = _object(top.table("object"))
    g = top.table("grasp")
    faces = g.raw("faces", ["-x", "+x"])
    if not isinstance(faces, list) or not all(isinstance(f, str) for f in faces):
        raise g.error("faces", f"must be a list of faces such as [\"-x\", \"+x\"], got {faces!r}")
    squeeze = g.raw("squeeze_force", 15.0)
    if isinstance(squeeze, list):
        squeeze = tuple(g.vector("squeeze_force", len(squeeze), positive=True).tolist())
    else:
        squeeze = g.number("squeeze_force", 15.0, positive=True)
    offsets = g.raw("offsets", [])
    if not isinstance(offsets, list):
        raise g.error("offsets", f"must be a list of [x, y, z] offsets [m], one per arm, got {offsets!r}")
    offsets = tuple(tuple(_Table({"o": o}, f"grasp.offsets[{i}]", source).vector("o", 3).tolist())
                    for i, o in enumerate(offsets))
    grasp = GraspCell(tuple(faces), squeeze, offsets, g.number("tolerance_mm", 3.0, positive=True),
                      g.number("tolerance_deg", 1.0, positive=True))
    g.done()
    cell = Cell(name, arms, obj, grasp, _path(top.table("path")), _camera(top.table("camera"), arms),
                _controller(top.table("controller")), source, description=description)
    top.done()
    check_faces(cell)
    return cell


def load_cell(path: Path | str) -> Cell:
    """Read and check the cell file ``path``; CellError names the file, key and line."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CellError(path, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CellError(path, "(syntax)", f"malformed TOML: {exc}") from None
    return parse_cell(data, path)
