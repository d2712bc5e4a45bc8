"""``coopkin run``: the main job — the two-arm carry in simulation, with an HTML report."""

from __future__ import annotations

import argparse
import contextlib
import logging

from ._common import EXIT_FAULT, EXIT_OK, EXIT_TARGET_MISSED, add_cell, add_out, cell_of, only_with, refuse
from .view import add_view_server, server_options

HELP = "the main job: a cell's arms carry a box in simulation (default: the document's), with an HTML report"
log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_out(parser, "carry")
    add_cell(parser)
    parser.add_argument("--no-camera", action="store_true",
                        help="skip the carry tracked by the simulated depth camera")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the run's randomness: the force sensors' noise and, with the camera, "
                             "the box's placement, the hand-eye views, the encoder/DH errors and the depth "
                             "noise (default 0; recorded in metrics.json)")
    parser.add_argument("--view", action="store_true",
                        help="show the carries live in the browser (paced to --view-speed), then replay "
                             "runs/carry/run.mcap until Ctrl-C")
    parser.add_argument("--view-speed", type=float, default=None,
                        help="with --view: simulation speed while shown [x real time] (default 1)")
    add_view_server(parser)


def main(args: argparse.Namespace) -> int:
    from ..experiments import main_job
    from ..kinematics.presets import preset

    only_with(args, args.view, "with --view", "view_speed", "host", "port", "allow_non_loopback")
    if args.seed < 0:
        refuse(f"--seed must be >= 0, got {args.seed}")
    cell = cell_of(args)
    live = None
    if args.view:
        from ..view.live import LiveView

        speed = 1.0 if args.view_speed is None else args.view_speed
        if not speed > 0:
            refuse(f"--view-speed must be > 0, got {speed}")
        live = LiveView(**server_options(args), speed=speed, T_world_camera=cell.camera.T_world_camera)
    try:
        results = main_job.run(preset(args.arm) if args.arm is not None else None, args.out,
                               with_camera=not args.no_camera, view=live, cell=cell, seed=args.seed)
        if live is not None:
            _replay(args.out / "run.mcap", live)
    finally:
        if live is not None:
            live.close()
    return _exit_code(results)


def _replay(path, live) -> None:
    from ..view.replay import Player, load

    log.info("run finished; replaying %s on the same view, Ctrl-C stops", path)
    with contextlib.suppress(KeyboardInterrupt):
        Player(load(path), live.viewer).run()


def _exit_code(results: dict) -> int:
    from ..experiments import main_job

    if results["carry"]["stopped"]:
        log.error("the carry was stopped: %s", results["carry"]["stopped"])
        return EXIT_FAULT
    missed = main_job.missed_targets(results)
    if missed:
        log.error("targets missed: %s", "; ".join(missed))
        return EXIT_TARGET_MISSED
    return EXIT_OK
