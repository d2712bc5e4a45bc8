"""MuJoCo's step and contacts reached from compiled code (coopkin.sim.native) agree with the bindings."""

import mujoco
import numpy as np

from coopkin.sim import native

SCENE = ('<mujoco><worldbody><geom type="plane" size="1 1 .1"/><body pos="0.01 0 .2"><freejoint/>'
         '<geom type="box" size=".05 .04 .03" euler="5 3 0"/></body></worldbody></mujoco>')


def test_layout_found_on_the_installed_mujoco():
    assert native.layout() is not None


def test_native_step_and_contacts_match_the_bindings():
    m = mujoco.MjModel.from_xml_string(SCENE)
    a, b = mujoco.MjData(m), mujoco.MjData(m)
    offsets = native.layout()
    for _ in range(60):  # falls, lands, settles: the contact count changes on the way
        mujoco.mj_step(m, a, nstep=3)
        native.step(m._address, b._address, 3)
        assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
        c = a.contact
        mine = native.contacts(b._address, offsets)
        theirs = (c.geom1, c.geom2, c.efc_address, c.dim, c.frame, c.pos, c.friction, a.efc_force)
        for x, y in zip(mine, theirs, strict=True):
            assert x.shape == y.shape and np.array_equal(x, y)
    assert a.ncon > 0
