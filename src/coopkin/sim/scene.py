"""The cooperative scene, built with MuJoCo's MjSpec: a table, M arms (any presets, any base poses)
on pedestals, a box or mesh object with a free joint, a flat friction pad on every tool, optionally
a support (riser) under the object, and a camera. Contacts exist only between the object, the pads,
the table and the support; the arm links are visual (they never touch anything in the task)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ..errors import ConfigError
from ..kinematics.model import ArmModel
from ..spatial import make_transform, matrix_to_quaternion, quaternion_to_matrix, rot_x, rot_z
from .arm_mjcf import ServoParams, add_arm, new_spec

_GEOM = mujoco.mjtGeom


@dataclass(frozen=True)
class BoxSpec:
    """The carried object: edge lengths [m] of the box (of the mesh's bounding box when ``mesh`` is
    a mesh file in metres), mass [kg], friction coefficient."""

    size: tuple[float, float, float] = (0.20, 0.20, 0.20)
    mass: float = 0.5
    friction: float = 0.8
    mesh: Path | None = None

    def __post_init__(self) -> None:
        if len(self.size) != 3 or min(self.size) <= 0 or not np.isfinite(self.size).all():
            raise ConfigError(f"box size must be three positive lengths [m], got {self.size}")
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ConfigError(f"box mass must be positive [kg], got {self.mass}")
        if not (np.isfinite(self.friction) and self.friction > 0):
            raise ConfigError(f"box friction must be positive, got {self.friction}")
        if self.mesh is not None and not Path(self.mesh).is_file():
            raise ConfigError(f"object mesh {self.mesh} does not exist")


@dataclass(frozen=True)
class PadSpec:
    """Flat friction pad at the end of a short tool: half edges [m], thickness [m], tool length
    from the flange to the pad's back [m], sliding and torsional friction, tool mass [kg]."""

    half_width: float = 0.03
    thickness: float = 0.01
    tool_length: float = 0.05
    friction: float = 1.0
    torsional_friction: float = 0.02
    mass: float = 0.25

    def T_flange_tool(self) -> np.ndarray:
        """The TCP: centre of the pad's contact face, z out of the flange."""
        return make_transform(p=[0.0, 0.0, self.tool_length + self.thickness])

    def add_to(self, tool: mujoco.MjsBody, prefix: str, visual: mujoco.MjsDefault) -> None:
        """The tool's mass, a visual tool body and the colliding pad, in the flange frame."""
        hw, th, L = self.half_width, self.thickness, self.tool_length
        tool.explicitinertial = True
        tool.mass = self.mass
        tool.ipos = [0, 0, L / 2]
        r2, h2 = 0.035**2, L**2
        tool.inertia = [self.mass * (3 * r2 + h2) / 12] * 2 + [self.mass * r2 / 2]
        tool.gravcomp = 1.0
        tool.add_geom(name=f"{prefix}tool_geom", default=visual, type=_GEOM.mjGEOM_CYLINDER,
                      size=[0.035, L / 2, 0], pos=[0, 0, L / 2])
        tool.add_geom(name=f"{prefix}pad", type=_GEOM.mjGEOM_BOX, size=[hw, hw, th / 2],
                      pos=[0, 0, L + th / 2], friction=[self.friction, self.torsional_friction, 1e-4],
                      contype=1, conaffinity=1, condim=4, solref=[0.004, 1],
                      solimp=[0.95, 0.99, 0.001, 0.5, 2], rgba=[0.15, 0.15, 0.15, 1])


@dataclass(frozen=True)
class ArmMount:
    """One arm of the scene: its name (used as prefix ``name_``), base pose in the world and, when
    the arms differ, its own model (otherwise the scene's default model is used)."""

    name: str
    T_world_base: np.ndarray
    model: ArmModel | None = None


def default_mounts(separation: float = 1.5, base_height: float = 0.2) -> tuple[ArmMount, ArmMount]:
    """Two arms facing each other across the table on pedestals of ``base_height`` [m]; arm1 at
    -x looks along +x, arm2 at +x looks along -x (each sees the box along its base's -x)."""
    d = separation / 2
    return (ArmMount("arm1", make_transform(rot_z(np.pi), [-d, 0.0, base_height])),
            ArmMount("arm2", make_transform(np.eye(3), [d, 0.0, base_height])))


@dataclass(frozen=True)
class SceneSpec:
    """Everything that defines the cooperative scene; z = 0 is the table top. ``T_world_camera``
    (optical frame: z forward, y down) adds a MuJoCo camera ``camera`` for viewing and rendering;
    ``box_yaw`` [rad] turns the box at rest about the vertical."""

    mounts: Sequence[ArmMount] = field(default_factory=default_mounts)
    box: BoxSpec = field(default_factory=BoxSpec)
    pad: PadSpec = field(default_factory=PadSpec)
    box_xy: tuple[float, float] = (0.0, 0.0)
    box_yaw: float = 0.0
    riser_height: float = 0.0
    timestep: float = 0.002
    noslip_iterations: int = 2
    T_world_camera: np.ndarray | None = None
    camera_fovy_deg: float = 43.0

    def box_start(self) -> np.ndarray:
        """Box centre at rest [m] (on the riser when there is one)."""
        return np.array([*self.box_xy, self.riser_height + self.box.size[2] / 2])


def mesh_extent(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Edge lengths and centre [m] of the axis-aligned bounding box of a mesh file (STL, OBJ, MSH),
    in the file's own frame (MuJoCo stores the vertices in the mesh's inertial frame)."""
    spec = mujoco.MjSpec()
    spec.add_mesh(name="m", file=str(Path(path).resolve()))
    spec.worldbody.add_geom(type=_GEOM.mjGEOM_MESH, meshname="m")
    try:
        m = spec.compile()
    except ValueError as exc:
        raise ConfigError(f"MuJoCo could not read the mesh {path}: {exc}") from exc
    v = m.mesh_vert @ quaternion_to_matrix(m.geom_quat[0]).T + m.geom_pos[0]
    lo, hi = v.min(axis=0), v.max(axis=0)
    return hi - lo, (hi + lo) / 2


def _table_half_extents(spec: SceneSpec) -> tuple[float, float]:
    xy = np.array([np.asarray(m.T_world_base)[:2, 3] for m in spec.mounts] + [list(spec.box_xy)])
    half = np.abs(xy).max(axis=0) + 0.45
    return max(float(half[0]), 1.2), max(float(half[1]), 0.8)


def _add_object(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    b = scene.box
    body = spec.worldbody.add_body(name="box", pos=scene.box_start(),
                                   quat=matrix_to_quaternion(rot_z(scene.box_yaw)))
    body.add_freejoint(name="box_free")
    common = dict(name="box_geom", contype=1, conaffinity=1, condim=4, friction=[b.friction, 0.02, 1e-4],
                  solref=[0.004, 1], rgba=[0.85, 0.55, 0.2, 1])
    if b.mesh is None:
        sx, sy, sz = b.size
        body.explicitinertial = True
        body.mass = b.mass
        body.ipos = [0.0, 0.0, 0.0]
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.inertia = b.mass / 12 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        body.add_geom(type=_GEOM.mjGEOM_BOX, size=[s / 2 for s in b.size], **common)
    else:
        spec.add_mesh(name="object_mesh", file=str(Path(b.mesh).resolve()))
        body.add_geom(type=_GEOM.mjGEOM_MESH, meshname="object_mesh", mass=b.mass, **common)


def scene_spec(spec: SceneSpec, model: ArmModel | None = None, servo: ServoParams | None = None
               ) -> mujoco.MjSpec:
    """The MjSpec of the scene; each arm uses its mount's model or ``model``, the pad as its tool
    (the models' ``T_flange_tool`` must be the pad's TCP)."""
    servo = ServoParams() if servo is None else servo
    if len({m.name for m in spec.mounts}) != len(spec.mounts) or len(spec.mounts) < 1:
        raise ConfigError("arm names in the scene must be unique and at least one arm is needed")
    out = new_spec("coopkin_cooperative", spec.timestep)
    out.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    out.option.impratio = 10
    out.option.noslip_iterations = spec.noslip_iterations
    out.visual.global_.offwidth, out.visual.global_.offheight = 640, 480
    w = out.worldbody
    w.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    support = dict(contype=1, conaffinity=1, condim=3, friction=[0.6, 0.005, 1e-4])
    hx, hy = _table_half_extents(spec)
    w.add_geom(name="table", type=_GEOM.mjGEOM_BOX, size=[hx, hy, 0.05], pos=[0, 0, -0.05],
               rgba=[0.8, 0.75, 0.65, 1], **support)
    if spec.riser_height > 0:
        rh = spec.riser_height
        w.add_geom(name="riser", type=_GEOM.mjGEOM_BOX,
                   size=[spec.box.size[0] * 0.45, spec.box.size[1] * 0.45, rh / 2],
                   pos=[*spec.box_xy, rh / 2], rgba=[0.55, 0.4, 0.3, 1], **support)
    _add_object(out, spec)  # first, so that the box's free joint is qpos[0:7]
    for mount in spec.mounts:
        arm = mount.model or model
        if arm is None:
            raise ConfigError(f"no arm model for mount {mount.name!r}")
        T = np.asarray(mount.T_world_base, dtype=float)
        prefix = f"{mount.name}_"
        if T[2, 3] > 1e-6:
            w.add_geom(name=f"{prefix}pedestal", type=_GEOM.mjGEOM_CYLINDER, size=[0.09, T[2, 3] / 2, 0],
                       pos=[T[0, 3], T[1, 3], T[2, 3] / 2], contype=0, conaffinity=0, group=2,
                       rgba=[0.3, 0.3, 0.32, 1])
        tool = add_arm(out, w, arm, prefix, T, servo)
        spec.pad.add_to(tool, prefix, out.find_default("visual"))
    if spec.T_world_camera is not None:
        Tc = np.asarray(spec.T_world_camera, dtype=float)
        w.add_camera(name="camera", pos=Tc[:3, 3], quat=matrix_to_quaternion(Tc[:3, :3] @ rot_x(np.pi)),
                     fovy=spec.camera_fovy_deg)
    return out


def scene_xml(spec: SceneSpec, model: ArmModel | None = None, servo: ServoParams | None = None) -> str:
    """MJCF text of :func:`scene_spec` (for viewers and tools that take a file)."""
    return scene_spec(spec, model, servo).to_xml()
