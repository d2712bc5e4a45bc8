"""Speed of the two-arm carry against its physics-only ceiling, the whole Monte Carlo trial, and what
each MuJoCo option costs and buys.

1. The carry loop (the document's cell and path, cooperative task space, pad sensors; up to 100
   periods with their physics in one compiled call, :mod:`coopkin.carry_loop`) is run; the same
   actuator commands (each arm's logged command, which its servos ran: no transport delay here) are
   then replayed from the
   same initial state through ``mj_step`` alone. Both run in this process, back to back, so their ratio
   holds on a loaded machine; absolute times do not. Wall and CPU time (``process_time``: this
   process's own, much less sensitive to other load on the machine) are both reported.
2. Whole trials (scene build, pre-motion checks, carry, metrics; no figures): nominal and perturbed.
3. MuJoCo options (timestep, no-slip iterations, solver) of the simulated world: physics cost per
   step (replay) and, from a full carry with each option, the pads' slip on the box, the pad force
   error against the squeeze target, and what the option gives away against the finest physics
   (0.5 ms, 10 no-slip iterations): the RMS pad-force difference and the largest box-to-pad offset
   difference over the carry.

Run: PYTHONPATH=src .venv/bin/python benchmarks/bench_carry.py [--quick] [--no-options] [--repeat N]
[--json OUT.json]; ``--repeat``: how many carries (and whole trials of each kind) are timed, the median
reported with every run.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

import mujoco
import numpy as np

from coopkin.carry_loop import unsupported
from coopkin.experiments import dual_arm
from coopkin.grasp import GraspParams
from coopkin.kinematics import ur5_document
from coopkin.robots.latency import LatencyModel
from coopkin.robustness import Spread, TrialSetup, trial
from coopkin.robustness.montecarlo import plan_one


def carry_and_replay(physics: dict | None, run: dual_arm.RunSpec) -> dict:
    """Carry with recorded commands, then the physics-only replay of the same commands. ``physics``
    sets the simulated world's MuJoCo options: ``timestep`` [s] and ``noslip_iterations`` (of the
    scene) and ``solver`` (mjtSolver); the controller is the same in every case."""
    physics = dict(physics or {})
    solver = physics.pop("solver", None)
    model = ur5_document()
    truth = None
    if physics:  # the world simulates the cell's own scene with other MuJoCo options
        truth = replace(dual_arm.build(model, run, LatencyModel(), GraspParams())[0], **physics)
    spec_, world, _, runner, phases = dual_arm.build(model, run, LatencyModel(), GraspParams(), truth=truth)
    mj, d = world.mj_model, world.mj_data
    if solver is not None:
        mj.opt.solver = solver
    options = {"timestep_s": float(mj.opt.timestep), "noslip_iterations": int(mj.opt.noslip_iterations),
               "solver": mujoco.mjtSolver(mj.opt.solver).name}
    state0 = np.empty(mujoco.mj_stateSize(mj, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(mj, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    T0 = np.eye(4)
    T0[:3, 3] = spec_.box_start()
    compiled = not unsupported(runner)
    t, c = time.perf_counter(), time.process_time()
    log = runner.run(T0, phases)
    loop_s, loop_cpu = time.perf_counter() - t, time.process_time() - c
    mujoco.mj_setState(mj, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    # the actuator commands of every period: with no transport delay or hold each arm's servos run
    # its logged command (the same values the loop wrote into d.ctrl)
    acts = np.array([m.robot._act for m in runner.team.members])
    ctrls = np.zeros((log.n, mj.nu))
    ctrls[:, acts] = log.qd_cmd
    t, c = time.perf_counter(), time.process_time()
    for u in ctrls:
        d.ctrl[:] = u
        mujoco.mj_step(mj, d, nstep=world.substeps)
    physics_s, physics_cpu = time.perf_counter() - t, time.process_time() - c
    phase = np.asarray(log.phase)
    held = np.isin(phase, ("lift-off", "carry", "place"))
    carry = phase == "carry"
    # the truth the runner's observer records each period (the carry's own log, nothing added)
    F = np.array([o["forces_true"] for o in log.observed])
    box = np.array([o["box"][:3, 3] for o in log.observed])
    rel_all = box[:, None, :] - np.array([[T[:3, 3] for T in o["tcp"]] for o in log.observed])
    rel = rel_all[held]
    steps = len(ctrls) * world.substeps
    target = GraspParams().squeeze_force
    return {**options, "compiled_period": compiled, "stopped": log.stopped,
            "simulated_s": len(ctrls) * world.period,
            "loop_wall_s": loop_s,
            "physics_only_wall_s": physics_s, "physics_share_of_loop": physics_s / loop_s,
            "loop_cpu_s": loop_cpu, "physics_only_cpu_s": physics_cpu,
            "physics_share_of_loop_cpu": physics_cpu / loop_cpu,
            "physics_us_per_step": 1e6 * physics_s / steps, "physics_steps": steps,
            "physics_us_per_period": 1e6 * physics_s / len(ctrls),
            "physics_cpu_us_per_step": 1e6 * physics_cpu / steps,
            "slip_peak_mm": float(1e3 * np.linalg.norm(rel - rel[0], axis=2).max()),
            "squeeze_error_rms_n": float(np.sqrt(np.mean((F[carry] - target) ** 2))),
            "squeeze_error_p99_n": float(np.percentile(np.abs(F[carry] - target), 99)),
            "_F": F, "_rel": rel_all, "_phase": phase}


def against_reference(o: dict, ref: dict) -> dict:
    """What an option's physics gives away against the finest one, period by period over the carry
    while both hold the box: the RMS difference of the true pad forces [N] and the largest
    difference of the box-to-pad offsets [mm]."""
    n = min(len(o["_phase"]), len(ref["_phase"]))
    both = np.isin(o["_phase"][:n], ("carry",)) & (o["_phase"][:n] == ref["_phase"][:n])
    dF = o["_F"][:n][both] - ref["_F"][:n][both]
    dr = np.linalg.norm(o["_rel"][:n][both] - ref["_rel"][:n][both], axis=2)
    return {"force_vs_reference_rms_n": float(np.sqrt(np.mean(dF ** 2))),
            "offset_vs_reference_peak_mm": float(1e3 * dr.max())}


def trials(n: int) -> dict:
    """Whole-trial wall and CPU times [s], nominal and perturbed (median of ``n``)."""
    out = {}
    for name, spread in (("nominal", Spread.none()), ("perturbed", Spread())):
        walls, cpus = [], []
        for k in range(n):
            c = time.process_time()
            row = trial(*plan_one(TrialSetup(), spread, 1, k))
            cpus.append(time.process_time() - c)
            walls.append(row["trial_wall_s"])
        out[name] = {"median_wall_s": float(np.median(walls)), "all_wall_s": walls,
                     "median_cpu_s": float(np.median(cpus)), "all_cpu_s": cpus, "last_status": row["status"]}
    return out


#: The MuJoCo options compared: the scene's default, each option changed alone, and the reference
#: (finest) physics the others are scored against.
OPTIONS = {
    "default: timestep 2 ms, noslip 2, Newton": {},
    "noslip 0": {"noslip_iterations": 0},
    "noslip 5": {"noslip_iterations": 5},
    "timestep 1 ms": {"timestep": 0.001},
    "solver CG": {"solver": int(mujoco.mjtSolver.mjSOL_CG)},
    "solver PGS": {"solver": int(mujoco.mjtSolver.mjSOL_PGS)},
    "reference: timestep 0.5 ms, noslip 10": {"timestep": 0.0005, "noslip_iterations": 10},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the short 3 cm lift instead of the full path")
    ap.add_argument("--no-options", action="store_true", help="skip the MuJoCo options table")
    ap.add_argument("--repeat", type=int, default=3, help="timed carries and trials of each kind (median)")
    ap.add_argument("--json", default=None, help="write the results here")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    run = dual_arm.RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0) if args.quick else dual_arm.RUNS["path"]
    carry_and_replay(None, dual_arm.RunSpec("warm", "warm-up", 0.0, 0.01, 0.0))  # compile, import
    res = {"machine": f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start (shared)"}
    carries = []
    for _ in range(args.repeat):
        c = carry_and_replay(None, run)
        carries.append({k: v for k, v in c.items() if not k.startswith("_")})
        print(f"carry loop {c['loop_wall_s']:.2f} s for {c['simulated_s']:.1f} s simulated; the same "
              f"commands "
              f"through mj_step alone {c['physics_only_wall_s']:.2f} s: the loop runs at "
              f"{100 * c['physics_share_of_loop']:.0f} % of its physics-only ceiling "
              f"({c['physics_us_per_step']:.1f} us per physics step); in CPU time (this process only) "
              f"{c['loop_cpu_s']:.2f} s vs {c['physics_only_cpu_s']:.2f} s: "
              f"{100 * c['physics_share_of_loop_cpu']:.0f} %")
    res["carry"] = c
    res["carries"] = carries
    for key, what in (("physics_share_of_loop", "wall"), ("physics_share_of_loop_cpu", "CPU")):
        shares = [100 * r[key] for r in carries]
        print(f"physics-only ceiling share, {what}: median {np.median(shares):.0f} % of "
              f"{' / '.join(f'{x:.0f}' for x in shares)} %")
    res["trials"] = trials(args.repeat)
    for name, t in res["trials"].items():
        print(f"whole trial ({name}): median {t['median_wall_s']:.2f} s wall "
              f"({' / '.join(f'{x:.2f}' for x in t['all_wall_s'])}), {t['median_cpu_s']:.2f} s CPU "
              f"({' / '.join(f'{x:.2f}' for x in t['all_cpu_s'])})")
    res["options"] = {}
    if not args.no_options:
        runs = {name: carry_and_replay(o, run) for name, o in OPTIONS.items()}
        ref = runs[next(reversed(OPTIONS))]
        print(f"{'option':40s} {'us/step':>8s} {'cpu us/step':>11s} {'us/period':>9s} {'slip mm':>8s} "
              f"{'F-15N rms':>9s} {'F-ref rms':>9s} {'off-ref mm':>10s} stopped")
        for name, o in runs.items():
            o.update(against_reference(o, ref))
            print(f"{name:40s} {o['physics_us_per_step']:8.1f} {o['physics_cpu_us_per_step']:11.1f} "
                  f"{o['physics_us_per_period']:9.1f} "
                  f"{o['slip_peak_mm']:8.3f} {o['squeeze_error_rms_n']:9.3f} "
                  f"{o['force_vs_reference_rms_n']:9.3f} {o['offset_vs_reference_peak_mm']:10.3f} "
                  f"{o['stopped'][:40]}")
        res["options"] = runs
    res["load_average_end"] = os.getloadavg()[0]
    if args.json:
        strip = carries[-1]
        opts = {n: {k: v for k, v in o.items() if not k.startswith("_")} for n, o in res["options"].items()}
        with open(args.json, "w") as f:
            json.dump({**res, "carry": strip, "options": opts}, f, indent=2, default=str)


if __name__ == "__main__":
    main()
