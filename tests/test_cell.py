"""Cells from TOML files: every shipped cell runs (short versions), bad files and bad cells are
refused before any motion with the file, key and arm named, scenes compile and step with no warning."""

import re
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from coopkin.cell import CellError, load_cell
from coopkin.cell.shipped import document_cell, find_cell, shipped
from coopkin.cell.world import arm_models, build, scene_of
from coopkin.experiments import dual_arm
from coopkin.sim.scene import PadSpec, scene_spec

DOC = Path(shipped()["document"]).read_text()


def _write(tmp_path: Path, text: str, name: str = "cell.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _short(cell):
    """The cell with a 3 cm lift instead of its path (the same arms, object, grasp, controller)."""
    if cell.path.kind == "document":
        return replace(cell, path=replace(cell.path, lift=0.03, radius=0.0))
    return replace(cell, path=replace(cell.path, waypoints=cell.path.waypoints[:1]))


@pytest.mark.parametrize("name", sorted(shipped()))
def test_every_shipped_cell_carries_its_box(name, tmp_path):
    cell = _short(find_cell(name))
    m = dual_arm.carry(cell, tmp_path, figures=False)
    assert m["stopped"] == "" and not m["dropped"] and m["contact_lost"] is False, m
    assert m["joints_within_limits"] and m["joint_speeds_within_limits"] and m["torques_within_ratings"]
    assert m["box_moved_relative_to_pads_mm"] < 5.0
    assert m["cell"]["file"].endswith(f"{name}.toml")


def test_document_cell_is_the_document_setup():
    cell = document_cell()
    assert [a.preset for a in cell.arms] == ["ur5_document"] * 2
    np.testing.assert_allclose([a.T_world_base[:3, 3] for a in cell.arms], [[-0.75, 0, 0.2], [0.75, 0, 0.2]])
    assert cell.object.mass == 0.5 and cell.object.size == (0.2, 0.2, 0.2)
    assert cell.grasp.squeeze_force == 15.0 and cell.controller.period == 0.008
    assert cell.path.speed == 0.05 and cell.path.radius == 0.2


def test_override_is_recorded():
    cell = document_cell().override("controller.period", 0.002).override("arms.preset", "ur5")
    assert cell.overrides == {"controller.period": {"cell": 0.008, "override": 0.002},
                              "arms.preset": {"cell": "ur5_document", "override": "ur5"}}
    assert cell.summary()["overrides"] == cell.overrides
    assert document_cell().override("controller.period", 0.008).overrides == {}


@pytest.mark.parametrize(("edit", "pattern"), [
    (("[object]", "[object\n"), r"cell.toml: \(syntax\): malformed TOML: .*at line "
     + str(DOC.splitlines().index("[object]") + 1) + ", column 8"),
    (('preset = "ur5_document"\nposition = [0.75', 'preset = "ur7"\nposition = [0.75'),
     r"cell.toml: arms\[1\].preset \(arm2\): unknown value 'ur7'; choose one of .*'ur10e'"),
    (("mass = 0.5", "mass = -1"), r"cell.toml: object.mass: must be positive, got -1"),
    (("mass = 0.5", "mass = \"heavy\""), r"object.mass: must be a finite number, got 'heavy'"),
    (("squeeze_force = 15.0", "squeeze = 15.0"), r"grasp.squeeze: unknown key; valid keys here"),
    (('faces = ["-x", "+x"]', 'faces = ["-x"]'), r"grasp.faces: 1 values for 2 arms"),
    (('faces = ["-x", "+x"]', 'faces = ["-x", "+w"]'), r"grasp.faces\[1\] \(arm2\): unknown face '\+w'"),
    (("position = [-0.75, 0.0, 0.2]", "position = [-0.75, 0.0]"),
     r"arms\[0\].position \(arm1\): must be a list of 3 finite numbers"),
    (('law = "PFF"', 'law = "PID"'), r"controller.law: unknown value 'PID'"),
    (('name = "arm2"', 'name = "arm1"'), r"arms\[1\].name \(arm1\): duplicate arm name"),
    (("handeye = true", "handeye = 1"), r"camera.handeye: must be true or false, got 1"),
    (("handeye = true", "handeye = true\nhandeye_arm = \"arm3\""),
     r"camera.handeye_arm: no arm named 'arm3' \(arms: arm1, arm2\)"),
    (("handeye = true", "handeye = true\nhandeye_views = 2"), r"camera.handeye_views: must be at least 3"),
    (("handeye = true", "handeye_views = 8"), r"camera.handeye_views: applies only with handeye = true"),
    (("target = [0.0, 0.0, 0.1]\n", ""), r"camera.handeye: needs camera.position and camera.target"),
    (('name = "arm2"\n', 'name = "arm2"\njoint_speed_scale = 1.5\n'),
     r"arms\[1\].joint_speed_scale \(arm2\): must be at most 1"),
    (('inverse = "damped"', 'inverse = "pinv"\nlambda0 = 0.1'),
     r"controller.lambda0: applies only with inverse = \"damped\""),
])
def test_malformed_cell_files_name_file_key_and_arm(tmp_path, edit, pattern):
    path = _write(tmp_path, DOC.replace(*edit, 1))
    with pytest.raises(CellError, match=pattern) as info:
        c = load_cell(path)
        build(c)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(("edit", "pattern"), [
    (("position = [0.0, 0.0]\n", "position = [0.6, 0.0]\n"),
     r"object.position \(arm1\): object out of reach: arm1: the ready pose"),
    (("position = [-0.75, 0.0, 0.2]", "position = [-0.9, 0.0, 0.2]"),
     r"path \(document\) \(arm1\): arm1: trajectory .*(singularity|workspace|joint)"),
    (("mass = 0.5", "mass = 3.0"), r"grasp.squeeze_force: squeeze cannot hold the box"),
    (("period = 0.008", "period = 0.005"), r"controller.period: control period 0.005 s is not a whole"),
])
def test_cells_that_cannot_run_are_refused_before_any_motion(tmp_path, edit, pattern):
    path = _write(tmp_path, DOC.replace(*edit, 1))
    with pytest.raises(CellError, match=pattern):
        build(load_cell(path))


def test_reduced_joint_speeds_and_damping_reach_the_controllers(tmp_path):
    text = DOC.replace('name = "arm2"\n', 'name = "arm2"\njoint_speed_scale = 0.5\n', 1)
    text = text.replace('inverse = "damped"', 'inverse = "damped"\nlambda0 = 0.05\nw0 = 0.04', 1)
    cw = build(load_cell(_write(tmp_path, text)))
    full = arm_models(document_cell(), PadSpec())[1].limits.qd_max
    c1, c2 = (m.controller for m in cw.team.members)
    np.testing.assert_allclose(c2.model.limits.qd_max, 0.5 * full)
    np.testing.assert_allclose(c1.model.limits.qd_max, full)
    assert (c2.inverse.lambda0, c2.inverse.w0) == (0.05, 0.04)
    g = cw.team.coop.gains
    assert (g.lambda0, g.w0, g.kp_relative) == (0.05, 0.04, 5.0)


def test_payload_limits_the_object_mass_per_arm(tmp_path):
    """10 kg on two UR5s is refused (5 kg each plus the tool exceeds 5 kg); two UR10s may carry it."""
    ur5 = DOC.replace("ur5_document", "ur5").replace("mass = 0.5", "mass = 10.0").replace(
        "squeeze_force = 15.0", "squeeze_force = 105.0")
    refused = r"object.mass \(arm1\): ur5 carries 5.00 kg .* rated payload of 5 kg"
    with pytest.raises(CellError, match=refused):
        build(load_cell(_write(tmp_path, ur5)))
    assert load_cell(shipped()["heavy_ur10"]).object.mass == 10.0


def test_unknown_shipped_cell_lists_the_choices():
    with pytest.raises(CellError, match=r"no shipped cell of that name; shipped: \[.*'document'"):
        find_cell("nonesuch")


def _box_obj(path: Path, size: tuple[float, float, float]) -> Path:
    h = np.asarray(size) / 2
    corners = [(sx * h[0], sy * h[1], sz * h[2]) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners)
                    + "".join("f " + " ".join(map(str, f)) + "\n" for f in faces))
    return path


def test_scene_of_any_cell_compiles_and_steps_without_warnings(tmp_path):
    """Three arms of three presets at arbitrary base poses, a mesh object on a support, a camera."""
    mesh = _box_obj(tmp_path / "box.obj", (0.24, 0.32, 0.16))
    text = re.sub(r"\[object\]\n(?:[^\n]+\n)*", '[object]\nmesh = "box.obj"\nmass = 1.2\nfriction = 0.9\n'
                  'support_height = 0.1\n\n', shipped()["three_arms"].read_text())
    text = text.replace('preset = "ur5e"', 'preset = "ur3e"').replace(
        'preset = "ur5"\nposition = [-0.75, -0.3', 'preset = "ur16e"\nposition = [-0.8, -0.35')
    text += '\n[camera]\nposition = [0.0, -1.3, 0.85]\ntarget = [0.0, 0.0, 0.1]\n'
    cell = load_cell(_write(tmp_path, text))
    assert mesh.exists()
    np.testing.assert_allclose(cell.object.size, (0.24, 0.32, 0.16), atol=1e-9)
    pad = PadSpec()
    scene = scene_of(cell, arm_models(cell, pad), pad)
    m = scene_spec(scene).compile()
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 500)
    assert all(w.number == 0 for w in d.warning)
    assert m.body("box").mass[0] == pytest.approx(1.2)
    assert {m.body(f"{a}_link1").mass[0] for a in ("arm1", "arm2", "arm3")} == {3.7, 7.369, 1.98}
    assert m.ncam == 1 and np.isfinite(d.qpos).all()
    assert abs(d.xpos[m.body("box").id][2] - 0.18) < 2e-3  # resting on the support (0.1 + 0.08)


def test_scene_text_is_the_same_model():
    """The MJCF text written for viewers and tools compiles to the model coopkin simulates."""
    cell = document_cell()
    pad = PadSpec()
    spec = scene_spec(scene_of(cell, arm_models(cell, pad), pad))
    a, b = spec.compile(), mujoco.MjModel.from_xml_string(spec.to_xml())
    for name in ("body_mass", "body_ipos", "body_inertia", "body_pos", "geom_size", "geom_friction",
                 "jnt_range", "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange", "dof_armature"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-5, atol=1e-6, err_msg=name)
    assert a.body("box").mass[0] == 0.5 and np.all(a.body("box").ipos == 0)


def test_localization_trials_run_in_a_cells_scene():
    """`experiment tracking --cell`: the global localization trials use the cell's arms (all three
    parked) and its box (0.20 x 0.32 x 0.20 m; the cell has no camera: the default pose); the box
    is found at its true pose in at least one of two trials: the document's FPFH + RANSAC localizer,
    which `experiment tracking` reproduces, calls a 90 deg turn of this box ok in the other with the
    camera's noise draws since 567585d (seeds 0 / 1 / 2: 1 / 2 / 1 of 2 found)."""
    from coopkin.experiments.tracking import localization_trials

    cell = find_cell("three_arms")
    spec = scene_of(cell, arm_models(cell, PadSpec()))
    assert len(spec.mounts) == 3 and spec.box.size == (0.20, 0.32, 0.20)
    m = localization_trials(None, 2, spec=spec)
    assert m["trials"] == 2 and m["success_rate"] >= 0.5
