"""Replay a run's MCAP log in the browser: the cell rebuilt from the log's ``scene.xml``, the arms
from /<arm>/joint_states, the box from /object/pose/measured, the camera's frustum from /tf_static
(``world -> camera``) and its depth cloud from /camera/depth/points, with play/pause and a time
slider."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ..errors import ConfigError
from ..logs.mcap_log import UR_JOINTS
from .live import pad_forces
from .server import SceneViewer

log = logging.getLogger(__name__)


def _T(pose) -> np.ndarray:
    return _Tq(pose.position, pose.orientation)


def _Tq(p, o) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix()
    T[:3, 3] = p.x, p.y, p.z
    return T


def _points(msg) -> np.ndarray:
    """The x, y, z of a sensor_msgs/PointCloud2 (float32 fields) as (N, 3)."""
    offsets = {f.name: f.offset for f in msg.fields}
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    cols = [raw[:, offsets[a]:offsets[a] + 4].copy().view("<f4")[:, 0] for a in "xyz"]
    return np.stack(cols, axis=1).astype(float)


@dataclass
class Recording:
    """A run's log resampled to ``fps``: times [s], joint positions per arm, object poses by kind,
    pad normal forces per arm [N] and the phase names at each frame."""

    xml: str
    arms: list[str]
    t: np.ndarray
    q: dict[str, np.ndarray]
    poses: dict[str, np.ndarray]
    forces: dict[str, np.ndarray]
    phase: list[str] = field(default_factory=list)
    T_world_camera: np.ndarray | None = None
    clouds: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, world points)

    def cloud_index(self, k: int) -> int:
        """Index of the last cloud taken at or before frame ``k`` (-1: none yet)."""
        times = [t for t, _ in self.clouds]
        return int(np.searchsorted(times, self.t[k] + 1e-9, side="right")) - 1

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0


#: How the resampled series are read from their messages, by topic kind (decoded only for the frames).
_SERIES = {"/joint_states": lambda msg: np.array(msg.position), "/wrench": lambda msg: -msg.wrench.force.z,
           "/object/pose/": lambda msg: _T(msg.pose)}


def _series_kind(topic: str) -> str | None:
    return next((k for k in _SERIES if (topic.startswith(k) if k.endswith("/") else topic.endswith(k))), None)


def load(path: str | Path, fps: float = 30.0) -> Recording:
    """Read ``path`` (a coopkin run.mcap) into a :class:`Recording` of frames ``1/fps`` s apart (a
    series' messages decoded only where a frame reads them)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"log file {path} does not exist")
    series: dict[str, list] = {}  # topic: [(t, decode, raw message)] in time order
    phases: list[tuple[float, str]] = []
    xml = None
    T_world_camera = None
    clouds: list[tuple[float, np.ndarray]] = []
    decoders: dict[int, object] = {}
    factory = DecoderFactory()
    with path.open("rb") as f:
        try:
            reader = make_reader(f)
            for att in reader.iter_attachments():
                if att.name == "scene.xml":
                    xml = att.data.decode()
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                topic, t = channel.topic, message.log_time * 1e-9
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                decode = decoders[channel.id]
                if _series_kind(topic) is not None:
                    series.setdefault(topic, []).append((t, decode, message.data))
                elif topic == "/rosout":
                    msg = decode(message.data)
                    if msg.msg.startswith("phase "):
                        phases.append((t, msg.msg.removeprefix("phase ")))
                elif topic == "/tf_static":
                    for tf in decode(message.data).transforms:
                        if (tf.header.frame_id, tf.child_frame_id) == ("world", "camera"):
                            T_world_camera = _Tq(tf.transform.translation, tf.transform.rotation)
                elif topic == "/camera/depth/points":
                    clouds.append((t, _points(decode(message.data))))
            for rows in series.values():
                rows.sort(key=lambda row: row[0])
        except Exception as exc:  # the mcap reader raises several types on a damaged file
            raise ConfigError(f"{path} is not a readable MCAP log: {exc}") from exc
    if xml is None:
        raise ConfigError(f"{path} has no scene.xml attachment (not a coopkin carry log)")
    arms = sorted(k.split("/")[1] for k in series if k.endswith("/joint_states"))
    if not arms:
        raise ConfigError(f"{path} has no /<arm>/joint_states messages")
    t_all = np.array([t for t, _, _ in series[f"/{arms[0]}/joint_states"]])
    frames = np.arange(t_all[0], t_all[-1] + 1e-9, 1.0 / fps)

    def resample(topic: str) -> np.ndarray | None:
        if topic not in series:
            return None
        rows, value = series[topic], _SERIES[_series_kind(topic)]
        ts = np.array([t for t, _, _ in rows])
        idx = np.clip(np.searchsorted(ts, frames, side="right") - 1, 0, len(ts) - 1)
        values = {i: value(rows[i][1](rows[i][2])) for i in np.unique(idx)}
        return np.array([values[i] for i in idx])

    starts = sorted(phases)
    names = [next((n for s, n in reversed(starts) if s <= t + 1e-9), "") for t in frames]
    poses = {k: v for k in ("desired", "measured", "estimated")
             if (v := resample(f"/object/pose/{k}")) is not None}
    if clouds and T_world_camera is None:
        raise ConfigError(f"{path} has depth clouds but no world -> camera transform on /tf_static")
    if T_world_camera is not None:
        R, p = T_world_camera[:3, :3], T_world_camera[:3, 3]
        clouds = [(t, pts @ R.T + p) for t, pts in sorted(clouds, key=lambda c: c[0])]
    return Recording(xml, arms, frames, {a: resample(f"/{a}/joint_states") for a in arms}, poses,
                     {a: v for a in arms if (v := resample(f"/{a}/wrench")) is not None}, names,
                     T_world_camera, clouds)


def apply_frame(model: mujoco.MjModel, data: mujoco.MjData, rec: Recording, k: int) -> None:
    """Put ``data`` in the state of frame ``k`` (arms' joints, the box's measured pose) and compute
    its kinematics."""
    for a in rec.arms:
        data.qpos[[model.joint(f"{a}_joint{j + 1}").qposadr[0] for j in range(len(UR_JOINTS))]] = rec.q[a][k]
    if "measured" in rec.poses:
        from scipy.spatial.transform import Rotation

        adr = model.joint("box_free").qposadr[0]
        T = rec.poses["measured"][k]
        data.qpos[adr:adr + 3] = T[:3, 3]
        data.qpos[adr + 3:adr + 7] = Rotation.from_matrix(T[:3, :3]).as_quat()[[3, 0, 1, 2]]
    mujoco.mj_kinematics(model, data)


class Player:
    """Plays a :class:`Recording` on a :class:`SceneViewer` with play/pause, a time slider and a
    speed control, looping, until :meth:`stop`."""

    def __init__(self, rec: Recording, viewer: SceneViewer | None = None, **viewer_kw) -> None:
        self.rec = rec
        self.model = mujoco.MjModel.from_xml_string(rec.xml)
        self.data = mujoco.MjData(self.model)
        self.viewer = viewer or SceneViewer(self.model, rec.arms, T_world_camera=rec.T_world_camera,
                                            **viewer_kw)
        self._cloud = -1
        gui = self.viewer.gui
        self.playing = gui.add_checkbox("play", initial_value=True)
        t0, t1 = float(rec.t[0]), float(max(rec.t[-1], rec.t[0] + 1e-3))
        self.slider = gui.add_slider("time [s]", min=t0, max=t1, step=1e-3, initial_value=t0)
        self.speed = gui.add_slider("speed [x real time]", min=0.1, max=10.0, step=0.1, initial_value=1.0)
        self._stop = threading.Event()
        self._k = 0

        @self.slider.on_update
        def _(_event) -> None:
            self._k = int(np.clip(np.searchsorted(rec.t, self.slider.value), 0, len(rec.t) - 1))
            if not self.playing.value:
                self.show(self._k)

    def show(self, k: int) -> None:
        """Frame ``k`` of the recording."""
        rec = self.rec
        apply_frame(self.model, self.data, rec, k)
        forces = pad_forces(self.model, self.data, list(rec.forces), [rec.forces[a][k] for a in rec.forces])
        c = rec.cloud_index(k) if rec.clouds else -1
        cloud = rec.clouds[c][1] if c >= 0 and c != self._cloud else None
        self._cloud = c
        self.viewer.show(float(rec.t[k]), self.data, phase=rec.phase[k] if rec.phase else "",
                         poses={kind: v[k] for kind, v in rec.poses.items()}, forces=forces, cloud=cloud)

    def run(self, duration: float | None = None) -> None:
        """Play (blocking) until :meth:`stop`, Ctrl-C or ``duration`` seconds of wall time."""
        end = time.monotonic() + duration if duration else float("inf")
        rec = self.rec
        dt = float(rec.t[1] - rec.t[0]) if len(rec.t) > 1 else 1.0 / 30
        while not self._stop.is_set() and time.monotonic() < end:
            tick = time.monotonic()
            if self.playing.value:
                self.show(self._k)
                self._k = (self._k + 1) % len(rec.t)
                self.slider.value = float(rec.t[self._k])
            time.sleep(max(0.0, dt / self.speed.value - (time.monotonic() - tick)))

    def stop(self) -> None:
        self._stop.set()
