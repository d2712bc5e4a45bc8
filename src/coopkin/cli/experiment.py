"""``coopkin experiment NAME``: one of the document's experiments, each with only its own options."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from . import _montecarlo
from ._common import EXIT_FAULT, EXIT_OK, add_arm, add_cell, add_verbosity, cell_of, only_with, refuse

HELP = ("one of the document's experiments: step, singular, strategies, dual-arm, tracking; or coordination "
        "(virtual sticks vs the cooperative task space); or montecarlo (many perturbed carries)")
log = logging.getLogger(__name__)
#: The two simulated controllers ``dual-arm --backend ursim`` starts when --robot is not given.
URSIM_PAIR = "127.0.0.2,127.0.0.3"


def _single_arm(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", default="sim", choices=["sim", "ur"],
                        help="the in-process simulation, or a UR controller (real or `coopkin ursim`)")
    parser.add_argument("--robot", default=None,
                        help="UR controller address, with --backend ur (default 127.0.0.2)")
    parser.add_argument("--period", type=float, default=0.008,
                        help="control period [s]: 0.008 (125 Hz, CB3) or 0.002 (500 Hz, e-Series)")


def _gains(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kp", type=float, default=5.0, help="proportional gain [1/s]")
    parser.add_argument("--ki", type=float, default=31.25, help="integral gain [1/s^2] (PI law)")
    parser.add_argument("--v", type=float, default=0.05, help="path speed [m/s]")
    parser.add_argument("--r", type=float, default=0.20, help="path radius [m]")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..experiments.dual_arm import RUNS

    sub = parser.add_subparsers(dest="name", required=True, metavar="NAME")
    specs = {
        "step": "§5.4: 10 cm step in x, y, z with the inverse, pseudo-inverse and damped inverse",
        "singular": "§5.5: the r = 0.25 m path leaves the workspace: undamped vs damped vs limited",
        "strategies": "§5.6: P, PI and P+feedforward on the §7 path",
        "dual-arm": "§5.8: two arms carry a box (the document's two runs and the full path)",
        "tracking": "§5.9: global localization trials, the carry tracked at 30 Hz, hand-eye calibration",
        "coordination": "virtual sticks vs the cooperative task space on the same carries (corners, "
                        "blends, 72 ms speedj hold, transport delays)",
        "montecarlo": _montecarlo.HELP,
    }
    for name, text in specs.items():
        sp = sub.add_parser(name, help=text, description=text)
        add_verbosity(sp)
        sp.add_argument("--out", type=Path, default=Path("runs") / name,
                        help="output folder (default: %(default)s)")
        if name in ("dual-arm", "coordination", "tracking", "montecarlo"):
            add_cell(sp)
        else:
            add_arm(sp)
        if name in ("step", "singular", "strategies"):
            _single_arm(sp)
        if name == "strategies":
            _gains(sp)
        if name == "singular":
            sp.add_argument("--r", type=float, default=0.25, help="path radius [m]")
        if name == "dual-arm":
            sp.add_argument("--backend", default="sim", choices=["sim", "ursim", "ur"],
                            help="sim: one in-process MuJoCo world; ursim: two simulated UR controllers "
                                 "sharing one world, started here and driven over RTDE; ur: refused "
                                 "(two external controllers report no true box pose to score)")
            sp.add_argument("--robot", default=None,
                            help=f"with --backend ursim: the two loopback addresses to serve, "
                                 f"comma-separated (default {URSIM_PAIR})")
            sp.add_argument("--period", type=float, default=None,
                            help="control period [s], --backend sim only (default 0.008)")
            sp.add_argument("--run", default="all", choices=["all", *RUNS],
                            help="which carry (default: all; --backend ursim runs only 'path' by default)")
            sp.add_argument("--speedj-hold", type=float, default=0.0,
                            help="each command held at least this long [s], like the document's speedj")
            sp.add_argument("--delay-cycles", default=None,
                            help="transport delay [cycles], --backend sim only: N for both arms or "
                                 "N1,N2 per arm")
            sp.add_argument("--coordination", default=None, choices=["cooperative", "sticks"],
                            help="--backend sim: the cooperative task space (default) or the "
                                 "document's virtual sticks")
            sp.add_argument("--compensate-delay", default=None, action="store_true",
                            help="--backend sim: the team compensates the --delay-cycles it is told "
                                 "(equalised, predicted, reference taken ahead)")
            sp.add_argument("--blend", default=None, action=argparse.BooleanOptionalAction,
                            help="--backend sim: jerk-limited corner blends (default on)")
            sp.add_argument("--perception", action="store_true", default=None,
                            help="--backend sim: the camera in the loop (pose from the cell's hand-eye "
                                 "routine, box localized in the depth image, grasp planned from it, tracked "
                                 "during the carry); refused (exit 2) before motion when too uncertain")
            sp.add_argument("--force-sensor", default=None, choices=["pad", "ur-e-series", "exact"],
                            help="--backend sim: the sensor model the squeeze reads (default pad; "
                                 "exact: the simulator's contact force)")
        if name == "coordination":
            from ..experiments.coordination import CASES

            sp.add_argument("--cases", default=",".join(CASES),
                            help=f"comma-separated cases (default: all of {', '.join(CASES)})")
            sp.add_argument("--coordinations", default="sticks,cooperative",
                            help="comma-separated schemes to compare (default: %(default)s)")
        if name == "tracking":
            sp.add_argument("--trials", type=int, default=100, help="random box poses to localize")
        if name == "montecarlo":
            _montecarlo.add_arguments(sp)


def _dual_arm(args: argparse.Namespace) -> list[str]:
    """Run the carries (the document's runs, or the one ``--cell``); returns the reasons of those
    that were stopped. Options a cell also sets override it (recorded in metrics.json)."""
    from ..experiments import dual_arm
    from ..kinematics.presets import preset

    model = preset(args.arm) if args.arm is not None else None
    cell = cell_of(args) if args.cell is not None else None
    if cell is not None and args.run != "all":
        refuse("--run chooses one of the document's carries; with --cell the cell's own path runs")

    if args.backend == "ur":
        refuse("dual-arm cannot drive external UR controllers: the carry is scored on the box's true "
               "pose, which only the simulated controllers it starts provide; use --backend ursim")
    only_with(args, args.backend == "sim", "with --backend sim", "period", "delay_cycles", "coordination",
              "blend", "force_sensor", "compensate_delay", "perception")
    only_with(args, args.backend == "ursim", "with --backend ursim", "robot")
    if args.backend == "sim":
        runs = tuple(dual_arm.RUNS) if args.run == "all" else (args.run,)
        try:
            delays = tuple(int(d) for d in (args.delay_cycles or "0").split(","))
        except ValueError:
            refuse(f"--delay-cycles takes N or N1,N2 (whole cycles), got {args.delay_cycles!r}")
        if any(d < 0 for d in delays) or len(delays) not in (1, 2):
            refuse(f"--delay-cycles takes one or two non-negative cycle counts, got {args.delay_cycles!r}")
        results = dual_arm.run(model, args.out, runs=runs, speedj_hold=args.speedj_hold,
                               delay_cycles=delays[0] if len(delays) == 1 else delays, period=args.period,
                               coordination=args.coordination, sensor=args.force_sensor, blend=args.blend,
                               compensate_delay=bool(args.compensate_delay), cell=cell,
                               perception=bool(args.perception))
        return [f"{r}: {m['stopped']}" for r, m in results.items() if m["stopped"]]
    from ..experiments.dual_arm_ur import run_network
    from ..ursim.main import check_address

    hosts = tuple(h.strip() for h in (args.robot or URSIM_PAIR).split(","))
    if len(hosts) != 2 or len(set(hosts)) != 2:
        refuse(f"--robot needs two different addresses, one per arm, e.g. {URSIM_PAIR}; got {args.robot!r}")
    hosts = tuple(check_address(h) for h in hosts)
    runs = ("path",) if args.run == "all" else (args.run,)
    stopped = []
    if cell is not None:
        runs = (cell.name,)
    for r in runs:
        m = run_network(model, args.out / r, dual_arm.RUNS[r] if cell is None else None, hosts,
                        speedj_hold=args.speedj_hold, cell=cell)
        lat = {k: round(v.get("median_s", 0) * 1e3, 1) for k, v in m["command_latency"].items()}
        print(f"{r} over RTDE ({', '.join(hosts)}): object RMS {m['object_position_rms_mm']:.2f} mm, "
              f"peak {m['object_position_peak_mm']:.2f} mm, dropped {m['dropped']}, latency {lat} ms")
        if m["stopped"]:
            stopped.append(f"{r}: {m['stopped']}")
    return stopped


def main(args: argparse.Namespace) -> int:
    from ..experiments import singular, step, strategies, tracking
    from ..kinematics.presets import preset

    if args.name == "montecarlo":
        return _montecarlo.main(args)
    if args.name == "dual-arm":
        stopped = _dual_arm(args)
        if stopped:
            log.error("stopped: %s", "; ".join(stopped))
            return EXIT_FAULT
    elif args.name == "coordination":
        from ..experiments import coordination

        model = preset(args.arm) if args.arm is not None else None
        cell = cell_of(args) if args.cell is not None else None
        results = coordination.run(model, args.out, cases=tuple(c.strip() for c in args.cases.split(",")),
                                   coordinations=tuple(c.strip() for c in args.coordinations.split(",")),
                                   cell=cell)
        lost = [f"{n}/{c}" for n, r in results.items() for c, m in r.items()
                if isinstance(m, dict) and m["stopped"] and n not in ("corners", "hold72_corners")]
        if lost:
            log.error("stopped with blended corners: %s", ", ".join(lost))
            return EXIT_FAULT
    elif args.name == "tracking":
        if args.trials < 1:
            refuse(f"--trials must be >= 1, got {args.trials}")
        cell = cell_of(args) if args.cell is not None else None
        model = preset(args.arm) if args.arm is not None else None
        tracking.run(model if model is not None or cell is not None else preset("ur5_document"), args.out,
                     trials=args.trials, cell=cell)
    else:
        model = preset(args.arm)
        only_with(args, args.backend == "ur", "with --backend ur", "robot")
        kw = {"backend": args.backend, "period": args.period, "host": args.robot or "127.0.0.2"}
        if args.name == "step":
            step.run(model, args.out, **kw)
        elif args.name == "singular":
            singular.run(model, args.out, r=args.r, **kw)
        else:
            strategies.run(model, args.out, **kw, kp=args.kp, ki=args.ki, v=args.v, r=args.r)
    print(f"wrote {args.out}/ (metrics.json and figures)")
    return EXIT_OK
