"""Randomized perception scenes, seeded: an object (a box from cube to 3:1, the L block or the T block)
resting on a table, look-alike boxes (one dimension at least 20 mm off) or an identical twin, arm
links close to the object, clutter, pads and forearms between the camera and the object (up to half
of it hidden), a Kinect-like camera 0.8-2.5 m away at 15-70 deg elevation. Each scene knows the
right answer: the object's pose, or ``ambiguous`` when a twin is in view or a look-alike's
differing side is hidden (:mod:`coopkin.vision.indistinct`; ground truth, for scoring only)."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..spatial import make_transform, matrix_to_quaternion, rot_x, rot_y, rot_z, transform_inverse
from .camera import DepthFrame, Intrinsics, look_at
from .indistinct import TRUTH_INTRINSICS, indistinguishable
from .kinect import KinectNoise
from .model import T_BLOCK_BOXES, ObjectModel, box_model, l_block_model, rotation_error_deg, t_block_model
from .sim_camera import SimDepthCamera

KINDS = ("box", "L block", "T block")
L_BLOCK_PARTS = (((0.0, 0.0, -0.05), (0.10, 0.06, 0.05)), ((0.06, 0.0, 0.05), (0.04, 0.06, 0.05)))
#: Orientations an object rests in on the table (rotations of the object frame in the world).
_RESTS = {"box": (np.eye(3), rot_x(np.pi / 2), rot_y(np.pi / 2)),
          "L block": (np.eye(3), rot_x(np.pi / 2), rot_x(-np.pi / 2)),
          "T block": (np.eye(3), rot_x(np.pi / 2), rot_x(np.pi))}
#: Geom groups: 0 table and clutter, 1 the object, 2 distractors and arm links, 3 occluders.
_OBJECT_GROUP, _OCCLUDER_GROUP = 1, 3
#: Pass/fail bounds of one localization (position [mm], rotation [deg] modulo symmetry).
RIGHT_MM, RIGHT_DEG = 10.0, 5.0


@dataclass(frozen=True)
class Solid:
    """A rigid set of boxes (centre, half sizes) [m] in its own frame, placed at ``T_world``."""

    parts: tuple
    T_world: np.ndarray
    group: int = 2

    @property
    def half_extent(self) -> np.ndarray:
        """Half size of the bounding box (own frame) [m]."""
        lo = np.min([np.subtract(c, h) for c, h in self.parts], axis=0)
        hi = np.max([np.add(c, h) for c, h in self.parts], axis=0)
        return (hi - lo) / 2


@dataclass
class Scene:
    """One trial: object kind and parts, its pose, the camera, what surrounds it, the occluded
    fraction of its visible pixels and the expected status ("ok" or "ambiguous")."""

    seed: int
    kind: str
    obj: Solid
    T_world_camera: np.ndarray
    distance: float
    elevation_deg: float
    distractors: list[Solid] = field(default_factory=list)
    links: list[tuple[np.ndarray, float, float]] = field(default_factory=list)
    clutter: list[Solid] = field(default_factory=list)
    occluders: list[Solid | tuple[np.ndarray, float, float]] = field(default_factory=list)
    twin: bool = False
    occlusion: float = 0.0
    indistinct: tuple[int, ...] = ()

    @property
    def expected(self) -> str:
        """The right status for this scene: ``ambiguous`` beside a twin in view or a look-alike
        that the camera cannot tell from the object (``indistinct``)."""
        return "ambiguous" if self.twin or self.indistinct else "ok"

    @property
    def T_camera_object(self) -> np.ndarray:
        """True object pose in the camera frame (scoring only)."""
        return transform_inverse(self.T_world_camera) @ self.obj.T_world

    def model(self, n_points: int = 1500) -> ObjectModel:
        """The object's model as a user would give it."""
        if self.kind == "box":
            return box_model(2 * np.asarray(self.obj.parts[0][1]), n_points)
        if self.kind == "L block":
            return l_block_model(n_points)
        return t_block_model(n_points)


def _parts(kind: str, rng: np.random.Generator) -> tuple:
    if kind == "L block":
        return L_BLOCK_PARTS
    if kind == "T block":
        return T_BLOCK_BOXES
    s = rng.uniform(0.08, 0.16)
    aspect = rng.uniform(1.0, 3.0)
    mid = rng.uniform(1.0, aspect)
    size = np.array([s, s * mid, s * aspect])
    # Dimensions closer than a look-alike's 20 mm are made equal (a near-cube is a cube).
    for i in (1, 2):
        if size[i] - size[i - 1] < 0.02:
            size[i] = size[i - 1]
    size = rng.permutation(size)
    return (((0.0, 0.0, 0.0), tuple(size / 2)),)


def _resting(parts: tuple, R_rest: np.ndarray, yaw: float, xy: np.ndarray, group: int) -> Solid:
    R = rot_z(yaw) @ R_rest
    corners = [np.array(c) + np.array(h) * np.array(s) for c, h in parts
               for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)]
    z_low = min((R @ c)[2] for c in corners)
    return Solid(parts, make_transform(R, [xy[0], xy[1], -z_low]), group)


def _lookalike(parts: tuple, rng: np.random.Generator) -> tuple:
    """A box that differs from the object's bounding box by 20-60 mm in one dimension."""
    half = np.array(Solid(parts, np.eye(4)).half_extent)
    k = rng.integers(3)
    delta = rng.uniform(0.020, 0.060) * rng.choice([-1.0, 1.0])
    if 2 * half[k] + delta < 0.04:
        delta = abs(delta)
    half[k] += delta / 2
    return (((0.0, 0.0, 0.0), tuple(half)),)


def _free_spot(rng: np.random.Generator, taken: list[tuple[np.ndarray, float]], radius: float,
               near: np.ndarray, reach: float) -> np.ndarray | None:
    for _ in range(50):
        xy = near + rng.uniform(-reach, reach, 2)
        if all(np.linalg.norm(xy - c) > radius + r + 0.02 for c, r in taken):
            return xy
    return None


def sample_scene(seed: int, *, kinds: tuple[str, ...] = KINDS, twin_probability: float = 0.1,
                 distractors: tuple[int, int] = (0, 3), links: tuple[int, int] = (0, 2),
                 clutter: tuple[int, int] = (0, 6), occlusion_probability: float = 0.5,
                 distance: tuple[float, float] = (0.8, 2.5),
                 elevation_deg: tuple[float, float] = (15.0, 70.0), max_occlusion: float = 0.5,
                 label: bool = True) -> Scene:
    """A random scene; every choice comes from ``seed``. Without ``label`` the look-alikes the camera
    cannot tell from the object are not searched for (``indistinct`` stays empty; the scene is the
    same otherwise)."""
    rng = np.random.default_rng(seed)
    weights = np.array([3.0 if k == "box" else 1.0 for k in kinds])
    kind = kinds[rng.choice(len(kinds), p=weights / weights.sum())]
    parts = _parts(kind, rng)
    rests = _RESTS[kind]
    obj = _resting(parts, rests[rng.integers(len(rests))], rng.uniform(-np.pi, np.pi),
                   rng.uniform(-0.15, 0.15, 2), _OBJECT_GROUP)
    r_obj = float(np.linalg.norm(obj.half_extent))
    taken = [(obj.T_world[:2, 3], r_obj)]
    dist, elev = rng.uniform(*distance), np.radians(rng.uniform(*elevation_deg))
    az = rng.uniform(-np.pi, np.pi)
    target = obj.T_world[:3, 3] + np.append(rng.uniform(-0.05, 0.05, 2), 0.0)
    eye = target + dist * np.array([np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)])
    scene = Scene(seed, kind, obj, look_at(eye, target), dist, float(np.degrees(elev)))
    twin = rng.random() < twin_probability
    n_dis = max(int(rng.integers(distractors[0], distractors[1] + 1)), int(twin))
    for i in range(n_dis):
        d_parts = parts if (twin and i == 0) else _lookalike(parts, rng)
        r = float(np.linalg.norm(Solid(d_parts, np.eye(4)).half_extent))
        xy = _free_spot(rng, taken, r, obj.T_world[:2, 3], 0.45)
        if xy is None:
            continue
        d_rests = rests if d_parts is parts else _RESTS["box"]
        scene.distractors.append(_resting(d_parts, d_rests[rng.integers(len(d_rests))],
                                          rng.uniform(-np.pi, np.pi), xy, 2))
        taken.append((xy, r))
        scene.twin |= d_parts is parts
    for _ in range(int(rng.integers(links[0], links[1] + 1))):
        radius, half_len = rng.uniform(0.035, 0.06), rng.uniform(0.1, 0.2)
        ang = rng.uniform(-np.pi, np.pi)
        gap = r_obj + radius + rng.uniform(0.02, 0.10)
        c = obj.T_world[:3, 3] + np.array([gap * np.cos(ang), gap * np.sin(ang), 0.0])
        c[2] = max(radius, c[2] + rng.uniform(-0.05, 0.15))
        axis = rot_z(ang + np.pi / 2 + rng.uniform(-0.6, 0.6)) @ rot_y(np.pi / 2 + rng.uniform(-0.4, 0.4))
        scene.links.append((make_transform(axis, c), radius, half_len))
    for _ in range(int(rng.integers(clutter[0], clutter[1] + 1))):
        half = rng.uniform(0.015, 0.04, 3)
        xy = _free_spot(rng, taken, float(np.linalg.norm(half)), obj.T_world[:2, 3], 0.6)
        if xy is not None:
            scene.clutter.append(_resting((((0.0, 0.0, 0.0), tuple(half)),), np.eye(3),
                                          rng.uniform(-np.pi, np.pi), xy, 0))
            taken.append((xy, float(np.linalg.norm(half))))
    if scene.twin:
        _keep_twin_in_view(scene, rng, taken)
    scene.occlusion = hidden_fraction(scene)
    while scene.occlusion > max_occlusion and scene.links:
        scene.links.pop()
        scene.occlusion = hidden_fraction(scene)
    if rng.random() < occlusion_probability:
        _place_occluders(scene, rng, max_occlusion)
    if label:
        scene.indistinct = tuple(indistinguishable(scene, camera, object_pixels(scene, TRUTH_INTRINSICS)))
    return scene


def _keep_twin_in_view(scene: Scene, rng: np.random.Generator, taken: list) -> None:
    """Move the twin until it is in view (the right answer is then ``ambiguous``), or remove it."""
    twin = scene.distractors[0]
    r = float(np.linalg.norm(twin.half_extent))
    for _ in range(20):
        if _twin_in_view(scene):
            return
        xy = _free_spot(rng, taken[:1] + taken[2:], r, scene.obj.T_world[:2, 3], 0.35)
        if xy is not None:
            T = twin.T_world.copy()
            T[:2, 3] = xy
            scene.distractors[0] = Solid(twin.parts, T, twin.group)
    scene.distractors.pop(0)
    scene.twin = False


def _place_occluders(scene: Scene, rng: np.random.Generator, max_occlusion: float) -> None:
    """A pad or a forearm between the camera and the object, retried until at most ``max_occlusion``
    of the object's pixels are hidden in all (none kept if no try fits)."""
    c = scene.obj.T_world[:3, 3]
    eye = scene.T_world_camera[:3, 3]
    view = (eye - c) / np.linalg.norm(eye - c)
    side = np.cross(view, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, view)
    r_obj = float(np.linalg.norm(scene.obj.half_extent))
    before = scene.occlusion
    for _ in range(10):
        p = c + view * rng.uniform(r_obj + 0.05, r_obj + 0.35) + (side * rng.uniform(-1, 1)
                                                                  + up * rng.uniform(-1, 1)) * r_obj
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_x(rng.uniform(-np.pi, np.pi))
        if rng.random() < 0.5:
            occ: Solid | tuple = Solid((((0.0, 0.0, 0.0), (0.03, 0.03, 0.006)),), make_transform(R, p),
                                       _OCCLUDER_GROUP)
        else:
            occ = (make_transform(R, p), 0.045, rng.uniform(0.08, 0.15))
        scene.occluders = [occ]
        hidden = hidden_fraction(scene)
        if before + 0.02 < hidden <= max_occlusion:
            scene.occlusion = hidden
            return
    scene.occluders = []


def _geoms_xml(solid: Solid, name: str, rgba: str, mocap: bool = False) -> str:
    pos, quat = solid.T_world[:3, 3], matrix_to_quaternion(solid.T_world[:3, :3])
    geoms = "".join(f'<geom name="{name}_{i}" type="box" size="{_f(h)}" pos="{_f(c)}" group="{solid.group}" '
                    f'rgba="{rgba}"/>' for i, (c, h) in enumerate(solid.parts))
    extra = ' mocap="true"' if mocap else ""
    return f'<body name="{name}" pos="{_f(pos)}" quat="{_f(quat)}"{extra}>{geoms}</body>'


def _capsule_xml(T: np.ndarray, radius: float, half_len: float, name: str, group: int) -> str:
    return (f'<body pos="{_f(T[:3, 3])}" quat="{_f(matrix_to_quaternion(T[:3, :3]))}"><geom name="{name}" '
            f'type="capsule" size="{radius:.6g} {half_len:.6g}" group="{group}" '
            'rgba="0.5 0.5 0.55 1"/></body>')


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(v, dtype=float).ravel())


def scene_xml(scene: Scene) -> str:
    """MJCF of the scene (kinematic: nothing moves)."""
    body = [_geoms_xml(scene.obj, "object", "0.85 0.55 0.2 1", mocap=True)]
    body += [_geoms_xml(d, f"distractor{i}", "0.6 0.5 0.3 1") for i, d in enumerate(scene.distractors)]
    body += [_capsule_xml(T, r, h, f"link{i}", 2) for i, (T, r, h) in enumerate(scene.links)]
    body += [_geoms_xml(c, f"clutter{i}", "0.3 0.4 0.6 1") for i, c in enumerate(scene.clutter)]
    for i, o in enumerate(scene.occluders):
        body.append(_geoms_xml(o, f"occluder{i}", "0.15 0.15 0.15 1") if isinstance(o, Solid)
                    else _capsule_xml(*o, f"occluder{i}", _OCCLUDER_GROUP))
    return ('<mujoco model="coopkin_perception_scene"><worldbody>'
            '<geom name="floor" type="plane" size="5 5 0.1" pos="0 0 -0.75" rgba="0.5 0.5 0.5 1"/>'
            '<geom name="table" type="box" size="1.2 0.8 0.05" pos="0 0 -0.05" rgba="0.8 0.75 0.65 1"/>'
            f'{"".join(body)}</worldbody></mujoco>')


def camera(scene: Scene, noise: KinectNoise | None = None,
           intrinsics: Intrinsics | None = None) -> SimDepthCamera:
    """A simulated Kinect looking at the scene (capture it repeatedly for a static sequence)."""
    mj = mujoco.MjModel.from_xml_string(scene_xml(scene))
    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    return SimDepthCamera(mj, d, scene.T_world_camera, intrinsics, noise, seed=scene.seed)


def object_pixels(scene: Scene, intrinsics: Intrinsics = TRUTH_INTRINSICS) -> int:
    """Pixels the object alone (nothing else in the scene) would cover."""
    cam = camera(scene, KinectNoise(enabled=False), intrinsics)
    obj = [cam.model.geom(f"object_{i}").id for i in range(len(scene.obj.parts))]
    return int(np.isin(cam.geom_ids(np.eye(6, dtype=np.uint8)[_OBJECT_GROUP]), obj).sum())


def _twin_in_view(scene: Scene) -> bool:
    """Whether the twin (distractor 0) shows at least half as many pixels as the object alone."""
    cam = camera(scene, KinectNoise(enabled=False), TRUTH_INTRINSICS)
    twin = [cam.model.geom(f"distractor0_{i}").id for i in range(len(scene.obj.parts))]
    return bool(np.isin(cam.geom_ids(), twin).sum() >= 0.5 * object_pixels(scene))


def move_object(cam: SimDepthCamera, T_world_object: np.ndarray) -> None:
    """Put the scene's object (a mocap body) at ``T_world_object`` in the camera's world."""
    cam.data.mocap_pos[0] = T_world_object[:3, 3]
    cam.data.mocap_quat[0] = matrix_to_quaternion(T_world_object[:3, :3])
    mujoco.mj_forward(cam.model, cam.data)


def hidden_fraction(scene: Scene) -> float:
    """Fraction of the object's pixels that something else hides (1 when it is out of view)."""
    cam = camera(scene, KinectNoise(enabled=False), TRUTH_INTRINSICS)
    obj = [cam.model.geom(f"object_{i}").id for i in range(len(scene.obj.parts))]
    alone = object_pixels(scene)
    return 1.0 - float(np.isin(cam.geom_ids(), obj).sum()) / alone if alone else 1.0


def render(scene: Scene, noise: KinectNoise | None = None,
           intrinsics: Intrinsics | None = None) -> DepthFrame:
    """The scene's depth frame (Kinect v1 noise unless ``noise`` says otherwise) with the truth."""
    frame = camera(scene, noise, intrinsics).capture(0.0)
    frame.truth = {"T_world_object": scene.obj.T_world.copy(), "expected": scene.expected}
    return frame


def judge(scene: Scene, status: str, T_camera_object: np.ndarray | None,
          symmetries: np.ndarray) -> dict:
    """Right / false ok of one localization against the scene's truth, with its errors."""
    out = {"status": status, "expected": scene.expected, "position_error_mm": float("nan"),
           "rotation_error_deg": float("nan")}
    close = False
    if T_camera_object is not None:
        T_true = scene.T_camera_object
        out["position_error_mm"] = 1e3 * float(np.linalg.norm(T_camera_object[:3, 3] - T_true[:3, 3]))
        out["rotation_error_deg"] = rotation_error_deg(T_true[:3, :3], T_camera_object[:3, :3], symmetries)
        close = out["position_error_mm"] <= RIGHT_MM and out["rotation_error_deg"] <= RIGHT_DEG
    ambiguous = scene.expected == "ambiguous"
    out["right"] = status == "ambiguous" if ambiguous else status == "ok" and close
    out["false_ok"] = status == "ok" and not (close and not ambiguous)
    return out
