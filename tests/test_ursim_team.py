"""Several simulated controllers in one world (coopkin.ursim.team): a failing clock cycle stops every arm."""

from __future__ import annotations

import time

import numpy as np
import pytest

from coopkin.kinematics import ur5
from coopkin.sim.scene import SceneSpec
from coopkin.start_pose import start_configuration
from coopkin.ursim.modes import RuntimeState, SafetyMode
from coopkin.ursim.team import TeamSim

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


def test_a_cycle_that_raises_puts_every_arm_in_a_protective_stop() -> None:
    model = ur5()
    q0 = start_configuration(model)
    with TeamSim(model, SceneSpec(), [q0, q0], ["127.0.0.63", "127.0.0.64"]) as team:
        for c in team.controllers:
            c.submit_program("speedj([0.05, 0, 0, 0, 0, 0], 1.0, 10)\n")
        time.sleep(0.3)
        assert all(np.abs(c.arm.target_qd).max() > 0.01 for c in team.controllers)
        advance = team.world.advance

        def broken() -> None:
            team.world.advance = advance  # fails once, like a bug in one cycle
            raise RuntimeError("injected physics fault")

        team.world.advance = broken
        deadline = time.monotonic() + 5.0
        while team.faults == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        assert team.faults == 1
        for c in team.controllers:
            assert c.safety_mode is SafetyMode.PROTECTIVE_STOP
            assert "injected physics fault" in (c.last_error or "")
            assert c.runtime_state is RuntimeState.STOPPED
            np.testing.assert_array_equal(c.arm.target_qd, np.zeros(6))
