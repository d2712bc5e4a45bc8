"""Depth-camera simulation, point-cloud pipeline, global localization, particle-filter tracking and
hand-eye calibration for the carried object."""

import numba as _numba

# The camera's per-pixel kernels run rows in parallel; numba's own workqueue layer is fork-safe (Ray
# and multiprocessing fork workers) and needs no TBB or OpenMP runtime. NUMBA_THREADING_LAYER wins.
if _numba.config.THREADING_LAYER == "default":
    _numba.config.THREADING_LAYER = "workqueue"
