"""Several simulated controllers sharing one physical world: each arm of the cooperative scene gets
its own controller, with its own loopback address and servers, and one clock steps them all and
then the physics, so the arms really touch the same box. The contact force on each pad is reported
as the RTDE output ``actual_TCP_force`` (base frame), as a force/torque sensor would."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..kinematics.model import ArmModel
from ..robots.base import RobotState
from ..robots.sim import SimArm, SimWorld
from ..sim.contacts import ContactProbe
from ..sim.scene import ArmMount, SceneSpec, scene_spec
from ..spatial import make_transform, rot_z
from .controller import SPECS, Controller
from .main import URSim, check_address, start_servers

log = logging.getLogger(__name__)
#: Most arms one world serves (each adds a controller cycle and its contacts to every physics step).
MAX_ARMS = 6


def ring_mounts(n: int, separation: float = 1.5, base_height: float = 0.2) -> tuple[ArmMount, ...]:
    """``n`` arms evenly spaced on a circle of diameter ``separation`` [m] around the box, on pedestals
    of ``base_height`` [m], each seeing the box along its base's -x; for two arms the cell's default
    mounts (arm1 at -x, arm2 at +x)."""
    if not 1 <= n <= MAX_ARMS:
        raise ValueError(f"one world serves 1 to {MAX_ARMS} arms, got {n}")
    r, angles = separation / 2, np.pi + 2 * np.pi * np.arange(n) / n
    return tuple(ArmMount(f"arm{k + 1}", make_transform(rot_z(a), [r * np.cos(a), r * np.sin(a),
                                                                     base_height]))
                 for k, a in enumerate(angles))


class SharedArm(SimArm):
    """A SimArm whose world is stepped by the team clock, not by its own wait_period()."""

    def __init__(self, world: SimWorld, model: ArmModel, prefix: str) -> None:
        super().__init__(world, model, prefix)
        self._state = super().read_state()

    def wait_period(self) -> None:
        """The team clock advances the world once every controller has run its cycle."""

    def read_state(self) -> RobotState:
        """State at the start of the current cycle (the same instant for every arm)."""
        return self._state

    def refresh(self) -> None:
        """Read the state after the world stepped."""
        self._state = super().read_state()


class TeamSim:
    """Controllers for every mount of ``spec``, on ``addresses``; ``close()`` stops everything."""

    def __init__(self, model: ArmModel, spec: SceneSpec, q0: Sequence[np.ndarray], addresses: Sequence[str],
                 version: int = 3, port_offset: int = 0, *, powered: bool = True,
                 programs_dir: Path | None = None) -> None:
        period = SPECS[version].period
        self.spec = spec
        self.world = SimWorld(scene_spec(spec, model), period)
        self.arms: list[SharedArm] = []
        self.sims: list[URSim] = []
        self.controllers: list[Controller] = []
        for mount, q in zip(spec.mounts, q0, strict=True):
            arm = SharedArm(self.world, model, f"{mount.name}_")
            arm.set_configuration(q)
            arm.refresh()
            probe = ContactProbe(self.world.mj_model, f"{mount.name}_pad", ["box_geom"])
            c = Controller(model, q, version, sim_arm=arm, extra_outputs=self._force_output(arm, probe),
                           powered=powered)
            self.arms.append(arm)
            self.controllers.append(c)
        self.period = period
        #: Set by any controller's dashboard ``shutdown``.
        self.shutdown_event = threading.Event()
        self.overruns = 0
        #: Clock cycles that raised; each one put every controller of the team in a protective stop.
        self.faults = 0
        #: Called after every cycle, once the world stepped (its failure is the cycle's).
        self.after_cycle: Callable[[], None] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ursim-team-clock", daemon=True)
        for c in self.controllers:
            c._thread = self._thread
        try:
            for c, address in zip(self.controllers, addresses, strict=True):
                self.sims.append(start_servers(c, check_address(address), port_offset, start_clock=False,
                                               shutdown_event=self.shutdown_event, programs_dir=programs_dir))
        except Exception:
            self.close()
            raise
        self._thread.start()

    def _force_output(self, arm: SharedArm, probe: ContactProbe):
        def outputs() -> dict[str, object]:
            z_tool = arm.read_state().T_base_tcp[:3, 2]
            force = -probe.normal_force(self.world.mj_data) * z_tool
            return {"actual_TCP_force": (*force.tolist(), 0.0, 0.0, 0.0)}

        return outputs

    def _run(self) -> None:
        deadline = time.perf_counter()
        failing = False
        while not self._stop.is_set():
            try:
                for c in self.controllers:
                    c._step()
                self.world.advance()
                for a in self.arms:
                    a.refresh()
                if self.after_cycle is not None:
                    self.after_cycle()
                failing = False
            except Exception as exc:  # any failure stops every arm of the team
                if not failing:
                    log.exception("team clock cycle failed: protective stop on every arm")
                failing = True
                self.faults += 1
                for c in self.controllers:
                    c.protective_stop(f"controller fault: {exc}")
            deadline += self.period
            now = time.perf_counter()
            if now > deadline:
                self.overruns += 1
                deadline = now
            else:
                time.sleep(deadline - now)

    def close(self) -> None:
        """Stop the clock, the servers and the controllers."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for s in self.sims:
            for server in s.servers.values():
                server.close()

    def __enter__(self) -> TeamSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
