"""Ground truth of a simulated carry, one row per control period in preallocated arrays: the box's
pose and velocity, each TCP's pose, each pad's true normal force, the support's, each joint's true
angle and motor torque. It scores a run; nothing in the controller or estimator reads it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from ._contact_kernel import contact_wrenches
from .contacts import ContactForces


@njit(cache=True)
def record_row(n, geom1, geom2, efc_address, dim, frame, pos, friction, efc_force, pyramidal, probe_geom,
               probe_others, probe_site, site_xpos, site_xmat, xpos, xmat, xquat, qpos, qvel, qfrc_actuator,
               qfrc_gravcomp, box, box_v, sites, qadr, vadr, normal, force, torque, local, T_box, quat, v,
               T_tcp, F, support, tau, q):  # pragma: no cover - compiled
    """Row ``n`` of the truth from the current contacts and state (see :class:`TruthRecorder`);
    returns whether the joint state is finite."""
    contact_wrenches(geom1, geom2, efc_address, dim, frame, pos, friction, efc_force, pyramidal, probe_geom,
                     probe_others, probe_site, site_xpos, site_xmat, normal, force, torque, local)
    M = sites.shape[0]
    for r in range(3):
        for c in range(3):
            T_box[n, r, c] = xmat[box, 3 * r + c]
        T_box[n, r, 3] = xpos[box, r]
        T_box[n, 3, r] = 0.0
        v[n, r] = qvel[box_v + r]
    T_box[n, 3, 3] = 1.0
    quat[n] = xquat[box]
    for i in range(M):
        s = sites[i]
        for r in range(3):
            for c in range(3):
                T_tcp[n, i, r, c] = site_xmat[s, 3 * r + c]
            T_tcp[n, i, r, 3] = site_xpos[s, r]
            T_tcp[n, i, 3, r] = 0.0
        T_tcp[n, i, 3, 3] = 1.0
        F[n, i] = normal[i]
        for j in range(qadr.shape[1]):
            q[n, i, j] = qpos[qadr[i, j]]
            tau[n, i, j] = qfrc_actuator[vadr[i, j]] + qfrc_gravcomp[vadr[i, j]]
    support[n] = normal[M]
    return np.isfinite(qpos).all()


class TruthRecorder:
    """Records the truth of arms ``names`` (their pads against ``box_geom``) and of the support
    geoms against the box, once per state of ``world`` (calling it again before the world has moved
    records nothing). Calling it returns ``{"box": pose}`` of the row (what a live view shows)."""

    def __init__(self, world, names: Sequence[str], supports: Sequence[str], capacity: int = 4096) -> None:
        m, self.d, self.world = world.mj_model, world.mj_data, world
        self.names = list(names)
        M = len(self.names)
        self._probes = ContactForces(m, self.d, [*[(f"{a}_pad", ["box_geom"]) for a in self.names],
                                                 ("box_geom", list(supports))])
        box = m.body("box")
        self.box_id = box.id
        self.box_v = int(m.jnt_dofadr[m.body_jntadr[box.id]])
        joints = [[m.joint(f"{a}_joint{j + 1}") for j in range(6)] for a in self.names]
        self.qadr = np.array([[j.qposadr[0] for j in arm] for arm in joints], dtype=np.int64)
        self.vadr = np.array([[j.dofadr[0] for j in arm] for arm in joints], dtype=np.int64)
        self.sites = np.array([m.site(f"{a}_tcp").id for a in self.names], dtype=np.int64)
        self.n = 0
        self._seen: int | None = None
        self._rows: list[dict] | None = None
        self._alloc(capacity, M)

    def _alloc(self, capacity: int, M: int) -> None:
        self.T_box = np.zeros((capacity, 4, 4))
        self.quat = np.zeros((capacity, 4))
        self.v = np.zeros((capacity, 3))
        self.T_tcp = np.zeros((capacity, M, 4, 4))
        self.F = np.zeros((capacity, M))
        self.support = np.zeros(capacity)
        self.tau = np.zeros((capacity, M, 6))
        self.q = np.zeros((capacity, M, 6))
        d, p = self.d, self._probes  # the fixed-size views of mjData and the arrays, bound once
        self._args = (p._pyramidal, p.geoms, p.others, p.sites, d.site_xpos, d.site_xmat, d.xpos, d.xmat,
                      d.xquat, d.qpos, d.qvel, d.qfrc_actuator, d.qfrc_gravcomp, self.box_id, self.box_v,
                      self.sites, self.qadr, self.vadr, p.normal, p.force, p.torque, p.local, self.T_box,
                      self.quat, self.v, self.T_tcp, self.F, self.support, self.tau, self.q)

    def reserve(self, rows: int) -> None:
        """Make room for ``rows`` more rows."""
        need = self.n + rows
        if need <= self.T_box.shape[0]:
            return
        old = {k: getattr(self, k) for k in ("T_box", "quat", "v", "T_tcp", "F", "support", "tau", "q")}
        self._alloc(max(need, 2 * self.T_box.shape[0]), len(self.names))
        for k, a in old.items():
            getattr(self, k)[:self.n] = a[:self.n]

    def record(self, contacts: tuple = ()) -> bool:
        """Record the current state as the next row (once per state of the world); returns whether
        the simulated state is finite. ``contacts``: the current contacts' arrays (geom1, geom2,
        efc_address, dim, frame, pos, friction of ``mjData.contact``, then ``efc_force``), when the
        caller has them."""
        v = self.world.state_version
        if v == self._seen:
            return True
        self._seen = v
        if self.n >= self.T_box.shape[0]:
            self.reserve(1)
        if not contacts:
            c = self.d.contact
            contacts = (c.geom1, c.geom2, c.efc_address, c.dim, c.frame, c.pos, c.friction, self.d.efc_force)
        finite = record_row(self.n, *contacts, *self._args)
        self.n += 1
        return finite

    def mark_recorded(self) -> None:
        """The current state's row is written (by compiled code that records as it steps)."""
        self._seen = self.world.state_version

    def __call__(self) -> dict:
        self.record()
        return {"box": self.T_box[self.n - 1].copy()}

    def rows(self) -> list[dict]:
        """Every row as the dict a carry's observer gives: box and TCP poses (4, 4), true pad forces
        [N], joint torques [N m], support force [N]."""
        if self._rows is None or len(self._rows) != self.n:  # built once per number of rows
            self._rows = [{"box": self.T_box[k], "tcp": list(self.T_tcp[k]),
                           "forces_true": self.F[k].tolist(), "torque": list(self.tau[k]),
                           "support_force": float(self.support[k])} for k in range(self.n)]
        return self._rows

