"""The carry's compiled period (coopkin.carry_loop) against the Python path it replaces: the same log
and ground truth to the bit (with fixed and jittered transport delays), and the same safety stops
(sensor faults, joint limits, lost contact) with the arms stopped."""

import numpy as np
import pytest

from coopkin.carry_loop import unsupported
from coopkin.experiments import dual_arm
from coopkin.grasp import GraspParams
from coopkin.kinematics import ur5_document
from coopkin.robots.latency import LatencyModel

SHORT = dual_arm.RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0)
FIELDS = ("t", "p_object_d", "R_object_d", "T_object_measured", "wrenches", "forces", "standoff", "e",
          "qd_cmd", "q")


def _carry(python: bool, params: GraspParams | None = None, latency: LatencyModel | None = None,
           inject=None):
    """A short lift, compiled or (with a pass-through observer) in Python; ``inject(runner, world)``
    changes the setup before the run."""
    spec, world, team, runner, phases = dual_arm.build(ur5_document(), SHORT, latency or LatencyModel(),
                                                       params or GraspParams())
    if python:
        inner = runner.observe
        runner.observe = lambda: inner()
    if inject is not None:
        inject(runner, world)
    why = unsupported(runner)
    assert (why != "") == python, why
    T0 = np.eye(4)
    T0[:3, 3] = spec.box_start()
    return runner.run(T0, phases), world, team


def _same_logs(a, b) -> None:
    assert a.n == b.n and a.stopped == b.stopped and a.phases == b.phases
    assert list(a.phase) == list(b.phase)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for k in ("T_box", "v", "T_tcp", "F", "support", "tau", "q"):
        np.testing.assert_array_equal(getattr(a.truth, k)[:a.n], getattr(b.truth, k)[:b.n], err_msg=k)


@pytest.mark.parametrize("latency", [LatencyModel(), LatencyModel(delay_cycles=2, hold_s=0.016),
                                     LatencyModel(delay_cycles=3, jitter_cycles=2, seed=4)],
                         ids=["no delay", "2-cycle delay and hold", "3-cycle delay with jitter"])
def test_the_compiled_period_reproduces_the_python_path_bit_for_bit(latency):
    compiled, _, _ = _carry(False, latency=latency)
    python, _, _ = _carry(True, latency=latency)
    assert not compiled.stopped and "release" in compiled.phases
    _same_logs(compiled, python)


def _still(world, team) -> bool:
    """Every arm's command is zero and its servo reference holds."""
    ctrl = world.mj_data.ctrl
    return all(not np.any(m.robot._cmd) and not np.any(ctrl[m.robot._act]) for m in team.members)


def test_a_lost_contact_stops_both_arms_at_the_same_period_on_both_paths():
    params = GraspParams(lost_fraction=0.99)  # a pad "loses" contact as soon as its force dips below 14.85 N
    compiled, world, team = _carry(False, params)
    python, _, _ = _carry(True, params)
    assert compiled.stopped.startswith("contact lost on arm"), compiled.stopped
    _same_logs(compiled, python)
    assert _still(world, team)


def _frozen(runner, world):
    runner.forces.source.sensors.alpha = 0.0  # the filter never moves: every reading repeats


def _saturating(runner, world):
    runner.forces.limit = 0.5  # [N]: the bias alone passes it


def _at_limit(runner, world):
    arm = runner.team.members[0].robot
    q = world.mj_data.qpos[arm._qadr]
    arm.encoder_offset = np.array([0.0, 0.0, arm.model.limits.q_max[2] - q[2], 0.0, 0.0, 0.0])


@pytest.mark.parametrize(("inject", "words"), [
    (_frozen, ["force sensor of arm1 frozen", "every arm stopped"]),
    (_saturating, ["force sensor of arm", "saturated", "every arm stopped"]),
    (_at_limit, ["protective stop: arm1 joint 3 at", "every arm stopped"]),
], ids=["frozen sensor", "saturated sensor", "joint at its limit"])
def test_the_compiled_period_stops_every_arm_on_a_fault(inject, words):
    compiled, world, team = _carry(False, inject=inject)
    python, _, _ = _carry(True, inject=inject)
    assert all(w in compiled.stopped for w in words), compiled.stopped
    _same_logs(compiled, python)
    assert _still(world, team)


def test_a_jittered_pipes_delays_drawn_at_once_are_the_ones_drawn_one_by_one():
    from coopkin.robots.latency import CommandPipe

    lat = LatencyModel(delay_cycles=3, jitter_cycles=2, seed=7)
    one, many = CommandPipe(lat, 0.008, 6, "arm1"), CommandPipe(lat, 0.008, 6, "arm1")
    singles = [one.draw_delay() for _ in range(257)]
    batches = np.concatenate([many.draw_delays(n) for n in (1, 0, 100, 37, 119)])
    assert singles == batches.tolist() and len(set(singles)) == 3
    assert one._rng.bit_generator.state == many._rng.bit_generator.state


def test_a_touchdown_inside_the_place_phase_ends_it_at_the_same_period_on_both_paths():
    from coopkin.trajectory import Chain, Lift

    def run(python: bool):
        spec, _, _, runner, phases = dual_arm.build(ur5_document(), SHORT, LatencyModel(),
                                                    GraspParams())
        if python:
            inner = runner.observe
            runner.observe = lambda: inner()
        name, place = phases[-1]
        end = place.at(place.duration)
        deeper = Chain((place, Lift(end.p, end.R, -0.004, 0.005)))  # 4 mm into the support: 0.8 s
        T0 = np.eye(4)
        T0[:3, 3] = spec.box_start()
        return runner.run(T0, [*phases[:-1], (name, deeper)]), runner, deeper

    compiled, runner, deeper = run(False)
    python, _, _ = run(True)
    _same_logs(compiled, python)
    placed = np.sum(np.asarray(compiled.phase[:compiled.n]) == "place")
    assert not compiled.stopped and placed < round(deeper.duration / runner.team.period)
