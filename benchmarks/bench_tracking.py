"""Tracking benchmark: moving sequences built from randomized scenes (the scene generator's
variations: box sizes cube to 3:1, L and T blocks, camera 0.8-2.5 m, look-alikes, arm links, clutter,
occluders up to 50 %, Kinect-v1 noise). Three kinds: fast motion (peaks 0.2 m/s, 0.5 rad/s), heavy
occlusion (a pad or forearm between camera and object hiding 20-50 % of it at the start, motion at
half that) and poor initialization
(2 cm / 10 deg off). Every sequence also starts from a wrong pose (poor init: the 2 cm / 10 deg one;
the others alternate a 90 deg flip and a 3 cm offset) and forces a loss half way: the recovery after
each is timed (simulated time to the first of >= 1 s of right frames, plus the CPU time of the
frames in between). The frames of a sequence are rendered once and fed to every variant: the
particle filter, its 1-particle ablation and, with --pcl, PCL's KLD tracker (benchmarks/pcl_kld/).
Accuracy is scored on the frames outside the 1 s after each event; time per frame is the process's
CPU time on the one core it is pinned to (wall time reported beside it). Ground truth only scores.
A 10 s PCL run takes about 3 min, so the full run goes in chunks (the heavy-job lock's 10 min):

    flock -w 1200 /work/coord/heavy.lock timeout 600 taskset -c 0 python benchmarks/bench_tracking.py \
        --sequences 4 --seconds 10 --cache /tmp/frames --out bench_tracking.json
    flock -w 1200 /work/coord/heavy.lock timeout 600 taskset -c 0 python benchmarks/bench_tracking.py \
        --kinds "fast motion" "heavy occlusion" --sequences 1 --seconds 10 --cache /tmp/frames \
        --pcl benchmarks/pcl_kld/build/kld_track --out bench_tracking_pcl.json
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

from coopkin.spatial import make_transform, rot_x, rot_y, rot_z, rotvec_to_matrix, transform_inverse
from coopkin.vision.camera import DepthFrame
from coopkin.vision.model import rotation_error_deg
from coopkin.vision.scenes import RIGHT_DEG, RIGHT_MM, Scene, camera, move_object, sample_scene
from coopkin.vision.se3 import rotation_angles
from coopkin.vision.tracker import ParticleTracker, TrackerParams
from coopkin.vision.verified import VerifiedLocalizer

sys.path.insert(0, str(Path(__file__).parent))
from pcl_kld.anchor import run_pcl

KINDS = ("fast motion", "heavy occlusion", "poor init")
FPS = 30.0
NEAR_BAND_M = 1.5
#: Accuracy frames skip this long after the start and after the forced loss [s].
SETTLE_S = 1.0
#: Least fraction of the object an occluder hides at the start of a heavy-occlusion sequence
#: (alternating by index: the generator's draws reach 20-50 % only on some seeds).
MIN_OCCLUSION = (0.2, 0.3)
OCCLUSION_TRIES = 30
log = logging.getLogger("bench_tracking")


def trajectory(T0: np.ndarray, t: float, fast: bool) -> np.ndarray:
    """Object pose at t: pushed and turned on the table (peaks about 0.2 m/s and 0.5 rad/s when
    fast, half when not; the benchmark measures the actual peaks). It stays on the table: the global
    localizer's hypotheses rest on the support plane, so a lifted object could not be re-localized."""
    s = 1.0 if fast else 0.5
    p = T0[:3, 3] + [0.08 * s * np.sin(2.0 * t), 0.06 * s * np.sin(2.6 * t), 0.0]
    return make_transform(rot_z(0.25 * s * np.sin(2.0 * t)) @ T0[:3, :3], p)


def peak_speeds(T0: np.ndarray, seconds: float, fast: bool) -> tuple[float, float]:
    """Measured peak linear [m/s] and angular [rad/s] speed of :func:`trajectory`."""
    dt = 1e-3
    Ts = np.array([trajectory(T0, t, fast) for t in np.arange(0.0, seconds, dt)])
    v = np.linalg.norm(np.diff(Ts[:, :3, 3], axis=0), axis=1) / dt
    w = rotation_angles(np.swapaxes(Ts[:-1, :3, :3], 1, 2) @ Ts[1:, :3, :3]) / dt
    return float(v.max()), float(w.max())


def wrong_start(kind: str, index: int, T: np.ndarray, rng: np.random.Generator,
                symmetries: np.ndarray) -> tuple[str, np.ndarray]:
    """The wrong initial pose of a sequence and its name: a 90 deg turn that is not one of the
    model's symmetries (about z, y or x of the object; a 3 cm offset for a cube, which has none)."""
    if kind == "poor init":
        u, v = rng.normal(size=3), rng.normal(size=3)
        off = make_transform(
            rotvec_to_matrix(np.radians(10.0) * v / np.linalg.norm(v)), 0.02 * u / np.linalg.norm(u)
        )
        return "2 cm / 10 deg", T @ off
    if index % 2 == 0:
        for name, R in (("z", rot_z(np.pi / 2)), ("y", rot_y(np.pi / 2)), ("x", rot_x(np.pi / 2))):
            if rotation_error_deg(T[:3, :3], T[:3, :3] @ R, symmetries) > RIGHT_DEG:
                return f"90 deg flip about {name}", T @ make_transform(R)
    return "3 cm offset", T @ make_transform(p=[0.03, 0.0, 0.0])


def sequence_scene(kind: str, index: int) -> tuple[int, Scene]:
    """The seed and scene of a sequence (even index: camera up to 1.5 m, odd: beyond). Heavy
    occlusion walks the seeds (steps of 1000) to the first scene whose occluder hides at least
    :data:`MIN_OCCLUSION` of the object at the start (the generator's draw is often less)."""
    seed = 500 + 10 * KINDS.index(kind) + index
    near = index % 2 == 0
    occluded = kind == "heavy occlusion"
    least = MIN_OCCLUSION[index % len(MIN_OCCLUSION)] if occluded else 0.0
    for step in range(OCCLUSION_TRIES):
        scene = sample_scene(
            seed + 1000 * step,
            twin_probability=0.0,
            occlusion_probability=1.0 if occluded else 0.0,
            distance=(0.8, NEAR_BAND_M) if near else (NEAR_BAND_M, 2.5),
        )
        if (scene.occlusion >= least and scene.occluders) or not occluded:
            return seed + 1000 * step, scene
    raise RuntimeError(f"no heavy-occlusion scene from seed {seed} in {OCCLUSION_TRIES} tries")


def render(kind: str, index: int, seconds: float, cache: Path | None = None) -> dict:
    """The frames of one sequence (rendered once; with ``cache`` kept there as float32 depth and
    read back by a later run), its truth and its wrong initial pose."""
    seed, scene = sequence_scene(kind, index)
    cam = camera(scene)
    fast = kind == "fast motion"
    T_cw = transform_inverse(scene.T_world_camera)
    n = int(seconds * FPS) + 1
    truth = [T_cw @ trajectory(scene.obj.T_world, k / FPS, fast) for k in range(n)]
    path = None if cache is None else cache / f"seq{seed}_{n}.npy"
    if path is not None and path.is_file():
        depth = np.load(path)
        frames = [DepthFrame(k / FPS, depth[k], cam.K, scene.T_world_camera) for k in range(n)]
    else:
        frames = []
        for k in range(n):
            move_object(cam, trajectory(scene.obj.T_world, k / FPS, fast))
            frames.append(cam.capture(k / FPS))
        if path is not None:
            cache.mkdir(parents=True, exist_ok=True)
            np.save(path, np.stack([f.depth.astype(np.float32) for f in frames]))
    start, T_init = wrong_start(kind, index, truth[0], np.random.default_rng(seed), scene.model().symmetries)
    v, w = peak_speeds(scene.obj.T_world, seconds, fast)
    return {
        "kind": kind,
        "seed": seed,
        "scene": scene,
        "frames": frames,
        "truth": truth,
        "start": start,
        "T_init": T_init,
        "peak_speed_m_s": v,
        "peak_rate_rad_s": w,
    }


def track(seq: dict, particles: int, params: dict | None = None) -> tuple[list, list[float], list[float]]:
    """Poses (None when lost), per-frame CPU times [ms] (the process's, on the one core it is
    pinned to, so other jobs on a loaded machine do not count) and wall times [ms] of the tracker
    (``params``: other :class:`TrackerParams` fields) from the wrong start, with a forced loss half
    way."""
    model = seq["scene"].model()
    trk = ParticleTracker(
        model, VerifiedLocalizer(model), TrackerParams(**{**(params or {}), "particles": particles,
                                                          "seed": seq["seed"]})
    )
    trk.initialize(seq["T_init"], 0.0)
    t_loss = seq["frames"][-1].t / 2
    poses, cpu, wall = [seq["T_init"]], [0.0], [0.0]
    for f in seq["frames"][1:]:
        if abs(f.t - t_loss) < 0.5 / FPS:
            trk.force_loss()
        c0 = time.process_time()
        r = trk.update(f)
        cpu.append(1e3 * (time.process_time() - c0))
        poses.append(r.T_camera_object)
        wall.append(1e3 * r.time_s)
    return poses, cpu, wall


def warm_up(seq: dict) -> None:
    """Compile the tracker's kernels (numba, cached on disk) on a few frames before anything is
    timed, so the first sequence's recovery does not include the compilation."""
    model = seq["scene"].model()
    trk = ParticleTracker(model, VerifiedLocalizer(model), TrackerParams(seed=seq["seed"]))
    trk.initialize(seq["T_init"], 0.0)
    for f in seq["frames"][1:4]:
        trk.update(f)


def score(seq: dict, poses: list, ms: list[float], events: tuple[float, ...]) -> dict:
    """Errors against the truth, recovery after each event, times."""
    model = seq["scene"].model()
    t = np.array([f.t for f in seq["frames"]])
    err = np.full((len(t), 2), np.nan)
    for k, (T, P) in enumerate(zip(seq["truth"], poses, strict=True)):
        if P is not None:
            err[k] = (
                1e3 * np.linalg.norm(P[:3, 3] - T[:3, 3]),
                rotation_error_deg(T[:3, :3], P[:3, :3], model.symmetries),
            )
    right = (err[:, 0] <= RIGHT_MM) & (err[:, 1] <= RIGHT_DEG)
    recovery = []
    for t_ev in events:
        k0 = int(np.searchsorted(t, t_ev - 1e-9))
        hold = round(SETTLE_S * FPS)
        k_ok = next((k for k in range(k0, len(t)) if right[k : k + hold].all() and k + hold <= len(t)), None)
        recovery.append(
            float("inf") if k_ok is None else float(t[k_ok] - t_ev + 1e-3 * sum(ms[k0 : k_ok + 1]))
        )
    scored = np.ones(len(t), bool)
    scored[0] = False
    for t_ev in events:
        scored &= ~((t >= t_ev) & (t < t_ev + SETTLE_S))
    e = err[scored & np.isfinite(err[:, 0])]
    e = e if e.size else np.full((1, 2), np.nan)
    return {
        "position_error_mm_median": float(np.median(e[:, 0])),
        "position_error_mm_p95": float(np.percentile(e[:, 0], 95)),
        "rotation_error_deg_median": float(np.median(e[:, 1])),
        "rotation_error_deg_p95": float(np.percentile(e[:, 1], 95)),
        "scored_frames": int(e.shape[0]),
        "right_fraction": float(right[1:].mean()),
        "recovery_s": recovery,
        "ms_median": float(np.median(ms[1:])),
        "ms_p95": float(np.percentile(ms[1:], 95)),
        "errors": err[scored].tolist(),
    }


def _pool(rows: list[dict]) -> dict:
    e = np.array([x for r in rows for x in r["errors"] if np.isfinite(x[0])]).reshape(-1, 2)
    e = e if e.size else np.full((1, 2), np.nan)
    rec = [x for r in rows for x in r["recovery_s"]]
    return {
        "sequences": len(rows),
        "position_error_mm_median": float(np.median(e[:, 0])),
        "position_error_mm_p95": float(np.percentile(e[:, 0], 95)),
        "rotation_error_deg_median": float(np.median(e[:, 1])),
        "rotation_error_deg_p95": float(np.percentile(e[:, 1], 95)),
        "position_error_pct_of_distance_median": float(
            np.median(
                [x[0] / (10 * r["distance_m"]) for r in rows for x in r["errors"] if np.isfinite(x[0])]
                or [np.nan]
            )
        ),
        "recovered_within_1s": float(np.mean([x <= 1.0 for x in rec])) if rec else float("nan"),
        "recovered": float(np.mean([np.isfinite(x) for x in rec])) if rec else float("nan"),
        "recovery_s_max": float(max(rec)) if rec else float("nan"),
        "ms_median": float(np.median([r["ms_median"] for r in rows])) if rows else float("nan"),
        "wall_ms_median": float(np.median([r.get("wall_ms_median", np.nan) for r in rows]))
        if rows else float("nan"),
    }


def summarize(rows: list[dict]) -> dict:
    """Per band, per kind and per variant."""
    out: dict = {}
    for v in sorted({r["variant"] for r in rows}):
        sel = [r for r in rows if r["variant"] == v]
        out[v] = {
            "all": _pool(sel),
            "bands": {
                "<= 1.5 m": _pool([r for r in sel if r["distance_m"] <= NEAR_BAND_M]),
                "> 1.5 m": _pool([r for r in sel if r["distance_m"] > NEAR_BAND_M]),
            },
            "kinds": {k: _pool([r for r in sel if r["kind"] == k]) for k in KINDS},
        }
    return out


def pcl_ratio(rows: list[dict]) -> dict:
    """PCL KLD's figures over the particle filter's on the sequences both ran."""
    pcl = [r for r in rows if r["variant"] == "PCL KLD"]
    seeds = {r["seed"] for r in pcl}
    pf = [r for r in rows if r["variant"].startswith("PF") and r["seed"] in seeds]
    a, b = _pool(pcl), _pool(pf)
    keys = (
        "position_error_mm_median",
        "position_error_mm_p95",
        "rotation_error_deg_median",
        "rotation_error_deg_p95",
        "ms_median",
    )
    return {
        "sequences": len(pcl),
        "pcl": {k: a[k] for k in keys},
        "particle_filter": {k: b[k] for k in keys},
        "ratio": {k: a[k] / b[k] for k in keys},
    }


def tables(summary: dict) -> str:
    """Markdown tables of the summary."""

    def row(name: str, s: dict) -> str:
        return (
            f"| {name} | {s['sequences']} | "
            f"{s['position_error_mm_median']:.2f} / {s['position_error_mm_p95']:.2f} | "
            f"{s['rotation_error_deg_median']:.2f} / {s['rotation_error_deg_p95']:.2f} | "
            f"{s['position_error_pct_of_distance_median']:.3f} | {s['recovered_within_1s']:.2f} "
            f"({s['recovered']:.2f}) | {s['recovery_s_max']:.2f} | {s['ms_median']:.1f} "
            f"| {s['wall_ms_median']:.1f} |"
        )

    head = (
        "| variant, subset | seq | position mm median / p95 | rotation deg median / p95 "
        "| median % of distance | recovered <= 1 s (at all) | slowest recovery s "
        "| CPU ms/frame median | wall ms/frame median |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for v, s in summary.items():
        lines.append(row(f"{v}, all", s["all"]))
        lines += [row(f"{v}, {b}", x) for b, x in s["bands"].items()]
        lines += [row(f"{v}, {k}", x) for k, x in s["kinds"].items()]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=4, help="per kind (even: camera <= 1.5 m, odd: beyond)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--particles", type=int, nargs="+", default=[200, 1])
    ap.add_argument("--pcl", type=Path, help="PCL KLD harness binary (benchmarks/pcl_kld/setup.sh builds it)")
    ap.add_argument("--pcl-sequences", type=int, default=1, help="per kind, the first ones (PCL is slow)")
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    ap.add_argument("--cache", type=Path, help="keep the rendered frames here (float32 .npy) for later runs")
    ap.add_argument("--out", type=Path, default=Path("bench_tracking.json"))
    ap.add_argument("--params", default="{}", help="other TrackerParams fields as JSON, for every variant")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if a.sequences < 1 or a.seconds < 2 * SETTLE_S + 1 / FPS or min(a.particles) < 1:
        ap.error("need --sequences >= 1, --seconds >= 2 s and --particles >= 1")
    if a.pcl is not None and not a.pcl.is_file():
        ap.error(f"--pcl {a.pcl}: no such harness (build it with benchmarks/pcl_kld/setup.sh)")
    try:
        params = json.loads(a.params)
        TrackerParams(**params)
    except (ValueError, TypeError) as e:
        ap.error(f"--params {a.params!r}: not TrackerParams fields as JSON ({e})")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    rows, seqs = [], []
    t0 = time.perf_counter()
    for kind in a.kinds:
        for i in range(a.sequences):
            seq = render(kind, i, a.seconds, a.cache)
            if not seqs:
                warm_up(seq)
            sc = seq["scene"]
            info = {
                "kind": kind,
                "seed": seq["seed"],
                "object": sc.kind,
                "distance_m": sc.distance,
                "occlusion": float(sc.occlusion),
                "start": seq["start"],
                "peak_speed_m_s": seq["peak_speed_m_s"],
                "peak_rate_rad_s": seq["peak_rate_rad_s"],
            }
            seqs.append(info)
            events = (0.0, seq["frames"][-1].t / 2)
            for n in a.particles:
                poses, ms, wall = track(seq, n, params)
                rows.append({
                    **info,
                    "variant": f"PF {n}" if n > 1 else "1 particle",
                    **score(seq, poses, ms, events),
                    "wall_ms_median": float(np.median(wall[1:])),
                })
                r = rows[-1]
                log.info(
                    "%s seed %d (%s, %.2f m, %s) %s: %.2f / %.2f mm, recovery %s s, %.1f ms (%.0f s)",
                    kind,
                    seq["seed"],
                    sc.kind,
                    sc.distance,
                    seq["start"],
                    r["variant"],
                    r["position_error_mm_median"],
                    r["position_error_mm_p95"],
                    ", ".join(f"{x:.2f}" for x in r["recovery_s"]),
                    r["ms_median"],
                    time.perf_counter() - t0,
                )
            if a.pcl is not None and i < a.pcl_sequences:
                res = run_pcl(a.pcl, seq)
                if res is None:
                    log.info("  PCL KLD: skipped (the localizer gave no pose on the first frame)")
                else:
                    poses, ms = res
                    # Scored on the same frames; no recovery: PCL starts from the localizer, never lost.
                    rows.append(
                        {**info, "variant": "PCL KLD", **score(seq, poses, ms, events), "recovery_s": []}
                    )
                    r = rows[-1]
                    log.info(
                        "  PCL KLD: %.2f / %.2f mm, %.1f ms",
                        r["position_error_mm_median"],
                        r["position_error_mm_p95"],
                        r["ms_median"],
                    )
            del seq
            report = write_report(a.out, rows, seqs, params)
    print(tables(report["summary"]))
    if "pcl_ratio" in report:
        print("\nPCL KLD / particle filter:", json.dumps(report["pcl_ratio"]))


def write_report(out: Path, rows: list[dict], seqs: list[dict], params: dict) -> dict:
    """The summary so far (rewritten after every sequence, so a cut-short run keeps its results)."""
    summary = summarize(rows)
    report = {
        "machine": {"load_average": os.getloadavg(), "cores": os.cpu_count()},
        "params": params,
        "sequences": seqs,
        "summary": summary,
        "rows": [{k: v for k, v in r.items() if k != "errors"} for r in rows],
    }
    if "PCL KLD" in summary:
        report["pcl_ratio"] = pcl_ratio(rows)
    out.write_text(json.dumps(report, indent=1))
    (out.with_suffix(".md")).write_text(tables(summary) + "\n")
    return report

if __name__ == "__main__":
    main()
