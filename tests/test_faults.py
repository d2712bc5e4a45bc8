"""Fault injection on the simulated two-arm carry: each scenario's outcome, time to stop, and that no
arm is left moving and no joint limit is exceeded."""

import numpy as np
import pytest

from coopkin.experiments import dual_arm
from coopkin.experiments.dual_arm import RunSpec
from coopkin.grasp import GraspParams
from coopkin.kinematics import ur5_document
from coopkin.robots.latency import LatencyModel
from coopkin.ur.client import ConnectionLost

SHORT = RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0)
#: The fault is injected this many periods into the lift (mid-carry, the box held and moving).
FAULT_AT = 30
STILL = 0.01  # rad/s


class Carry:
    """A short carry with a hook that injects a fault mid-lift; records the true joint speeds and pad
    forces of every period, before and after the fault (the world runs on 2 s after the stop)."""

    def __init__(self, inject):
        self.model = ur5_document()
        self.spec, self.world, self.team, self.runner, self.phases = dual_arm.build(
            self.model, SHORT, LatencyModel(), GraspParams())
        mj, self.d = self.world.mj_model, self.world.mj_data
        joints = [[mj.joint(f"{a}_joint{j + 1}") for j in range(6)] for a in ("arm1", "arm2")]
        self.vadr = np.array([[j.dofadr[0] for j in arm] for arm in joints])
        self.qadr = np.array([[j.qposadr[0] for j in arm] for arm in joints])
        self.box = mj.body("box").id
        self.pads = [mj.geom(f"{a}_pad").id for a in ("arm1", "arm2")]
        self.qd, self.t, self.fault_t, self.carry_k = [], [], None, 0
        observe = self.runner.observe

        def hook():
            out = observe()
            self._sample()
            if len(self.runner.log.phase) and self.runner.log.phase[-1] == "carry":
                self.carry_k += 1
                if self.carry_k == FAULT_AT:
                    self.fault_t = self.world.time
                    self.box_at_fault = self.d.xpos[self.box].copy()
                    inject(self)
            return out

        self.runner.observe = hook

    def _sample(self):
        self.qd.append(np.abs(self.d.qvel[self.vadr]).max(axis=1))
        self.t.append(self.world.time)

    def run(self):
        T0 = np.eye(4)
        T0[:3, 3] = self.spec.box_start()
        self.log = self.runner.run(T0, self.phases)
        self.t_stop = self.world.time
        for _ in range(int(2.0 / self.world.period)):
            self.world.advance()
            self._sample()
        return self

    def cycles_to_still(self, since: float | None = None) -> int:
        """Control periods from the fault (or ``since``) until both arms stay below 0.01 rad/s."""
        t0 = self.fault_t if since is None else since
        qd, t = np.array(self.qd), np.array(self.t)
        moving = np.flatnonzero((t > t0 + 1e-9) & (qd.max(axis=1) >= STILL))
        last = t[moving[-1]] if moving.size else t0
        return round((last - t0) / self.world.period) + 1

    def box_between_pads(self) -> bool:
        p = self.d.xpos[self.box]
        x1, x2 = (self.d.geom_xpos[g][0] for g in self.pads)
        return bool(min(x1, x2) < p[0] < max(x1, x2) and abs(p[2] - self.box_at_fault[2]) < 0.005)

    def within_limits(self) -> bool:
        lim = self.model.limits
        q = self.d.qpos[self.qadr]
        return bool(np.all((q >= lim.q_min) & (q <= lim.q_max)))


def _forces(c):
    from coopkin.sim.contacts import ContactProbe

    return [ContactProbe(c.world.mj_model, f"{a}_pad", ["box_geom"]).normal_force(c.d)
            for a in ("arm1", "arm2")]


def test_dropped_command_link_stops_both_arms_and_keeps_the_squeeze():
    def drop(c):
        arm2 = c.team.members[1].robot
        arm2._send_velocity = lambda qd: None  # commands no longer reach it; its watchdog acts

        def no_state():
            raise ConnectionLost("arm2: no state received for one period (link dropped)")
        arm2.read_state = no_state
        arm2.stop = no_state

    c = Carry(drop).run()
    assert "arm2" in c.log.stopped and "link dropped" in c.log.stopped
    # arm1 stopped by the team, arm2 by its watchdog (3 periods), then one period to come to rest with
    # the pad tool's 0.25 kg at the flange
    assert c.cycles_to_still() <= 4, c.cycles_to_still()
    F = _forces(c)
    assert min(F) > 10.0, F  # the servos hold the squeeze 2 s after the fault
    assert c.box_between_pads() and c.within_limits()


def _stopped_by(c, words, since_stop=False):
    assert all(w in c.log.stopped for w in words), c.log.stopped
    since = c.t_stop - c.world.period if since_stop else None
    assert c.cycles_to_still(since) <= 3, c.cycles_to_still(since)
    assert c.box_between_pads() and c.within_limits()


@pytest.mark.parametrize("fault", ["frozen", "saturated"])
def test_force_sensor_fault_is_detected_within_0_1_s_and_stops_both_arms(fault):
    def inject(c):
        monitor = c.runner.forces
        source = monitor.source
        held = np.asarray(source(), float)

        def broken():
            source()  # the sensor keeps sampling; what it reports is broken
            return held.copy() if fault == "frozen" else np.array([held[0], 310.0])
        monitor.source = broken

    c = Carry(inject).run()
    _stopped_by(c, [f"force sensor of arm{1 if fault == 'frozen' else 2} {fault}", "every arm stopped"],
                since_stop=True)
    assert c.t_stop - c.fault_t <= 0.1


def test_joint_at_its_limit_is_a_protective_stop_on_both_arms():
    def inject(c):
        arm1 = c.team.members[0].robot
        read = arm1.read_state

        def at_limit():
            s = read()
            q = s.q.copy()
            q[2] = c.model.limits.q_max[2]
            return type(s)(s.t, q, s.qd, s.T_base_tcp)
        arm1.read_state = at_limit

    c = Carry(inject).run()
    _stopped_by(c, ["protective stop: arm1 joint 3 at", "every arm stopped"])


def test_a_controller_step_that_raises_stops_every_arm():
    def inject(c):
        def broken(*a, **k):
            raise RuntimeError("injected controller fault")
        c.team.coop.step = broken

    c = Carry(inject)
    with pytest.raises(RuntimeError, match="injected controller fault"):
        c.run()
    for _ in range(int(2.0 / c.world.period)):  # the world runs on: nothing may still be moving
        c.world.advance()
        c._sample()
    assert c.cycles_to_still() <= 3, c.cycles_to_still()
    assert c.box_between_pads() and c.within_limits()


def test_camera_dark_or_garbage_for_2_s_is_lost_within_3_frames_and_recovers():
    """The tracker alone (the carry's control never reads the camera unless fused): a box on the
    table seen at 30 Hz, then 2 s of dark frames, 2 s of random depth, then the scene again."""
    import mujoco

    from coopkin.sim.scene import SceneSpec, scene_xml
    from coopkin.spatial import make_transform, matrix_to_quaternion
    from coopkin.vision.camera import DepthFrame, look_at
    from coopkin.vision.localize import Localizer
    from coopkin.vision.model import box_model
    from coopkin.vision.sim_camera import SimDepthCamera
    from coopkin.vision.tracker import ParticleTracker

    spec = SceneSpec()
    mj = mujoco.MjModel.from_xml_string(scene_xml(spec, ur5_document().with_tool(spec.pad.T_flange_tool())))
    d = mujoco.MjData(mj)
    for a in ("arm1", "arm2"):  # arms parked out of view
        for j, q in enumerate([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]):
            d.qpos[mj.joint(f"{a}_joint{j + 1}").qposadr[0]] = q
    T = make_transform(p=[0.0, 0.0, 0.1])
    d.qpos[0:3], d.qpos[3:7] = T[:3, 3], matrix_to_quaternion(T[:3, :3])
    mujoco.mj_forward(mj, d)
    cam = SimDepthCamera(mj, d, look_at([1.2, -0.9, 0.9], [0.0, 0.0, 0.1]), seed=3)
    cube = box_model(spec.box.size)
    loc = Localizer(cube)
    trk = ParticleTracker(cube, loc)
    frame = cam.capture(0.0)
    trk.initialize(loc.localize(frame).T_camera_object, 0.0)
    rng = np.random.default_rng(0)
    K = frame.intrinsics
    for kind in ("dark", "garbage"):
        statuses = []
        t0 = 2.5 * (kind == "garbage")
        for k in range(3):  # tracking before the fault
            statuses.append(trk.update(cam.capture(t0 + k / 30)).status)
        assert statuses == ["tracking"] * 3
        bad = []
        for k in range(3, 3 + 60):  # 2 s of broken frames at 30 Hz
            depth = (np.full((K.height, K.width), np.nan, np.float32) if kind == "dark"
                     else rng.uniform(0.5, 4.0, (K.height, K.width)).astype(np.float32))
            res = trk.update(DepthFrame(t0 + k / 30, depth, K, frame.T_world_camera))
            bad.append(res.status)
            if kind == "garbage" and bad.count("lost") >= 2:
                break  # lost and still lost on the next frame (each relocalization on noise is costly)
        assert "lost" in bad[:3], (kind, bad[:5])
        assert all(s == "lost" for s in bad[bad.index("lost"):]), (kind, bad)
        back = [trk.update(cam.capture(t0 + (70 + k) / 30)).status for k in range(2)]
        assert back[0] == "relocalized" and back[1] == "tracking", (kind, back)
