"""Parameter sweeps of the carry on Ray: a grid (every combination of the listed values) or a random
search (uniform in each range), one row per point, the best point named by :func:`score`."""

from __future__ import annotations

import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from .. import progress
from ..errors import ConfigError
from .cluster import map_trials, ray_session
from .montecarlo import plan_one
from .perturbation import Spread
from .results import write_table
from .trial import TrialSetup, trial

SCORE = ("score = the point's worst object error peak [mm] over its trials; a point with any trial "
         "not ok (stopped, dropped, contact lost, joint limit violated, refused, failed) scores inf; "
         "lowest wins")


def score(rows: list[dict]) -> float:
    """See :data:`SCORE`."""
    bad = any(r.get("status") != "ok" or r.get("contact_lost") or (r.get("joint_limit_violations") or 0) > 0
              for r in rows)
    return math.inf if bad or not rows else max(float(r["object_error_peak_mm"]) for r in rows)


def _number(key: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"sweep value {text!r} of {key} is not a number") from None
    if not math.isfinite(v):
        raise ConfigError(f"sweep value {text!r} of {key} is not finite")
    return v


def _key(item: str, sep: str) -> tuple[str, str]:
    key, eq, values = item.partition("=")
    if not eq or not key or not values:
        raise ConfigError(f"expected KEY=VALUES, got {item!r}")
    if key not in TrialSetup.sweep_keys():
        raise ConfigError(f"unknown sweep key {key!r}; choose from {TrialSetup.sweep_keys()}")
    return key, values


def grid_points(items: list[str]) -> list[dict[str, float]]:
    """``["kp=3,5", "squeeze_force=10,20"]`` -> the 4 combinations."""
    axes = {}
    for item in items:
        key, values = _key(item, ",")
        if key in axes:
            raise ConfigError(f"sweep key {key} given twice")
        axes[key] = [_number(key, v) for v in values.split(",")]
    return [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]


def random_points(items: list[str], samples: int, seed: int) -> list[dict[str, float]]:
    """``samples`` points, each key uniform in its ``LO:HI`` range (seeded)."""
    if samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {samples}")
    ranges = {}
    for item in items:
        key, values = _key(item, ":")
        lo, colon, hi = values.partition(":")
        if not colon:
            raise ConfigError(f"random sweep range of {key} must be LO:HI, got {values!r}")
        lo_v, hi_v = _number(key, lo), _number(key, hi)
        if lo_v > hi_v:
            raise ConfigError(f"random sweep range of {key} has LO > HI: {values}")
        ranges[key] = (lo_v, hi_v)
    rng = np.random.default_rng([seed, 2])
    return [{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in ranges.items()} for _ in range(samples)]


def run(setup: TrialSetup, points: list[dict[str, float]], out: Path, *, trials: int = 0, seed: int = 0,
        spread: Spread | None = None, workers: int | None = None, address: str | None = None,
        fmt: str = "parquet") -> dict:
    """Every point: the nominal carry (``trials`` = 0) or ``trials`` perturbed ones (same draws for
    every point). Writes ``sweep.<fmt>`` (one row per point) and ``summary.json``; returns the summary."""
    if trials < 0:
        raise ConfigError(f"--trials must be >= 0, got {trials}")
    setups = [setup.with_values(**p) for p in points]  # refuses bad values before Ray starts
    spread = spread or Spread()
    calls, owner = [], []
    for i, s in enumerate(setups):
        if trials == 0:
            first = plan_one(s, Spread.none(), seed, 0)
            calls.append(first)
            owner.append(i)
        for k in range(trials):
            calls.append(plan_one(s, spread, seed, k))
            owner.append(i)
    t_up = time.perf_counter()
    with ray_session(workers, address) as concurrency:
        t_up = time.perf_counter() - t_up
        bar = progress.bar(len(calls), "sweep", "trial")
        t0 = time.perf_counter()
        results = map_trials(trial, calls, concurrency, hard_limit_s=2 * setup.limit_s + 60.0,
                             on_result=lambda i, r: bar.update(1))
        bar.close()
        t_trials = time.perf_counter() - t0
    rows = []
    for i, p in enumerate(points):
        mine = [r for r, o in zip(results, owner, strict=True) if o == i]
        peaks = [r["object_error_peak_mm"] for r in mine if r.get("object_error_peak_mm") is not None]
        rows.append({"point": i, **p, "trials": len(mine), "score": score(mine),
                     "ok": sum(r.get("status") == "ok" for r in mine),
                     "statuses": ",".join(sorted({str(r.get("status")) for r in mine})),
                     "object_error_peak_mm": max(peaks) if peaks else None,
                     "object_error_rms_mm": max((r["object_error_rms_mm"] for r in mine
                                                 if r.get("object_error_rms_mm") is not None), default=None),
                     "min_squeeze_margin": min((r["min_squeeze_margin"] for r in mine
                                                if r.get("min_squeeze_margin") is not None), default=None),
                     "message": "; ".join(sorted({r.get("message", "") for r in mine} - {""}))[:500]})
    best = min(rows, key=lambda r: r["score"])
    table = write_table(rows, out / "sweep", fmt)
    summary = {"score": SCORE, "setup": setup.describe(), "points": len(rows),
               "best": best if math.isfinite(best["score"]) else None,
               "workers": concurrency, "ray_startup_wall_s": t_up, "trials_wall_s": t_trials,
               "table": str(table)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary
