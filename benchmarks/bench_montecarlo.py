"""Where a Monte Carlo run's time goes: the run's own command in a subprocess while every process on
the machine is sampled (psutil, every 0.5 s), over the trials' window (from the first finished row
in ``trials.partial.jsonl`` until the file is removed: warm-up and figures excluded; so the
window misses about one trial per worker, and a trial's CPU, the workers' CPU over all trials, is
low by as much).

Reported: the run's trials wall and its Ray start-up and warm-up; the trials' own times (their
``trial_wall_s``) against the workers' wall, which leaves what a trial costs outside itself (Ray's
hand-over, the result's trip); the CPU each group of processes took in the window: the Ray workers,
Ray's own processes (GCS, raylet, agents, log monitor...), the command's process, and everything
else on the machine (other jobs: the figure that says the run was loaded).

Run: PYTHONPATH=src .venv/bin/python benchmarks/bench_montecarlo.py [--trials N] [--seed S]
[--workers K] [--out DIR] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from coopkin.robustness.montecarlo import PARTIAL
from coopkin.robustness.results import read_table


def _group(proc: psutil.Process, command: int, ray_pids: set[int]) -> str:
    """Which group a process's CPU counts in."""
    if proc.pid == command:
        return "command"
    if proc.pid in ray_pids:
        name = proc.info["name"] or ""
        return "ray_workers" if name.startswith("ray::") and "Agent" not in name else "ray_system"
    return "other"


def sample(run: subprocess.Popen, partial: Path, period_s: float = 0.5) -> dict:
    """CPU [s] of each group of processes over the trials' window of ``run``, and the window [s]."""
    me = os.getpid()
    start: dict[int, float] = {}
    last: dict[int, tuple[str, float]] = {}
    window = [None, None]
    ray_pids: set[int] = set()  # every process seen under the command (Ray stops before the window ends)
    while run.poll() is None:
        if window[0] is None and partial.is_file() and partial.stat().st_size > 0:
            window[0] = time.monotonic()
        elif window[0] is not None and window[1] is None and not partial.exists():
            window[1] = time.monotonic()
        if window[0] is not None and window[1] is None:
            try:
                ray_pids |= {p.pid for p in psutil.Process(run.pid).children(recursive=True)}
            except psutil.NoSuchProcess:
                break
            for p in psutil.process_iter(["name", "cpu_times"]):
                if p.pid == me or p.info["cpu_times"] is None:
                    continue
                cpu = p.info["cpu_times"].user + p.info["cpu_times"].system
                start.setdefault(p.pid, cpu)
                last[p.pid] = (_group(p, run.pid, ray_pids), cpu)
        time.sleep(period_s)
    cpu = {"ray_workers": 0.0, "ray_system": 0.0, "command": 0.0, "other": 0.0}
    for pid, (group, c) in last.items():
        cpu[group] += c - start[pid]
    end = window[1] or time.monotonic()
    return {"window_s": end - window[0] if window[0] is not None else 0.0,
            **{f"{k}_cpu_s": v for k, v in cpu.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="the run's folder (default: a temporary one)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_montecarlo_"))
    cmd = [sys.executable, "-m", "coopkin", "experiment", "montecarlo", "--trials", str(args.trials),
           "--seed", str(args.seed), "--workers", str(args.workers), "--out", str(out)]
    load0 = os.getloadavg()
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) as run:
        cpu = sample(run, out / PARTIAL)
        printed = run.stdout.read()
    if run.returncode not in (0, 1):
        sys.exit(f"the Monte Carlo failed ({run.returncode}):\n{printed}")
    s = json.loads((out / "summary.json").read_text())
    own = np.array([r["trial_wall_s"] for r in read_table(Path(s["table"]))])
    n, k = len(own), s["workers"]
    res = {"trials": n, "workers": k, "trials_wall_s": s["trials_wall_s"],
           "ray_startup_wall_s": s["ray_startup_wall_s"], "warmup_wall_s": s["warmup_wall_s"],
           "trial_wall_sum_s": float(own.sum()), "trial_wall_median_s": float(np.median(own)),
           "trial_wall_min_s": float(own.min()),
           "outside_trial_per_trial_s": float((k * s["trials_wall_s"] - own.sum()) / n),
           **cpu, "worker_cpu_per_trial_s": cpu["ray_workers_cpu_s"] / n,
           "loadavg_before": load0, "loadavg_after": os.getloadavg()}
    print(printed.strip().splitlines()[-1])
    print(f"{n} trials on {k} workers: {res['trials_wall_s']:.1f} s of trials (start-up "
          f"{res['ray_startup_wall_s']:.1f} s, warm-up {res['warmup_wall_s']:.1f} s); the trials' own times "
          f"sum to {res['trial_wall_sum_s']:.1f} s (median {res['trial_wall_median_s']:.3f}, min "
          f"{res['trial_wall_min_s']:.3f} s): {1e3 * res['outside_trial_per_trial_s']:.1f} ms a trial "
          "outside it")
    print(f"CPU in the trials' window ({cpu['window_s']:.1f} s, {psutil.cpu_count()} cores): Ray workers "
          f"{cpu['ray_workers_cpu_s']:.1f} s ({res['worker_cpu_per_trial_s']:.3f} s a trial), Ray's own "
          f"processes {cpu['ray_system_cpu_s']:.2f} s, the command {cpu['command_cpu_s']:.2f} s, other "
          f"processes {cpu['other_cpu_s']:.1f} s; load average {load0[0]:.2f} before, "
          f"{res['loadavg_after'][0]:.2f} after")
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
