"""Monte Carlo pieces without Ray: the seeded perturbation, one trial scored on ground truth, jitter,
encoder offsets, and the refusals of bad input."""

import dataclasses
import json

import numpy as np
import pytest

from coopkin.cli import main
from coopkin.errors import ConfigError
from coopkin.experiments.dual_arm import RunSpec
from coopkin.kinematics import forward_kinematics, ur5_document
from coopkin.robots.latency import CommandPipe, LatencyModel
from coopkin.robots.sim import make_sim_arm
from coopkin.robustness import Spread, TrialSetup, trial
from coopkin.robustness.montecarlo import plan, plan_one
from coopkin.robustness.results import TIMING_SUFFIX, read_table, summarize, write_table

#: A short carry (3 cm lift, no path) keeps the tests fast; the full path runs in benchmarks/.
SHORT = TrialSetup(run=RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0))


def _untimed(row):
    return {k: v for k, v in row.items() if not k.endswith(TIMING_SUFFIX)}


def test_each_trial_draws_the_same_perturbation_alone_as_in_the_run():
    setup = SHORT
    calls = plan(setup, Spread(), 5, seed=7)
    again = plan_one(setup, Spread(), 7, 3)
    assert calls[3][1] == again[1] and calls[3][2] == again[2]
    assert calls[2][1] != calls[3][1]
    p = calls[3][1]
    world = p.scene(setup.scene())
    assert world.box.mass == p.mass_kg and world.pad.friction == p.pad_friction
    shift = world.mounts[0].T_world_base[:3, 3] - setup.scene().mounts[0].T_world_base[:3, 3]
    assert np.allclose(shift, p.base_error[0][:3])


def test_the_draws_cover_the_issue_ranges_uniformly():
    """Box mass +-50 %, pad friction 0.5-1.2, box friction 0.5-1.0, box size +-2 mm, each base
    offset +-5 mm and rotation +-0.5 deg per axis, encoder offsets +-0.2 deg, delay 0-3 cycles."""
    from coopkin.robustness.perturbation import draw

    scene, rng = SHORT.scene(), np.random.default_rng(0)
    ps = [draw(Spread(), scene, rng) for _ in range(2000)]
    cols = {
        "mass": [p.mass_kg / 0.5 - 1 for p in ps], "pad": [p.pad_friction for p in ps],
        "box": [p.box_friction for p in ps], "size": [s - 0.2 for p in ps for s in p.box_size_m],
        "offset": [e for p in ps for b in p.base_error for e in b[:3]],
        "angle": [np.degrees(e) for p in ps for b in p.base_error for e in b[3:]],
        "encoder": [np.degrees(e) for p in ps for arm in p.encoder_offset_rad for e in arm]}
    for key, lo, hi in [("mass", -0.5, 0.5), ("pad", 0.5, 1.2), ("box", 0.5, 1.0), ("size", -0.002, 0.002),
                        ("offset", -0.005, 0.005), ("angle", -0.5, 0.5), ("encoder", -0.2, 0.2)]:
        v = np.asarray(cols[key])
        assert lo <= v.min() and v.max() <= hi, key
        counts = np.histogram(v, bins=4, range=(lo, hi))[0]  # uniform: every quarter equally full
        assert counts.min() > 0.8 * counts.mean(), (key, counts)
    assert sorted({p.delay_cycles for p in ps}) == [0, 1, 2, 3] and {p.jitter_cycles for p in ps} == {1}


def test_negative_spread_and_zero_trials_are_refused():
    with pytest.raises(ConfigError, match="mass_fraction must be finite and non-negative"):
        Spread(mass_fraction=-0.1)
    with pytest.raises(ConfigError, match="low <= high"):
        Spread(delay_cycles=(3, 1))
    with pytest.raises(ConfigError, match="--trials must be >= 1"):
        plan(SHORT, Spread(), 0, 1)
    assert main(["experiment", "montecarlo", "--trials", "0"]) == 2
    assert main(["experiment", "montecarlo", "--trials", "2", "--spread", "force_bias_n=-1"]) == 2
    assert main(["experiment", "montecarlo", "--trials", "2", "--workers", "0"]) == 2


def test_jitter_delivers_the_newest_arrived_command_within_the_delay():
    pipe = CommandPipe(LatencyModel(3, jitter_cycles=2, seed=4), 0.008, 1, stream="arm1")
    out = [pipe.push(np.array([float(k + 1)]))[0] for k in range(200)]
    lag = np.arange(1, 201) - np.array(out)
    assert lag[10:].min() >= 1 and lag[10:].max() <= 3  # delays 1..3 cycles, never older than sent
    assert np.all(np.diff(out) >= 0)  # an overtaken command is never executed after a newer one
    other = CommandPipe(LatencyModel(3, jitter_cycles=2, seed=4), 0.008, 1, stream="arm2")
    assert [other.push(np.array([float(k + 1)]))[0] for k in range(200)] != out


def test_encoder_offset_is_seen_by_the_controller_not_by_the_world():
    model = ur5_document()
    q0 = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    arm = make_sim_arm(model, q0)
    offset = np.radians([0.2, -0.1, 0.0, 0.1, 0.0, -0.2])
    arm.encoder_offset = offset
    arm.set_configuration(q0)
    s = arm.read_state()
    np.testing.assert_allclose(s.q, q0, atol=1e-12)
    np.testing.assert_allclose(arm.world.mj_data.qpos[arm._qadr], q0 - offset, atol=1e-12)
    np.testing.assert_allclose(s.T_base_tcp, forward_kinematics(model, q0), atol=1e-12)


def test_nominal_trial_carries_the_box_and_is_reproducible(tmp_path):
    setup, pert, seed = plan_one(SHORT, Spread.none(), 0, 0)
    row = trial(setup, pert, seed)
    assert row["status"] == "ok", row["message"]
    assert not row["dropped"] and not row["contact_lost"] and row["joint_limit_violations"] == 0
    assert row["object_error_peak_mm"] < 5.0 and row["min_normal_force_n"] > 5.0
    assert 1.5 < row["min_squeeze_margin"] < 10.0  # 2 x 0.8 x ~15 N over 0.5 kg x (g + a)
    assert _untimed(trial(setup, pert, seed)) == _untimed(row)
    path = write_table([{"trial": 0, **row}], tmp_path / "t", "csv")
    assert read_table(path)[0]["status"] == "ok"
    s = summarize([row])
    assert s["ok"] == 1 and s["drop_rate"] == 0.0 and s["failures"] == []


def test_a_trial_past_its_time_limit_is_reported_as_timeout():
    # 1 ms: the scene build alone takes longer, so the first period is already past the bound
    setup, pert, seed = plan_one(dataclasses.replace(SHORT, time_limit_s=0.001), Spread.none(), 0, 0)
    row = trial(setup, pert, seed)
    assert row["status"] == "timeout" and "0 s" in row["message"]


def test_a_process_warms_up_once_outside_every_trials_time_bound():
    """A cold worker compiles its kernels in a nominal 1 cm lift before its first trial's clock starts
    (in a cold Ray worker under load, compiling alone passed the 60 s bound)."""
    import subprocess
    import sys

    code = ("import json; from coopkin.robustness import Spread, trial\n"
            "from coopkin.robustness.montecarlo import plan_one\n"
            "from coopkin.experiments.dual_arm import RunSpec\n"
            "from coopkin.robustness import TrialSetup\n"
            "c = plan_one(TrialSetup(run=RunSpec('short', '3 cm lift', 0.0, 0.03, 0.0)), Spread(), 1, 0)\n"
            "print(json.dumps([trial(*c)['warmup_wall_s'], trial(*c)['warmup_wall_s']]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    first, second = json.loads(res.stdout.strip().splitlines()[-1])
    assert first > 0 and second == 0


def test_replay_of_one_trial_reruns_it_alone_and_logs_it_only_with_log(tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    args = ["experiment", "montecarlo", "--trials", "3", "--seed", "1", "--replay-trial", "2"]
    assert main([*args, "--out", str(tmp_path / "a")]) in (0, 1)
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert not (tmp_path / "a" / "mcap").exists()
    assert main([*args, "--log", "--out", str(tmp_path / "b")]) in (0, 1)
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again == first and first["trial"] == 2 and first["seed"] == 1
    call = plan_one(TrialSetup(), Spread(), 1, 2)
    assert first["mass_kg"] == call[1].mass_kg and first["noise_seed"] == call[2]
    with AnyReader([tmp_path / "b" / "mcap" / "trial_2.mcap"]) as reader:  # an independent reader
        topics = {c.topic for c in reader.connections}
    assert {"/arm1/joint_states", "/arm2/wrench", "/tf", "/rosout"} <= topics


def test_sweep_points_and_their_refusals():
    from coopkin.robustness import sweep

    assert sweep.grid_points(["kp=3,6", "squeeze_force=12,18"]) == [
        {"kp": 3.0, "squeeze_force": 12.0}, {"kp": 3.0, "squeeze_force": 18.0},
        {"kp": 6.0, "squeeze_force": 12.0}, {"kp": 6.0, "squeeze_force": 18.0}]
    pts = sweep.random_points(["kp=2:8"], 5, seed=3)
    assert pts == sweep.random_points(["kp=2:8"], 5, seed=3) and all(2 <= p["kp"] <= 8 for p in pts)
    for bad, match in [(["gain=1,2"], "unknown sweep key"), (["kp=a,2"], "not a number"),
                       (["kp=3"] * 2, "given twice")]:
        with pytest.raises(ConfigError, match=match):
            sweep.grid_points(bad)
    with pytest.raises(ConfigError, match="LO > HI"):
        sweep.random_points(["kp=8:2"], 3, 0)
    assert main(["sweep", "--random", "kp=2:8"]) == 2  # --samples missing
    assert main(["sweep", "--grid", "kp=-1"]) == 2  # refused by the gain check before Ray starts


def test_chunks_are_the_trials_of_one_run_and_merge_into_its_table(tmp_path):
    from coopkin.robustness import montecarlo

    whole = plan(SHORT, Spread(), 5, seed=7)
    chunk = plan(SHORT, Spread(), 3, seed=7, first=2)
    assert [c[1:] for c in chunk] == [c[1:] for c in whole[2:]]
    meta = {"seed": 7, "spread": Spread().as_dict(), "setup": SHORT.describe(), "workers": 2,
            "ray_startup_wall_s": 1.0, "trials_wall_s": 10.0}
    rows = [{"trial": k, "seed": 7, "status": "ok" if k != 3 else "dropped", "dropped": k == 3,
             "contact_lost": k in (1, 3), "delay_cycles": k % 4, "object_error_peak_mm": 1.0 + k,
             "min_squeeze_margin": 2.0 - 0.1 * k, "min_normal_force_n": 10.0} for k in range(5)]
    for name, part in (("a", rows[2:]), ("b", rows[:2])):
        montecarlo._write(part, tmp_path / name, "csv", {**meta, "first_trial": part[0]["trial"]})
    merged = montecarlo.merge([tmp_path / "a", tmp_path / "b"], tmp_path / "all", "csv")
    table = read_table(tmp_path / "all" / "trials.csv")
    assert [(r["trial"], r["status"], r["contact_lost"]) for r in table] == [
        (r["trial"], r["status"], r["contact_lost"]) for r in rows]
    expected = summarize(rows)
    assert {k: merged[k] for k in expected} == expected
    assert merged["trials_wall_s"] == 20.0 and [c["first_trial"] for c in merged["chunks"]] == [2, 0]
    assert [f["trial"] for f in merged["contact_losses"]] == [1, 3]
    with pytest.raises(ConfigError, match="missing"):
        montecarlo.merge([tmp_path / "a"], tmp_path / "x")
    with pytest.raises(ConfigError, match="repeat"):
        montecarlo.merge([tmp_path / "a", tmp_path / "b", tmp_path / "a"], tmp_path / "x")
    montecarlo._write(rows[:2], tmp_path / "c", "csv", {**meta, "seed": 8, "first_trial": 0})
    with pytest.raises(ConfigError, match="seed"):
        montecarlo.merge([tmp_path / "a", tmp_path / "c"], tmp_path / "x")
    assert main(["experiment", "montecarlo", "--merge", str(tmp_path / "a"), "--trials", "5"]) == 2
    assert main(["experiment", "montecarlo", "--merge", str(tmp_path / "nothing")]) == 2
    assert main(["experiment", "montecarlo", "--trials", "2", "--first-trial", "-1"]) == 2
