"""The carry's per-period record in preallocated arrays (one row per control period), filled by the
compiled period (:mod:`coopkin.carry_loop`) or row by row by the Python path."""

from __future__ import annotations

import numpy as np

#: Every array of a log row and its shape per row (M arms).
_FIELDS = {"t": (), "p_object_d": (3,), "R_object_d": (3, 3), "T_object_measured": (4, 4),
           "wrenches": ("M", 6), "forces": ("M",), "standoff": ("M",), "e": ("M", 6), "qd_cmd": ("M", 6),
           "q": ("M", 6)}


class CarryLog:
    """Per-period record of the carry: ``t`` [s], ``phase``, the object reference (``p_object_d``,
    ``R_object_d``), the pose the arms measured (``T_object_measured``, empty without one), the sensed
    ``wrenches`` (empty without sensors) and normal ``forces`` [N], each pad's ``standoff`` [m], the
    arms' errors ``e``, commands ``qd_cmd`` and joints ``q``; each attribute is a view of the rows
    written so far. ``phases`` maps each phase to its start time [s]; ``observed`` is the ground
    truth of each row (from ``truth``, a :class:`~coopkin.sim.truth.TruthRecorder`, or the rows an
    observer returned)."""

    def __init__(self, arms: int, squeeze_target: float | tuple = 0.0, capacity: int = 1024) -> None:
        self.M = int(arms)
        self.n = 0
        self.phases: dict[str, float] = {}
        self.stopped = ""
        self.squeeze_target = squeeze_target
        self.truth = None
        self.observed_rows: list[dict] = []
        self.measured = False
        self.sensed = False
        self.arrays: dict[str, np.ndarray] = {}
        self._phase = np.empty(0, dtype="<U16")
        self.reserve(capacity)

    def reserve(self, rows: int) -> None:
        """Make room for ``rows`` more rows (the arrays keep what was written)."""
        need = self.n + rows
        if self._phase.shape[0] >= need:
            return
        size = max(need, 2 * self._phase.shape[0])
        for k, shape in _FIELDS.items():
            a = np.zeros((size, *(self.M if s == "M" else s for s in shape)))
            if k in self.arrays:
                a[:self.n] = self.arrays[k][:self.n]
            self.arrays[k] = a
        phase = np.empty(size, dtype="<U16")
        phase[:self.n] = self._phase[:self.n]
        self._phase = phase

    def __getattr__(self, name: str) -> np.ndarray:
        if name in _FIELDS:
            arrays = self.__dict__["arrays"]
            empty = (name == "T_object_measured" and not self.measured) or (name == "wrenches"
                                                                           and not self.sensed)
            return arrays[name][:0] if empty else arrays[name][:self.n]
        raise AttributeError(name)

    @property
    def phase(self) -> np.ndarray:
        """The phase of each row."""
        return self._phase[:self.n]

    @property
    def observed(self) -> list[dict]:
        """The ground truth of each row (box and TCP poses, true forces...), when one was recorded."""
        return self.truth.rows()[:self.n] if self.truth is not None else self.observed_rows
