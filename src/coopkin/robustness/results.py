"""Results of many trials: the table (Parquet or CSV, one row per trial or point), the summary and
the figures (histograms of the outcome, the worst trials)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..errors import ConfigError

FORMATS = ("parquet", "csv")
#: Fields that hold wall-clock time (they differ between runs; every other field is reproducible).
TIMING_SUFFIX = "_wall_s"


def write_table(rows: Sequence[dict], path_stem: Path, fmt: str = "parquet") -> Path:
    """Write ``rows`` (dicts with scalar values; missing values become nulls) to ``path_stem.fmt``."""
    if fmt not in FORMATS:
        raise ConfigError(f"unknown table format {fmt!r}; choose from {FORMATS}")
    import pyarrow as pa

    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in rows])
    path = path_stem.with_suffix(f".{fmt}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:
        import pyarrow.csv as pcsv

        pcsv.write_csv(table, path)
    return path


def read_table(path: Path) -> list[dict]:
    """Rows of a table written by :func:`write_table`."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    import pyarrow.csv as pcsv

    return pcsv.read_csv(path).to_pylist()


def _values(rows: Sequence[dict], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if isinstance(r.get(key), int | float) and r.get(key) is not None],
                    dtype=float)


def _pct(v: np.ndarray) -> dict[str, float | None]:
    if v.size == 0:
        return {"p50": None, "p95": None, "max": None}
    return {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def _perception(rows: Sequence[dict]) -> dict | None:
    """With the camera in the loop: trials whose grasp was accepted, the grasp pose error over the
    trials that localized the box (accepted or not), how often the expected error covered it, the
    tracker's error over the carries."""
    seen = [r for r in rows if r.get("grasp_pose_error_mm") is not None]
    if not any(r.get("grasp_accepted") is not None for r in rows):
        return None
    return {"accepted": sum(bool(r.get("grasp_accepted")) for r in rows), "localized": len(seen),
            "expected_error_covered": sum(bool(r.get("grasp_error_covered")) for r in seen),
            **{k: _pct(_values(seen, k)) for k in ("grasp_pose_error_mm", "grasp_pose_error_deg",
                                                   "grasp_pose_error_arm_mm", "grasp_expected_error_mm",
                                                   "grasp_expected_error_deg", "handeye_camera_error_mm")},
            **{k: _pct(_values(rows, k)) for k in ("tracking_position_error_mm_median",
                                                   "tracking_position_error_mm_p95")}}


def summarize(rows: Sequence[dict]) -> dict:
    """Rates and distributions over the trials; ``failures`` lists every trial that was not ``ok``,
    ``contact_losses`` every trial in which a pad's true force reached 0 while it held the object;
    ``perception`` (with the camera in the loop) the grasp and tracking figures."""
    n = len(rows)
    ran = [r for r in rows if r.get("status") in ("ok", "stopped", "dropped")]
    margin = _values(ran, "min_squeeze_margin")
    delays = sorted({int(r["delay_cycles"]) for r in rows if r.get("delay_cycles") is not None})
    return {
        "trials": n,
        "ok": sum(r.get("status") == "ok" for r in rows),
        "drop_rate": sum(bool(r.get("dropped")) for r in rows) / n if n else None,
        "contact_loss_rate": sum(bool(r.get("contact_lost")) for r in rows) / n if n else None,
        "stopped": sum(r.get("status") == "stopped" for r in rows),
        "refused": sum(r.get("status") == "refused" for r in rows),
        "failed_or_timeout": sum(r.get("status") in ("failed", "timeout", "error") for r in rows),
        "trials_with_limit_violations": sum((r.get("joint_limit_violations") or 0) > 0 for r in rows),
        "object_error_peak_mm": _pct(_values(ran, "object_error_peak_mm")),
        "object_error_rms_mm": _pct(_values(ran, "object_error_rms_mm")),
        "min_squeeze_margin": float(margin.min()) if margin.size else None,
        "max_normal_force_n": _pct(_values(ran, "max_normal_force_n")),
        "contact_lost_by_delay_cycles": {
            str(d): f"{sum(bool(r.get('contact_lost')) for r in rows if r.get('delay_cycles') == d)}/"
                    f"{sum(r.get('delay_cycles') == d for r in rows)}" for d in delays},
        "failures": [{"trial": r.get("trial"), "seed": r.get("seed"), "status": r.get("status"),
                      "message": r.get("message", "")} for r in rows if r.get("status") != "ok"],
        "contact_losses": [{"trial": r.get("trial"), "seed": r.get("seed"), "status": r.get("status"),
                            "delay_cycles": r.get("delay_cycles")} for r in rows if r.get("contact_lost")],
        "perception": _perception(rows),
    }


def figures(rows: Sequence[dict], out: Path, title: str) -> list[Path]:
    """Histograms of the per-trial object error, squeeze margin and pad force; the ten worst trials."""
    out.mkdir(parents=True, exist_ok=True)
    ran = [r for r in rows if r.get("status") in ("ok", "stopped", "dropped")]
    paths = []
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, (key, label) in zip(axes, [("object_error_peak_mm", "object error peak [mm]"),
                                       ("min_squeeze_margin", "min squeeze margin Σμ·F/(m·|g+a|)"),
                                       ("min_normal_force_n", "min pad normal force [N]")], strict=True):
        v = _values(ran, key)
        ax.hist(v, bins=min(30, max(5, v.size // 3)), color="tab:blue", alpha=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("trials")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title}: {len(rows)} trials")
    fig.tight_layout()
    paths.append(out / "histograms.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    worst = sorted(rows, key=lambda r: (r.get("status") == "ok",
                                        -(r.get("object_error_peak_mm") or np.inf)))[:10]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    labels = [f"#{r.get('trial', '?')} {r.get('status')}\nd={r.get('delay_cycles')}" for r in worst]
    vals = [r.get("object_error_peak_mm") or 0.0 for r in worst]
    colors = ["tab:green" if r.get("status") == "ok" else "tab:red" for r in worst]
    ax.bar(range(len(worst)), vals, color=colors)
    ax.set_xticks(range(len(worst)), labels, fontsize=7)
    ax.set_ylabel("object error peak [mm]")
    ax.set_title(f"{title}: worst trials (red: not ok; bar 0 when it never held the box)")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    paths.append(out / "worst_trials.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
