"""Run the PCL KLD harness (``kld_track``) on a benchmark sequence: frames exchanged as organized
binary PCD files in a temporary directory, initialized from coopkin's global localization of the
first frame (never from the truth), poses and times read back."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np

from coopkin.vision.frames import organized_points, write_organized_pcd
from coopkin.vision.verified import VerifiedLocalizer


def run_pcl(binary: Path, seq: dict, grid: float = 0.01) -> tuple[list, list[float]] | None:
    """Poses (T_camera_object per frame, frame 0 the initialization) and CPU times [ms] of PCL's
    KLD tracker, or None when the localizer finds no pose on the first frame."""
    frames = seq["frames"]
    model = seq["scene"].model()
    first = VerifiedLocalizer(model).localize(frames[0])
    if first.status != "ok":
        return None
    with tempfile.TemporaryDirectory(prefix="coopkin_pcl_") as tmp:
        d = Path(tmp)
        write_organized_pcd(d / "model.pcd", model.points[None])
        np.savetxt(d / "init.txt", first.T_camera_object)
        for k, f in enumerate(frames[1:], 1):
            write_organized_pcd(d / f"f{k:05d}.pcd", organized_points(f.depth, f.intrinsics))
        subprocess.run(
            [
                str(binary),
                str(d / "model.pcd"),
                str(d / "init.txt"),
                str(d),
                str(len(frames)),
                str(d / "out.csv"),
                str(grid),
            ],
            check=True,
            timeout=3600,
        )
        out = np.loadtxt(d / "out.csv", delimiter=",", ndmin=2)
    poses: list = [first.T_camera_object]
    ms = [0.0]
    for row in out:
        poses.append(row[1:17].reshape(4, 4).astype(float))
        ms.append(float(row[17]))
    return poses, ms
