"""Where a whole Monte Carlo trial's time goes: cProfile of one trial of the document's cell (scene
build, pre-motion checks, carry, metrics; no figures), nominal or perturbed (trial 1 of seed 1's
draws), after one warm-up trial of the same kind (imports, numba, what a worker keeps between
trials).

Run: PYTHONPATH=src .venv/bin/python benchmarks/profile_trial.py [--perturbed] [--top N]
cProfile slows Python far more than compiled code: read the ranking, not the absolute times.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

from coopkin.robustness import Spread, TrialSetup, trial
from coopkin.robustness.montecarlo import plan_one


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--perturbed", action="store_true", help="a perturbed trial (default: nominal)")
    ap.add_argument("--top", type=int, default=15, help="how many functions to list")
    args = ap.parse_args()
    spread = Spread() if args.perturbed else Spread.none()
    trial(*plan_one(TrialSetup(), spread, 1, 0))
    call = plan_one(TrialSetup(), spread, 1, 1)
    profile = cProfile.Profile()
    profile.enable()
    row = trial(*call)
    profile.disable()
    print(f"trial {row['status']}: {row['trial_wall_s']:.2f} s wall under the profiler")
    pstats.Stats(profile).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
