"""Cost of the MCAP log on `coopkin run`'s first carry (camera off): the same carry with logging on
and off, alternated in one run, and the time spent writing the log alone.

Run: .venv/bin/python benchmarks/bench_mcap_logging.py [--repeat 3]
Target: logging adds <= 10 % to the carry's wall time (run_one: simulation, figures, metrics, log).
Results are ratios measured in the same run; absolute times vary with the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from coopkin.experiments.dual_arm import RUNS, run_one
from coopkin.kinematics import ur5_document
from coopkin.logs.carry import write_file


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="carries with and without the log, alternated")
    args = ap.parse_args()
    model = ur5_document()
    walls: dict[bool, list[float]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for on in (k % 2 == 0, k % 2 != 0):
                t = time.perf_counter()
                run_one(model, Path(tmp) / f"{on}{k}", RUNS["path"], mcap=on)
                walls[on].append(time.perf_counter() - t)
        from coopkin.experiments.dual_arm import build
        from coopkin.grasp import GraspParams
        from coopkin.robots.latency import LatencyModel
        from coopkin.spatial import make_transform

        spec, _, team, runner, phases = build(model, RUNS["path"], LatencyModel(), GraspParams())
        log = runner.run(make_transform(p=spec.box_start()), phases)
        names = [m.name for m in team.members]
        t = time.perf_counter()
        path = write_file(Path(tmp) / "alone.mcap", log, names, [m.T_world_base for m in spec.mounts],
                          spec.pad.T_flange_tool())
        alone = time.perf_counter() - t
        size = path.stat().st_size
    on, off = float(np.median(walls[True])), float(np.median(walls[False]))
    result = {"carry_wall_s_log_on": on, "carry_wall_s_log_off": off, "overhead": on / off - 1,
              "log_write_s": alone, "log_share_of_carry": alone / off, "cycles": len(log.t),
              "mcap_bytes": size, "repeat": args.repeat, "target": "overhead <= 0.10"}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
