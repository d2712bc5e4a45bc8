"""Monte Carlo of the carry: N trials, each drawn from the seeded :class:`Spread`, run on Ray (or one
trial in this process with ``replay``), written as a table, a summary and figures. A long run may be
split into chunks (``first``: trials first..first+N-1, each the same draw as in one run) and the
chunks' folders merged (:func:`merge`) into the table and summary one run would have written."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from .. import progress
from ..errors import ConfigError
from .cluster import map_trials, one_thread, ray_session
from .perturbation import Perturbation, Spread, draw, trial_seed
from .results import figures, read_table, summarize, write_table
from .trial import TrialSetup, trial, warm_up

log = logging.getLogger(__name__)


Call = tuple[TrialSetup, Perturbation, int]
#: Bound [s] on warming up the workers (each compiles every kernel once, before any trial).
WARMUP_LIMIT_S = 1800.0
#: Rows of the trials finished so far, one JSON object a line, while a run goes on (a run that is
#: stopped leaves them; a finished run removes the file once its table is written).
PARTIAL = "trials.partial.jsonl"


def plan(setup: TrialSetup, spread: Spread, trials: int, seed: int, first: int = 0) -> list[Call]:
    """The calls ``trial(setup, perturbation, noise_seed)`` of trials first..first+N-1 of a run
    seeded ``seed``."""
    if trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {trials}")
    if first < 0:
        raise ConfigError(f"--first-trial must be >= 0, got {first}")
    return [plan_one(setup, spread, seed, k) for k in range(first, first + trials)]


def plan_one(setup: TrialSetup, spread: Spread, seed: int, k: int) -> Call:
    """Trial ``k`` alone: the same draw and noise seed as inside the full run."""
    ss = trial_seed(seed, k)
    pert = draw(spread, setup.scene(), np.random.default_rng(ss), camera=setup.perception)
    return setup, pert, int(ss.generate_state(1)[0])


def _label(k: int, seed: int, call: tuple, row: dict) -> dict:
    return {"trial": k, "seed": seed, "noise_seed": call[2], **row}


def run(setup: TrialSetup, spread: Spread, trials: int, seed: int, out: Path, *, workers: int | None = None,
        address: str | None = None, fmt: str = "parquet", replay: int | None = None,
        mcap: bool = False, first: int = 0) -> dict:
    """Trials first..first+N-1 on Ray (``replay``: trial ``replay`` alone, here); writes the table,
    summary.json and the figures into ``out`` (with ``mcap``, each trial's log
    ``out/mcap/trial_K.mcap``) and returns the summary."""
    ks = range(first, first + trials)
    if replay is not None:
        if replay not in ks:
            raise ConfigError(f"--replay-trial must be in {first}..{first + trials - 1}, got {replay}")
        ks = range(replay, replay + 1)
    calls = plan(setup, spread, len(ks), seed, ks.start)
    if mcap:
        calls = [(*c, (out / "mcap" / f"trial_{k}.mcap").resolve()) for k, c in zip(ks, calls, strict=True)]
    meta = {"seed": seed, "spread": spread.as_dict(), "setup": setup.describe()}
    out.mkdir(parents=True, exist_ok=True)
    if replay is not None:
        one_thread()  # as in a worker: the row is the run's, bit for bit
        row = _label(replay, seed, calls[0], trial(*calls[0]))
        path = out / f"trial_{replay}.json"
        path.write_text(json.dumps({**meta, "row": row}, indent=2, default=str) + "\n")
        log.info("trial %d (seed %d): %s %s", replay, seed, row["status"], row.get("message", ""))
        return {"replay": row, "table": str(path)}
    partial = out / PARTIAL
    t_up = time.perf_counter()
    with ray_session(workers, address) as concurrency, partial.open("w") as done:
        t_up = time.perf_counter() - t_up
        bar = progress.bar(len(calls), "montecarlo", "trial")

        def finished(i: int, row: dict) -> None:
            bar.update(1)
            done.write(json.dumps(_label(ks[i], seed, calls[i], row), default=str) + "\n")
            done.flush()

        t0 = time.perf_counter()  # every worker compiles first, outside the trials' bounds and wall time
        map_trials(_warm_worker, [()] * concurrency, concurrency, hard_limit_s=WARMUP_LIMIT_S)
        t_warm = time.perf_counter() - t0
        t0 = time.perf_counter()
        rows = map_trials(trial, calls, concurrency, hard_limit_s=2 * setup.limit_s + 60.0,
                          on_result=finished)
        t_trials = time.perf_counter() - t0
        bar.close()
    rows = [_label(k, seed, c, r) for k, c, r in zip(ks, calls, rows, strict=True)]
    partial.unlink()
    return _write(rows, out, fmt, {**meta, "first_trial": first, "workers": concurrency,
                                   "ray_startup_wall_s": t_up, "warmup_wall_s": t_warm,
                                   "trials_wall_s": t_trials})


def _warm_worker() -> dict:
    """Warm up one Ray worker (:func:`coopkin.robustness.trial.warm_up`)."""
    return {"warmup_wall_s": warm_up()}


def _write(rows: list[dict], out: Path, fmt: str, meta: dict) -> dict:
    table = write_table(rows, out / "trials", fmt)
    summary = {**meta, **summarize(rows), "table": str(table),
               "figures": [str(p) for p in figures(rows, out, f"Monte Carlo, seed {meta['seed']}")]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def _comparable(value):
    """A chunk's record without where its cell file was read from (the same cell installed in
    another place is the same run)."""
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items() if k != "file"}
    return value


def merge(chunks: list[Path], out: Path, fmt: str = "parquet") -> dict:
    """One run's table, summary and figures in ``out`` from the folders of its chunks (each written
    by :func:`run` with its ``first``): they must share the seed, spread and setup and hold disjoint
    trials that together are 0..N-1. Wall times are summed over the chunks (run one after another)."""
    if not chunks:
        raise ConfigError("--merge needs at least one chunk folder")
    metas, rows = [], []
    for d in chunks:
        summary = Path(d) / "summary.json"
        if not summary.is_file():
            raise ConfigError(f"--merge: {d} holds no summary.json (not a finished Monte Carlo run)")
        meta = json.loads(summary.read_text())
        metas.append(meta)
        rows += read_table(Path(meta["table"]) if Path(meta["table"]).is_file()
                           else Path(d) / Path(meta["table"]).name)
    for key in ("seed", "spread", "setup"):
        if any(_comparable(m[key]) != _comparable(metas[0][key]) for m in metas):
            raise ConfigError(f"--merge: the chunks differ in their {key}: they are not one run")
    rows.sort(key=lambda r: r["trial"])
    ks = [r["trial"] for r in rows]
    if ks != list(range(len(ks))):
        dup = sorted({k for k in ks if ks.count(k) > 1})
        raise ConfigError("--merge: the chunks' trials must be 0..N-1 once each; "
                          + (f"trial(s) {dup[:10]} repeat" if dup else
                             f"trials {sorted(set(range(max(ks) + 1)) - set(ks))[:10]} are missing"))
    meta = {k: metas[0][k] for k in ("seed", "spread", "setup")}
    return _write(rows, Path(out), fmt, {
        **meta, "first_trial": 0, "workers": sorted({m["workers"] for m in metas}),
        "ray_startup_wall_s": float(sum(m["ray_startup_wall_s"] for m in metas)),
        "warmup_wall_s": float(sum(m.get("warmup_wall_s", 0.0) for m in metas)),
        "trials_wall_s": float(sum(m["trials_wall_s"] for m in metas)),
        "chunks": [{"folder": str(d), "first_trial": m.get("first_trial", 0), "trials": m["trials"],
                    "trials_wall_s": m["trials_wall_s"], "ray_startup_wall_s": m["ray_startup_wall_s"]}
                   for d, m in zip(chunks, metas, strict=True)]})
