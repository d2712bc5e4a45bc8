"""Options and entry of ``coopkin experiment montecarlo`` and what ``coopkin sweep`` shares with it
(Ray, the table format, the perturbation spread)."""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import fields, replace
from pathlib import Path

from ._common import EXIT_OK, EXIT_TARGET_MISSED, refuse

log = logging.getLogger(__name__)
HELP = "Monte Carlo of the carry: many trials, each in a seeded perturbed world (on Ray)"


def add_ray(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--ray-address``, ``--format``, ``--run``, ``--seed``, ``--spread`` (with
    :func:`coopkin.cli._common.add_cell`'s ``--cell`` and ``--arm``, see :func:`setup_from`)."""
    from ..experiments.dual_arm import RUNS
    from ..robustness.results import FORMATS

    parser.add_argument("--workers", type=int, default=None,
                        help="trials at once (default: every CPU of the local instance or cluster)")
    parser.add_argument("--ray-address", default=None,
                        help="HOST:PORT of an existing Ray cluster's GCS (default: start a local Ray "
                             "instance on 127.0.0.1, dashboard off)")
    parser.add_argument("--format", default="parquet", choices=FORMATS, help="table format")
    parser.add_argument("--run", default=None, choices=sorted(RUNS),
                        help="which of the document's carries (default: path; not with --cell, whose own "
                             "path runs)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbations and sensor noise")
    parser.add_argument("--spread", action="append", default=[], metavar="KEY=VALUE",
                        help="override one range of the perturbation, e.g. mass_fraction=0.3 or "
                             "delay_cycles=0:2 (keys: the fields of coopkin.robustness.Spread)")


def spread_from(items: list[str]):
    """The default :class:`Spread` with ``KEY=VALUE`` / ``KEY=LO:HI`` overrides."""
    from ..robustness import Spread

    base = Spread()
    kinds = {f.name: getattr(base, f.name) for f in fields(Spread)}
    values = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq or key not in kinds:
            refuse(f"--spread expects KEY=VALUE with KEY one of {sorted(kinds)}, got {item!r}")
        cast = int if isinstance(kinds[key], int) or (isinstance(kinds[key], tuple)
                                                      and isinstance(kinds[key][0], int)) else float
        try:
            parts = [cast(v) for v in text.split(":")]
        except ValueError:
            refuse(f"--spread {key}: {text!r} is not a {cast.__name__} (or LO:HI)")
        if isinstance(kinds[key], tuple):
            if len(parts) != 2:
                refuse(f"--spread {key} is a range: give LO:HI, got {text!r}")
            values[key] = tuple(parts)
        elif len(parts) != 1:
            refuse(f"--spread {key} is a single half-width, got {text!r}")
        else:
            values[key] = parts[0]
    return replace(base, **values)


def setup_from(args: argparse.Namespace):
    """The :class:`TrialSetup` of ``--cell`` (its nominal values are what each draw perturbs) or of
    the document's ``--run``, with ``--arm`` overriding the presets (and, for the Monte Carlo,
    ``--perception``: the camera in the loop)."""
    from ..cell.shipped import find_cell
    from ..robustness import TrialSetup

    if args.cell is not None and args.run is not None:
        refuse("--run chooses one of the document's carries; with --cell the cell's own path runs")
    perception = bool(getattr(args, "perception", False))
    if args.cell is not None:
        return TrialSetup(arm=args.arm, cell=find_cell(args.cell), perception=perception)
    return TrialSetup(arm=args.arm, run=args.run or "path", perception=perception)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=None, help="number of trials (default: 100)")
    add_ray(parser)
    parser.add_argument("--first-trial", type=int, default=None, metavar="F",
                        help="run trials F..F+N-1 of the run seeded --seed (each the same draw as in one "
                             "run), a chunk for --merge (default: 0)")
    parser.add_argument("--merge", nargs="+", type=Path, default=None, metavar="DIR",
                        help="write into --out the table, summary and figures of one run from its chunks' "
                             "folders (their trials 0..N-1 once each; seed and spread from the chunks)")
    parser.add_argument("--replay-trial", type=int, default=None, metavar="K",
                        help="rerun trial K alone in this process (same --seed and --trials as the run)")
    parser.add_argument("--log", action="store_true",
                        help="write each trial's ROS 2 log as OUT/mcap/trial_K.mcap (none by default)")
    parser.add_argument("--perception", action="store_true",
                        help="the camera in the loop in every trial (hand-eye, localization, grasp planned "
                             "from the estimate, tracker), the camera mount drawn too (spread "
                             "camera_position_m, camera_angle_rad); refused for a cell without a camera")


def main(args: argparse.Namespace) -> int:
    from ..robustness import montecarlo

    if args.merge is not None:
        given = {"--trials": args.trials, "--first-trial": args.first_trial,
                 "--replay-trial": args.replay_trial, "--workers": args.workers,
                 "--ray-address": args.ray_address, "--cell": args.cell, "--arm": args.arm,
                 "--run": args.run, "--spread": args.spread or None, "--log": args.log or None,
                 "--seed": args.seed or None, "--perception": args.perception or None}
        if any(v is not None for v in given.values()):
            refuse("--merge only combines finished chunks (their seed, spread and setup): "
                   f"{', '.join(k for k, v in given.items() if v is not None)} do not apply")
        return _report(montecarlo.merge(args.merge, args.out, args.format), args)
    args.trials = 100 if args.trials is None else args.trials
    if args.trials < 1:
        refuse(f"--trials must be >= 1, got {args.trials}")
    if args.replay_trial is not None and (args.workers is not None or args.ray_address is not None):
        refuse("--replay-trial runs in this process: --workers and --ray-address do not apply")
    spread = spread_from(args.spread)
    setup = setup_from(args)
    s = montecarlo.run(setup, spread, args.trials, args.seed, args.out, workers=args.workers,
                       address=args.ray_address, fmt=args.format, replay=args.replay_trial, mcap=args.log,
                       first=args.first_trial or 0)
    if args.replay_trial is not None:
        row = s["replay"]
        print(json.dumps({k: v for k, v in row.items() if not k.endswith("_wall_s")}, default=str))
        return EXIT_OK if row["status"] == "ok" else EXIT_TARGET_MISSED
    return _report(s, args)


def _report(s: dict, args: argparse.Namespace) -> int:
    e = s["object_error_peak_mm"]
    print(f"montecarlo: {s['trials']} trials (seed {s['seed']}, {s['workers']} workers): "
          f"{s['ok']} ok, "
          f"drop rate {s['drop_rate']:.3f}, contact-loss rate {s['contact_loss_rate']:.3f}, "
          f"{s['stopped']} stopped, {s['refused']} refused, {s['failed_or_timeout']} failed, "
          f"{s['trials_with_limit_violations']} with joint-limit violations")
    if e["max"] is not None:
        print(f"object error peak p50 {e['p50']:.2f} / p95 {e['p95']:.2f} / max {e['max']:.2f} mm, "
              f"min squeeze margin {s['min_squeeze_margin']:.2f}")
    p = s.get("perception")
    if p is not None:
        g, gd = p["grasp_pose_error_mm"], p["grasp_pose_error_deg"]
        print(f"camera in the loop: {p['accepted']} grasps accepted, {p['localized']} boxes localized; "
              + (f"grasp pose error p50 {g['p50']:.2f} / p95 {g['p95']:.2f} / max {g['max']:.2f} mm, "
                 f"max {gd['max']:.2f} deg; expected error covered it in {p['expected_error_covered']}"
                 f"/{p['localized']}" if g["max"] is not None else "no grasp pose to score"))
    print(f"trials {s['trials_wall_s']:.1f} s wall once Ray was up and its workers warm "
          f"(start-up {s['ray_startup_wall_s']:.1f} s, warm-up {s.get('warmup_wall_s', 0.0):.1f} s); "
          f"wrote {s['table']}, {args.out}/summary.json and figures")
    for f in s["failures"][:10]:
        log.info("trial %s (seed %s) %s: %s", f["trial"], f["seed"], f["status"], f["message"])
    for f in s["contact_losses"][:10]:
        log.info("trial %s (seed %s): a pad's true force reached 0 while held (delay %s cycles)",
                 f["trial"], f["seed"], f["delay_cycles"])
    return EXIT_OK if s["ok"] == s["trials"] and not s["contact_losses"] else EXIT_TARGET_MISSED
