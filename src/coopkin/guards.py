"""Guarded contact from the pads' force/torque sensors: which pads touch their faces, and when the
object's support has taken its weight (the place phase stops lowering there instead of pressing
the object into a support that is not where the model puts it)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .errors import ConfigError


def touching(forces: npt.ArrayLike, threshold: npt.ArrayLike) -> np.ndarray:
    """Which pads [M] sense at least ``threshold`` [N] of normal force."""
    return np.asarray(forces, dtype=float) >= np.asarray(threshold, dtype=float)


def carried_load(wrenches: npt.ArrayLike, R_world_tcp: Sequence[np.ndarray]) -> float:
    """The object's weight the pads carry [N, upwards]: minus the world-z sum of the forces the
    object exerts on the pads (``wrenches`` (M, 6), force first, each in its TCP frame)."""
    w = np.asarray(wrenches, dtype=float)
    return -float(sum((R @ f[:3])[2] for R, f in zip(R_world_tcp, w, strict=True)))


class TouchdownDetector:
    """The support has taken the object when the carried load stays below ``fraction`` of the load
    carried over the first ``reference`` samples for ``periods`` samples in a row."""

    def __init__(self, fraction: float = 0.5, reference: int = 10, periods: int = 3) -> None:
        if not (0 < fraction < 1) or reference < 1 or periods < 1:
            raise ConfigError(f"touchdown needs 0 < fraction < 1 and positive sample counts, got "
                              f"{fraction}, {reference}, {periods}")
        self.fraction, self.reference, self.periods = float(fraction), int(reference), int(periods)
        self._loads: list[float] = []
        #: Samples in a row below :attr:`threshold` so far.
        self.below = 0

    @property
    def reference_load(self) -> float | None:
        """The load [N] carried before the support took it (None until measured)."""
        return float(np.mean(self._loads)) if len(self._loads) >= self.reference else None

    @property
    def threshold(self) -> float | None:
        """The load [N] a sample must stay below to count (None until the reference is measured)."""
        ref = self.reference_load
        return None if ref is None else self.fraction * ref

    def update(self, load: float) -> bool:
        """Feed this period's carried load [N]; True once the support has taken the object."""
        threshold = self.threshold
        if threshold is None:
            self._loads.append(float(load))
            return False
        self.below = self.below + 1 if load < threshold else 0
        return self.below >= self.periods
