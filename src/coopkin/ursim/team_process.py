"""A :class:`~coopkin.ursim.team.TeamSim` in a process of its own, as a real cell has its
controllers on their own hardware. In one Python process the controllers' clock, their servers and
the client share one interpreter lock: on a slow or loaded machine a hand-off of a few milliseconds
then leaves the client silent for three cycles and the 3-cycle RTDE watchdog stops the arm, a fault
of the test bench, not of the client. The world's truth after every cycle (the box pose, each TCP
pose, each arm's joint torques) is published in shared memory, for scoring only."""

from __future__ import annotations

import multiprocessing as mp
import queue
import time
from collections.abc import Sequence
from multiprocessing import shared_memory
from types import TracebackType

import numpy as np

from ..errors import CoopkinError
from ..kinematics.model import ArmModel
from ..sim.scene import SceneSpec
from ..spatial import make_transform

#: Floats per published pose (rotation matrix, then position) and per arm's joint torques.
_POSE, _TORQUE = 12, 6


def _size(n_arms: int) -> int:
    """Floats in the shared block: a sequence counter, the box, then per arm its TCP and torques."""
    return 1 + _POSE + n_arms * (_POSE + _TORQUE)


class _Publisher:
    """The child's side of the shared block: writes the world's truth after every cycle."""

    def __init__(self, block: str, team) -> None:
        self.shm = shared_memory.SharedMemory(name=block)
        self.out: np.ndarray | None = np.ndarray((_size(len(team.arms)),), np.float64, self.shm.buf)
        self.team = team
        mj = team.world.mj_model
        self.box = mj.body("box").id
        self.tcps = [mj.site(f"{m.name}_tcp").id for m in team.spec.mounts]

    def __call__(self) -> None:
        out, d = self.out, self.team.world.mj_data
        out[0] += 1  # odd: being written
        out[1:10], out[10:13] = d.xmat[self.box], d.xpos[self.box]
        k = 1 + _POSE
        for site, arm in zip(self.tcps, self.team.arms, strict=True):
            out[k:k + 9], out[k + 9:k + 12] = d.site_xmat[site], d.site_xpos[site]
            out[k + 12:k + 18] = arm.joint_torque()
            k += _POSE + _TORQUE
        out[0] += 1  # even: complete

    def close(self) -> None:
        self.out = None
        self.shm.close()


def _serve(model: ArmModel, spec: SceneSpec, q0: list[np.ndarray], addresses: list[str], version: int,
           port_offset: int, block: str, ready, stop, overruns, errors) -> None:  # pragma: no cover (child)
    from .team import TeamSim

    try:
        team = TeamSim(model, spec, q0, addresses, version, port_offset)
    except Exception as exc:
        errors.put(f"{type(exc).__name__}: {exc}")
        ready.set()
        return
    publish = _Publisher(block, team)
    team.after_cycle = publish
    while publish.out[0] == 0 and team.faults == 0:
        time.sleep(0.001)
    ready.set()
    stop.wait()
    overruns.value = team.overruns
    team.close()
    publish.close()


class TeamProcess:
    """Simulated controllers for every mount of ``spec`` on ``addresses``, served by a child process
    (the arguments as for TeamSim); :meth:`truth` reads the world's latest state, ``close()`` stops
    the child."""

    def __init__(self, model: ArmModel, spec: SceneSpec, q0: Sequence[np.ndarray], addresses: Sequence[str],
                 version: int = 3, port_offset: int = 0, *, start_timeout_s: float = 120.0) -> None:
        ctx = mp.get_context("spawn")
        self._n = len(addresses)
        self._shm = shared_memory.SharedMemory(create=True, size=8 * _size(self._n))
        self._block = np.ndarray((_size(self._n),), np.float64, self._shm.buf)
        self._block[:] = 0.0
        self._stop = ctx.Event()
        self._overruns = ctx.Value("q", -1)
        ready, errors = ctx.Event(), ctx.Queue()
        self._proc = ctx.Process(target=_serve, name="ursim-team", daemon=True,
                                 args=(model, spec, [np.asarray(q, float) for q in q0], list(addresses),
                                       version, port_offset, self._shm.name, ready, self._stop,
                                       self._overruns, errors))
        self._proc.start()
        deadline = time.monotonic() + start_timeout_s
        while not ready.wait(0.1):
            if not self._proc.is_alive() or time.monotonic() > deadline:
                self.close()
                raise CoopkinError(f"the simulated controllers' process did not start within "
                                   f"{start_timeout_s:g} s (exit code {self._proc.exitcode})")
        try:
            message = errors.get_nowait()
        except queue.Empty:
            return
        self.close()
        raise CoopkinError(f"the simulated controllers did not start: {message}")

    def truth(self) -> dict:
        """The world after the latest cycle: ``box`` (T_world_box), ``tcp`` (T_world_tcp per arm) and
        ``torque`` (joint torques [N m] per arm)."""
        deadline = time.monotonic() + 1.0
        while True:
            seq = self._block[0]
            snap = self._block.copy()
            if seq == self._block[0] == snap[0] and int(seq) % 2 == 0:
                break
            if time.monotonic() > deadline:
                raise CoopkinError("the simulated controllers' process stopped in mid-cycle")
        poses = snap[1:].reshape(-1)
        box = make_transform(poses[:9].reshape(3, 3), poses[9:12])
        arms = poses[_POSE:].reshape(self._n, _POSE + _TORQUE)
        return {"box": box, "tcp": [make_transform(a[:9].reshape(3, 3), a[9:12]) for a in arms],
                "torque": [a[12:].copy() for a in arms]}

    @property
    def overruns(self) -> int:
        """Clock cycles that ran late (known once the child has stopped; -1 before)."""
        return int(self._overruns.value)

    def close(self) -> None:
        """Stop the controllers and their servers, then the child; free the shared block."""
        self._stop.set()
        if self._proc.pid is not None:
            self._proc.join(timeout=10.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        if self._shm is not None:
            del self._block
            self._shm.close()
            self._shm.unlink()
            self._shm = None

    def __enter__(self) -> TeamProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
