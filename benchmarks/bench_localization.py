"""Global localization on randomized scenes (coopkin.vision.scenes): right / false ok / ambiguous
rates, times on one core, and the threshold calibration on held-out seeds.

    python benchmarks/bench_localization.py --trials 300                 # reported trials, seeds 0..
    python benchmarks/bench_localization.py --calibrate --trials 200     # seeds 10000.., thresholds
    python benchmarks/bench_localization.py --trials 60 --legacy         # today's FPFH localizer
    python benchmarks/bench_localization.py --trials 300 --no-pose       # without T_world_camera
    python benchmarks/bench_localization.py --rescore c1.json c2.json --calibrate --out cal.json
    # (the joint grid; min_shown, other_object_z and max_yaw_sigma_deg are swept alone with the
    # --thresholds or default others)
    python benchmarks/bench_localization.py --rescore r1.json r2.json --thresholds cal.json --table
    python benchmarks/bench_localization.py --timing --trials 25 --seed0 100 --cpu 1  # localize alone
    python benchmarks/bench_localization.py --seeds 35,68,136,254 --out some.json  # these seeds only

Thresholds are chosen on calibration seeds only (10000 and up); reported trials use seeds from 0."""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from coopkin.vision.decide import Rival, decide_rivals
from coopkin.vision.localize import Localizer
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, judge, render, sample_scene
from coopkin.vision.verified import VerifiedLocalizer
from coopkin.vision.verified_params import VerifiedParams

CALIBRATION_SEED0 = 10_000
#: Candidate thresholds of the paired evidence test (1e9: never decisive).
Z_GRID = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 1e9)
#: Candidate depths [m] beyond which margin and evidence bounds grow with depth (1e9: never).
FAR_GRID = (1.0, 1.5, 2.0, 1e9)
#: Candidate look-alike evidence that makes a close rival elsewhere another object (1e9: never).
OTHER_GRID = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 1e9)
#: Candidate look-alike evidence calibrated alone, strictest first (ties: fewer rivals dismissed).
OTHER_ALONE_GRID = (1e9, 20.0, 15.0, 12.0, 10.0, 9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0)
#: Candidate bounds of the best's yaw standard deviation [deg], loosest first (1e9: never too uncertain).
YAW_GRID = (1e9, 3.0, 2.0, 1.5, 1.2, 1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.45, 0.4, 0.35, 0.3)
#: Candidate fractions of the best's pixels a rival elsewhere must show to count (0: all count).
SHOWN_GRID = (0.0, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)


def trial(seed: int, legacy: bool, use_pose: bool) -> dict:
    scene = sample_scene(seed)
    frame = render(scene)
    model = scene.model()
    rec = {"seed": seed, "kind": scene.kind, "distance_m": scene.distance,
           "elevation_deg": scene.elevation_deg, "occlusion": scene.occlusion, "twin": scene.twin,
           "distractors": len(scene.distractors), "indistinct": len(scene.indistinct)}
    if legacy:
        res = Localizer(model).localize(frame)
        rec.update(judge(scene, res.status, res.T_camera_object, model.symmetries), time_s=res.time_s,
                   score=res.score)
        return rec
    loc = VerifiedLocalizer(model)
    res = loc.localize(frame, use_pose=use_pose)
    best = judge(scene, "ok", res.best.T_camera_object if res.best else None, model.symmetries)
    close = best["position_error_mm"] <= RIGHT_MM and best["rotation_error_deg"] <= RIGHT_DEG
    rec.update(judge(scene, res.status, res.T_camera_object, model.symmetries), time_s=res.time_s,
               score=res.score, coverage=res.coverage, rival=res.rival_score, rival_z=res.rival_z,
               rival_same=res.rival_same, rival_rate_z=res.rival_rate_z, best_close=bool(close),
               explained=res.best.explained if res.best else 0.0, depth_m=res.depth_m,
               rival_other_z=res.rival_other_z, rivals=[list(r[:6]) for r in res.rivals],
               yaw_sigma_deg=res.yaw_sigma_deg,
               hypotheses=hypotheses(scene, loc, res))
    return rec


def hypotheses(scene, loc: VerifiedLocalizer, res, keep: int = 8) -> list[dict]:
    """Diagnostics of the best-scored hypotheses (scoring only: which solid each sits on, from the
    truth): score, coverage, explained fraction, cluster, whether it is another pose of the best's
    object, its errors to the object and the distance to the nearest distractor's centre [mm]."""
    T_cw = np.linalg.inv(scene.T_world_camera)
    centres = [(T_cw @ d.T_world)[:3, 3] for d in scene.distractors]
    out = []
    for h in res.hypotheses[:keep]:
        j = judge(scene, "ok", h.T_camera_object, loc.model.symmetries)
        c = h.T_camera_object[:3, :3] @ loc.renderer.centre + h.T_camera_object[:3, 3]
        dd = [1e3 * float(np.linalg.norm(c - x)) for x in centres]
        out.append({"score": h.verdict.score, "coverage": h.verdict.coverage, "explained": h.explained,
                    "cluster": h.cluster, "against": h.verdict.against, "agree": h.verdict.agree,
                    "same": bool(res.best is not None and not loc.decider.apart(h, res.best)),
                    "err_mm": j["position_error_mm"], "err_deg": j["rotation_error_deg"],
                    "z_m": float(c[2]), "distractor_mm": min(dd) if dd else None,
                    "distractor": int(np.argmin(dd)) if dd else None})
    return out


def summary(recs: list[dict]) -> dict:
    n = len(recs)
    t = np.array([r["time_s"] for r in recs])
    return {"trials": n, "right": sum(r["right"] for r in recs) / n,
            "false_ok": sum(r["false_ok"] for r in recs) / n,
            "ambiguous": sum(r["status"] == "ambiguous" for r in recs) / n,
            "not_found": sum(r["status"] in ("object not found", "empty frame") for r in recs) / n,
            "time_s_median": float(np.median(t)), "time_s_p95": float(np.percentile(t, 95)),
            "by_kind": {k: sum(r["right"] for r in recs if r["kind"] == k) / max(1, sum(r["kind"] == k
                                                                                        for r in recs))
                        for k in sorted({r["kind"] for r in recs})}}


def calibrate(recs: list[dict], budget: float = 0.005) -> dict:
    """Thresholds with the most right answers on the calibration trials among those whose false ok
    stay within ``budget`` (the issue's 0.5 %; when none do, the fewest false ok first), then the
    fewest false ok (ties towards the stricter setting); the rule is :func:`decide`'s, evaluated
    on all trials at once (every pair of evidence bounds in one array)."""
    col = {k: np.array([r[k] for r in recs], dtype=float) for k in ("score", "coverage", "depth_m")}
    amb_truth = np.array([r["expected"] == "ambiguous" for r in recs])
    close_ok = np.array([r["best_close"] for r in recs])
    allowed = int(np.floor(budget * len(recs) + 1e-9))
    # One slot per kind of rival (the same object's other pose, an object elsewhere); none: score 0.
    # Records from before the shown pixels were kept count every rival as fully shown.
    slot = {same: np.array([(list(next((x for x in r["rivals"] if x[1] == same), [0.0, same, 0.0, 0.0, 0.0]))
                             + [1.0])[:6] for r in recs], dtype=float) for same in (True, False)}
    min_shown = VerifiedParams().min_shown  # the labels' rule, not calibrated
    z = np.array(Z_GRID)
    bound = {True: z[:, None, None], False: z[None, :, None]}  # (decisive_z, elsewhere, trial)
    best = None
    grid = itertools.product(np.arange(0.85, 0.996, 0.005), np.arange(0.0, 0.101, 0.01), (0.2, 0.3, 0.4, 0.5),
                             (0.85, 0.9, 1.01), FAR_GRID, OTHER_GRID)
    for ok_score, margin, cov, floor, far_m, other_z in grid:
        found = (col["score"] >= ok_score) & (col["coverage"] >= cov)
        far = np.maximum(1.0, col["depth_m"] / far_m)
        amb = np.zeros((len(z), len(z), len(recs)), dtype=bool)
        for same, x in slot.items():  # decide_rivals: ambiguous when any rival is
            close = (x[:, 0] >= col["score"] - far * margin) | (x[:, 0] >= floor)
            if not same:
                close &= (x[:, 4] < other_z) & (x[:, 5] >= min_shown)
            amb |= close & (x[:, 3 - same] < far * bound[same])
        amb &= found
        ok = found & ~amb
        right = np.sum(np.where(amb_truth, amb, ok & close_ok), axis=-1)
        false_ok = np.sum(ok & (amb_truth | ~close_ok), axis=-1)
        rank = -np.maximum(false_ok - allowed, 0) * 1e6 + right * 1e3 - false_ok
        flat = int(np.argmax(rank[::-1, ::-1]))  # ties: the largest bounds
        i, j = len(z) - 1 - flat // len(z), len(z) - 1 - flat % len(z)
        r, f = int(right[i, j]), int(false_ok[i, j])
        key = (-max(f - allowed, 0), r, -f, margin, ok_score, -floor, -far_m, other_z, z[i], z[j])
        if best is None or key > best[0]:
            best = (key, {"ok_score": round(float(ok_score), 3), "ambiguity_margin": round(float(margin), 3),
                          "min_coverage": cov, "rival_floor": floor, "decisive_z": float(z[i]),
                          "decisive_z_elsewhere": float(z[j]), "far_m": far_m, "other_object_z": other_z,
                          "right": r / len(recs),
                          "false_ok": f / len(recs)})
    return best[1]


def redecide(r: dict, p: VerifiedParams) -> dict:
    """A recorded trial's status decided again with the thresholds ``p``, and whether it is right
    or a false ok."""
    status = decide_rivals(r["score"], r["coverage"], [Rival(*x) for x in r["rivals"]], p, r["depth_m"],
                           r.get("yaw_sigma_deg", 0.0))[0]
    ok, amb = status == "ok", r["expected"] == "ambiguous"
    return {"status": status, "right": (status == "ambiguous") if amb else (ok and r["best_close"]),
            "false_ok": ok and not (r["best_close"] and not amb)}


def calibrate_alone(recs: list[dict], p: VerifiedParams, name: str, grid: tuple[float, ...],
                    budget: float = 0.005) -> dict:
    """One threshold ``name`` alone, the others as ``p``: the most right answers on the calibration
    trials among the ``grid``'s settings whose false ok stay within ``budget`` (when none do, the
    fewest false ok), ties towards the first in ``grid`` (the setting that dismisses fewer rivals)."""
    allowed = int(np.floor(budget * len(recs) + 1e-9))
    best = None
    for m in grid:
        q = replace(p, **{name: m})
        again = [redecide(r, q) for r in recs]
        right, false_ok = sum(x["right"] for x in again), sum(x["false_ok"] for x in again)
        key = (-max(false_ok - allowed, 0), right, -false_ok)
        if best is None or key > best[0]:
            best = (key, {name: m, "right": right / len(recs), "false_ok": false_ok / len(recs)})
    return best[1]


def variation_table(recs: list[dict]) -> str:
    """Markdown rows of right / false ok / ambiguous / not found per scene variation (the arm links
    and clutter of each scene are drawn again from its seed)."""
    scenes = {r["seed"]: sample_scene(r["seed"], label=False) for r in recs}
    groups = [("all", lambda r: True)]
    groups += [(f"distance {a}-{b} m", lambda r, a=a, b=b: a <= r["distance_m"] < b + 0.01 * (b == 2.5))
               for a, b in ((0.8, 1.3), (1.3, 1.8), (1.8, 2.5))]
    groups += [(f"elevation {a}-{b} deg", lambda r, a=a, b=b: a <= r["elevation_deg"] < b + 0.1 * (b == 70))
               for a, b in ((15, 30), (30, 50), (50, 70))]
    groups += [("no occlusion", lambda r: r["occlusion"] < 0.02),
               ("occlusion 2-25 %", lambda r: 0.02 <= r["occlusion"] < 0.25),
               ("occlusion 25-50 %", lambda r: r["occlusion"] >= 0.25)]
    groups += [(k, lambda r, k=k: r["kind"] == k) for k in sorted({r["kind"] for r in recs})]
    groups += [("identical twin in view", lambda r: r["twin"]),
               ("look-alike boxes", lambda r: r["distractors"] > int(r["twin"])),
               ("look-alike the camera cannot tell (right: ambiguous)", lambda r: r.get("indistinct", 0) > 0),
               ("arm links near the object", lambda r: len(scenes[r["seed"]].links) > 0),
               ("clutter", lambda r: len(scenes[r["seed"]].clutter) > 0),
               ("no distractor, link or clutter", lambda r: not (r["distractors"] or scenes[r["seed"]].links
                                                                 or scenes[r["seed"]].clutter))]
    lines = ["| variation | trials | right | false ok | ambiguous | not found |", "|---|---|---|---|---|---|"]
    for name, sel in groups:
        g = [r for r in recs if sel(r)]
        if not g:
            continue
        s = summary(g)
        lines.append(f"| {name} | {len(g)} | {100 * s['right']:.1f} % | {100 * s['false_ok']:.1f} % | "
                     f"{100 * s['ambiguous']:.1f} % | {100 * s['not_found']:.1f} % |")
    return "\n".join(lines)


def figure(recs: list[dict], path: Path, p: VerifiedParams | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    good = [r for r in recs if r.get("best_close")]
    bad = [r for r in recs if not r.get("best_close") and r["expected"] == "ok"]
    twins = [r for r in recs if r["expected"] == "ambiguous"]
    for grp, lab, c in ((good, "best hypothesis right", "tab:green"),
                        (bad, "best hypothesis wrong", "tab:red"),
                        (twins, "twin or indistinguishable look-alike", "tab:blue")):
        ax[0].scatter([r["score"] for r in grp], [r["score"] - r["rival"] for r in grp], s=10, c=c, label=lab)
    p = p or VerifiedParams()
    ax[0].axvline(p.ok_score, color="k", lw=0.8)
    ax[0].axhline(p.ambiguity_margin, color="k", lw=0.8)
    ax[0].set(xlabel="best score", ylabel="best - best distinct rival", title="Hypothesis verification")
    ax[0].legend(fontsize=8)
    bands = [(0.8, 1.3), (1.3, 1.8), (1.8, 2.5)]
    labels = [f"{a}-{b} m" for a, b in bands]
    bottom = np.zeros(len(bands))
    for st, c in (("ok", "tab:green"), ("ambiguous", "tab:blue"), ("object not found", "tab:gray")):
        frac = np.array([np.mean([r["status"] == st for r in recs if a <= r["distance_m"] < b] or [0])
                         for a, b in bands])
        ax[1].bar(labels, frac, bottom=bottom, color=c, label=st)
        bottom += frac
    ax[1].set(ylabel="fraction of trials", title="Status by camera distance")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def rescore(a: argparse.Namespace) -> None:
    """Merge result files and decide every trial again with calibrated thresholds."""
    by_seed = {r["seed"]: r for f in a.rescore for r in json.loads(f.read_text())["records"]}
    recs = [by_seed[s] for s in sorted(by_seed)]
    cal = json.loads(a.thresholds.read_text())["calibration"] if a.thresholds else {}
    keys = ("ok_score", "ambiguity_margin", "min_coverage", "rival_floor", "decisive_z",
            "decisive_z_elsewhere", "far_m", "other_object_z", "min_shown", "max_yaw_sigma_deg")
    p = replace(VerifiedParams(), **{k: cal[k] for k in keys if k in cal})
    for r in recs:
        r.update(redecide(r, p))
    out = {"files": [str(f) for f in a.rescore], "thresholds": cal, **summary(recs), "records": recs}
    if a.calibrate:
        if any(r["seed"] < CALIBRATION_SEED0 for r in recs):
            sys.exit("bench_localization: --calibrate with --rescore takes calibration seeds only")
        out["calibration"] = calibrate(recs)
        out["calibration_min_shown"] = calibrate_alone(recs, p, "min_shown", SHOWN_GRID)
        out["calibration_other_object_z"] = calibrate_alone(recs, p, "other_object_z", OTHER_ALONE_GRID)
        out["calibration_max_yaw_sigma_deg"] = calibrate_alone(recs, p, "max_yaw_sigma_deg", YAW_GRID)
    a.out.write_text(json.dumps(out, indent=1))
    if a.figure:
        figure(recs, a.figure, p)
    print(json.dumps({k: v for k, v in out.items() if k != "records"}, indent=1))
    if a.table:
        print(variation_table(recs))


def timing(a: argparse.Namespace, seeds: list[int]) -> None:
    """Wall and process CPU time of ``localize`` alone on the ``seeds``' frames rendered beforehand
    (pinned to one core, so the process' CPU time is that core's work for it)."""
    data = []
    for seed in seeds:
        scene = sample_scene(seed)
        data.append((VerifiedLocalizer(scene.model()), render(scene)))
    data[0][0].localize(data[0][1], use_pose=not a.no_pose)  # compiled kernels, caches
    load0 = os.getloadavg()
    wall, cpu = [], []
    for loc, frame in data:
        w, c = time.perf_counter(), time.process_time()
        loc.localize(frame, use_pose=not a.no_pose)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    out = {"seed0": seeds[0], "frames": len(seeds), "load_average": [load0, os.getloadavg()],
           "wall_s_median": float(np.median(wall)), "wall_s_p95": float(np.percentile(wall, 95)),
           "cpu_s_median": float(np.median(cpu)), "cpu_s_p95": float(np.percentile(cpu, 95))}
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


def _seed_list(text: str) -> list[int]:
    """Scene seeds from "35,68,136" (argparse type)."""
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds takes comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"--seeds takes at least one seed, none negative, got {text!r}")
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--seed0", type=int, default=None)
    ap.add_argument("--seeds", type=_seed_list, default=None,
                    help="comma-separated scene seeds to run instead of --trials from --seed0")
    ap.add_argument("--calibrate", action="store_true")
    ap.add_argument("--legacy", action="store_true")
    ap.add_argument("--no-pose", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("bench_localization.json"))
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--cpu", type=int, default=None, help="pin to this CPU (default: the first allowed)")
    ap.add_argument("--rescore", type=Path, nargs="+", default=None,
                    help="no new trials: merge these result files, statuses from --thresholds")
    ap.add_argument("--thresholds", type=Path, default=None, help="a --calibrate result file")
    ap.add_argument("--table", action="store_true", help="with --rescore: a markdown table per variation")
    ap.add_argument("--timing", action="store_true", help="time localize alone on frames rendered first")
    a = ap.parse_args()
    if a.trials < 1:
        ap.error("--trials must be at least 1")
    if (a.thresholds or a.table) and not a.rescore:
        ap.error("--thresholds and --table apply to --rescore only")
    if a.rescore:
        rescore(a)
        return
    if hasattr(os, "sched_setaffinity"):  # every thread (the libraries' pools exist already)
        cpu = {a.cpu if a.cpu is not None else min(os.sched_getaffinity(0))}
        tasks = Path("/proc/self/task")
        for tid in [int(t.name) for t in tasks.iterdir()] if tasks.is_dir() else [0]:
            os.sched_setaffinity(tid, cpu)
    seed0 = a.seed0 if a.seed0 is not None else (CALIBRATION_SEED0 if a.calibrate else 0)
    if a.seeds is not None and a.seed0 is not None:
        ap.error("--seeds and --seed0 exclude each other")
    seeds = a.seeds if a.seeds is not None else [seed0 + i for i in range(a.trials)]
    if a.calibrate and any(s < CALIBRATION_SEED0 for s in seeds):
        ap.error(f"--calibrate takes calibration seeds only ({CALIBRATION_SEED0} and up)")
    if a.timing:
        if a.legacy or a.calibrate:
            ap.error("--timing times the verified localizer only (no --legacy, no --calibrate)")
        timing(a, seeds)
        return
    recs = []
    t0 = time.perf_counter()
    for i, seed in enumerate(seeds):
        recs.append(trial(seed, a.legacy, not a.no_pose))
        out = {"seed0": seeds[0], "seeds": seeds, "legacy": a.legacy, "camera_pose": not a.no_pose,
               **summary(recs), "records": recs}
        if (i + 1) % 5 == 0:  # the trials so far, should the run be stopped (--rescore takes them)
            a.out.write_text(json.dumps(out, indent=1))
        if (i + 1) % 20 == 0:
            print(f"{i + 1}/{len(seeds)} trials, {time.perf_counter() - t0:.0f} s", file=sys.stderr,
                  flush=True)
    if a.calibrate and not a.legacy:
        out["calibration"] = calibrate(recs)
    a.out.write_text(json.dumps(out, indent=1))
    if a.figure and not a.legacy:
        figure(recs, a.figure)
    print(json.dumps({k: v for k, v in out.items() if k != "records"}, indent=1))


if __name__ == "__main__":
    main()
