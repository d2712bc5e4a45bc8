"""Trials on Ray: one local loopback instance (2 workers) shared by this module; sockets on loopback
only, the same metrics bitwise with 1 and 2 workers and in this process, a worker that dies, the
2 x 2 sweep through the CLI against this instance, an unreachable address."""

import csv
import ipaddress
import json
import os
import subprocess
import sys
import time

import psutil
import pytest

from coopkin.cli import main
from coopkin.experiments.dual_arm import RunSpec
from coopkin.robustness import Spread, TrialSetup, trial
from coopkin.robustness.cluster import map_trials, ray_session
from coopkin.robustness.montecarlo import plan
from coopkin.robustness.results import TIMING_SUFFIX


@pytest.fixture(scope="module")
def cluster():
    import ray

    with ray_session(workers=2) as n:
        yield n, ray.get_runtime_context().gcs_address

#: A short carry (3 cm lift, no path) keeps the tests fast; the full path runs in benchmarks/.
SHORT = TrialSetup(run=RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0))


def _loopback(ip: str) -> bool:
    addr = ipaddress.ip_address(ip.split("%")[0])
    if isinstance(addr, ipaddress.IPv6Address) and addr.ipv4_mapped is not None:
        addr = addr.ipv4_mapped
    return addr.is_loopback


def test_local_ray_listens_on_loopback_only(cluster):
    procs = psutil.Process().children(recursive=True)
    pids = {p.pid for p in procs} | {os.getpid()}
    names = {p.pid: " ".join(p.cmdline()[:2])[-60:] for p in procs if p.is_running()}
    listening = [(c.laddr.ip, c.laddr.port, names.get(c.pid, "this process"))
                 for c in psutil.net_connections("inet") if c.status == psutil.CONN_LISTEN and c.pid in pids]
    assert any("raylet" in n or "gcs_server" in n for _, _, n in listening)  # Ray's own servers are seen
    exposed = [x for x in listening if not _loopback(x[0])]
    assert exposed == []


def test_local_workers_run_at_the_commands_niceness(cluster):
    """Not Ray's default 15, at which every other job on a shared machine runs first."""
    import ray

    niceness = ray.remote(num_cpus=1)(lambda: os.nice(0))
    assert ray.get([niceness.remote() for _ in range(2)]) == [os.nice(0)] * 2


def _untimed(rows):
    return [{k: v for k, v in r.items() if not k.endswith(TIMING_SUFFIX)} for r in rows]


def test_metrics_are_bitwise_identical_with_one_and_two_workers(cluster):
    calls = plan(SHORT, Spread(), 3, seed=3)
    two = map_trials(trial, calls, 2, hard_limit_s=300)
    one = map_trials(trial, calls[:1], 1, hard_limit_s=300)
    assert {r["status"] for r in two} <= {"ok", "stopped", "dropped"}
    assert _untimed(one) == _untimed(two[:1])
    assert _untimed([trial(*calls[2])]) == _untimed(two[2:])  # and the same as in this process


def _dies(i: int, marker: str) -> dict:
    if i == 1 or (i == 2 and not os.path.exists(marker)):
        open(marker, "w").close()
        os._exit(1)  # the worker process dies mid-sweep
    return {"status": "ok", "i": i}


def test_a_dead_worker_is_retried_once_then_reported_failed(cluster, tmp_path):
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    rows = map_trials(_dies, [(i, str(tmp_path / f"died{i}")) for i in range(4)], 2, hard_limit_s=120)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "ok"]
    assert "Worker" in rows[1]["message"] or "died" in rows[1]["message"]
    assert rows[2]["i"] == 2  # died once, succeeded on its retry


def test_sweep_grid_over_kp_and_squeeze_force_names_the_best(cluster, tmp_path):
    """The README's sweep command, on this module's Ray instance (``--ray-address``)."""
    _, address = cluster
    cmd = [sys.executable, "-m", "coopkin", "sweep", "--grid", "kp=3,6", "--grid", "squeeze_force=12,18",
           "--format", "csv", "--ray-address", address, "--out", str(tmp_path)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["points"] == 4 and "lowest wins" in s["score"]
    with open(tmp_path / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(float(r["kp"]), float(r["squeeze_force"])) for r in rows] == [(3, 12), (3, 18), (6, 12), (6, 18)]
    assert all(r["statuses"] == "ok" for r in rows), [r["message"] for r in rows]
    b = s["best"]
    assert b["score"] == pytest.approx(min(float(r["score"]) for r in rows))
    assert f"best: kp = {b['kp']:g}, squeeze_force = {b['squeeze_force']:g}" in res.stdout
    assert len({r["score"] for r in rows}) == 4  # both keys act on the carry


def test_sweep_of_a_cell_file_runs_the_cells_own_carry(cluster, tmp_path):
    """``coopkin sweep --cell CELL.toml``: the cell's box (0.8 kg) and lift, each point's squeeze."""
    from coopkin.cell.shipped import shipped

    cell = tmp_path / "heavier.toml"
    cell.write_text(shipped()["document"].read_text().replace('name = "document"', 'name = "heavier"')
                    .replace("mass = 0.5", "mass = 0.8").replace("lift = 0.10", "lift = 0.03")
                    .replace("radius = 0.20", "radius = 0.0"))
    _, address = cluster
    cmd = [sys.executable, "-m", "coopkin", "sweep", "--cell", str(cell), "--grid", "squeeze_force=14,20",
           "--format", "csv", "--ray-address", address, "--out", str(tmp_path / "out")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["setup"]["cell"]["name"] == "heavier" and s["setup"]["cell"]["object_mass_kg"] == 0.8
    with open(tmp_path / "out" / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["squeeze_force"]) for r in rows] == [14, 20] and all(r["statuses"] == "ok" for r in rows)
    # the margin (a minimum over time) is at most that of the cell's 0.8 kg box held still,
    # 2 mu F / (m g) with mu = 1 (the pads'); the document's 0.5 kg box would give 5.7 at 14 N
    margins = [float(r["min_squeeze_margin"]) for r in rows]
    assert margins[1] > margins[0] and margins[0] <= 2 * 1.0 * 14 / (0.8 * 9.81)


def test_montecarlo_command_starts_its_own_loopback_ray(tmp_path):
    """The README's Monte Carlo command: a local Ray instance started (and stopped) by the command."""
    cmd = [sys.executable, "-m", "coopkin", "experiment", "montecarlo", "--trials", "2", "--seed", "1",
           "--workers", "2", "--out", str(tmp_path)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode in (0, 1), res.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["trials"] == 2 and s["workers"] == 2 and s["failed_or_timeout"] == 0
    assert (tmp_path / "trials.parquet").stat().st_size > 0 and (tmp_path / "histograms.png").exists()
    assert not (tmp_path / "trials.partial.jsonl").exists()  # the finished rows are in the table now
    assert "montecarlo: 2 trials (seed 1, 2 workers)" in res.stdout and "start-up" in res.stdout
    # the workers compiled before the trials (a cold worker under load once passed the trials' bound)
    assert s["warmup_wall_s"] > 0 and "warm-up" in res.stdout
    from coopkin.robustness.results import read_table

    assert [r["warmup_wall_s"] for r in read_table(tmp_path / "trials.parquet")] == [0.0, 0.0]


def test_unreachable_ray_address_is_refused_quickly(cluster, capsys):
    t = time.monotonic()
    assert main(["sweep", "--grid", "kp=5", "--ray-address", "127.0.0.1:9"]) == 2
    assert time.monotonic() - t < 30
    assert "cannot reach the Ray cluster at 127.0.0.1:9" in capsys.readouterr().err
