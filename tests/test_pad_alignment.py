"""The pads' centre-of-pressure admittance: where a pad touches, which way it turns, its bound, and
(in a perturbed world) that it brings a pad meeting its face at an angle flat on it."""

import dataclasses

import numpy as np
import pytest

from coopkin.errors import ConfigError
from coopkin.experiments.dual_arm import RunSpec
from coopkin.pad_alignment import PadAlignment, centre_of_pressure
from coopkin.robustness import Spread, TrialSetup, draw, trial
from coopkin.spatial import rotvec_to_matrix


def _wrench(r, F):
    """The object's wrench on a pad pushed back by F [N] at the point r (TCP x, y) of its face."""
    f = np.array([0.0, 0.0, -F])
    return np.concatenate([f, np.cross([r[0], r[1], 0.0], f)])


def test_centre_of_pressure_is_where_the_pad_touches():
    w = np.array([_wrench((0.02, -0.03), 15.0), _wrench((-0.01, 0.005), 8.0), _wrench((0.03, 0.03), 0.5)])
    c = centre_of_pressure(w, min_force=3.0)
    np.testing.assert_allclose(c[:2], [[0.02, -0.03], [-0.01, 0.005]], atol=1e-12)
    np.testing.assert_array_equal(c[2], [0.0, 0.0])  # below the contact force: not touching


@pytest.mark.parametrize("r", [(0.03, 0.0), (0.0, -0.03), (0.03, 0.03), (-0.02, 0.01)])
def test_a_pad_turns_its_touching_point_away_from_the_face(r):
    align = PadAlignment(1, max_tilt=0.05)
    tilt = align.update(np.array([_wrench(r, 15.0)]), 3.0, 1.0, 0.008)[0]
    assert tilt[2] == 0.0  # never about the contact normal
    p = np.array([r[0], r[1], 0.0])
    dz = (rotvec_to_matrix(tilt) @ p - p)[2]
    assert dz < 0  # the touching point leaves the face (TCP z points into it), the far side comes in
    np.testing.assert_allclose(dz, -1.0 * 0.008 * (r[0] ** 2 + r[1] ** 2), rtol=1e-3)


def test_tilt_is_bounded_without_windup_and_held_out_of_contact():
    align = PadAlignment(1, max_tilt=0.01)
    corner = np.array([_wrench((0.03, 0.0), 15.0)])
    for _ in range(200):
        tilt = align.update(corner, 3.0, 10.0, 0.008)
    np.testing.assert_allclose(tilt[0], [0.0, 0.01, 0.0])
    back = align.update(np.array([_wrench((-0.03, 0.0), 15.0)]), 3.0, 10.0, 0.008)
    assert back[0, 1] == pytest.approx(0.01 - 10.0 * 0.03 * 0.008)  # leaves the bound at once
    np.testing.assert_array_equal(align.update(np.array([_wrench((0.03, 0.0), 1.0)]), 3.0, 10.0, 0.008), back)
    with pytest.raises(ConfigError, match="gain"):
        align.update(corner, 3.0, -1.0, 0.008)
    with pytest.raises(ConfigError, match="flat radius"):
        PadAlignment(2, max_tilt=0.01, flat_radius=-0.001)


def test_a_pad_whose_centre_of_pressure_is_near_its_centre_is_flat():
    align = PadAlignment(1, max_tilt=0.05, flat_radius=0.01)
    assert not align.update(np.array([_wrench((0.006, -0.007), 15.0)]), 3.0, 1.0, 0.008).any()
    tilt = align.update(np.array([_wrench((0.03, 0.0), 15.0)]), 3.0, 1.0, 0.008)
    assert tilt[0, 1] == pytest.approx(1.0 * (0.03 - 0.01) * 0.008)  # the offset beyond the radius


def test_the_rate_grows_with_the_offset_beyond_flat():
    """With a ramp the rate per metre is the gain at ``ramp`` beyond ``flat_radius``: a third of
    it a third of the way there, three times it three ramps out (an edge or a corner)."""
    wrenches = np.array([_wrench((0.01 + d, 0.0), 15.0) for d in (0.005 / 3, 0.005, 0.015)])
    tilt = PadAlignment(3, max_tilt=0.05, flat_radius=0.01, ramp=0.005).update(wrenches, 3.0, 1.0, 0.008)
    linear = PadAlignment(3, max_tilt=0.05, flat_radius=0.01).update(wrenches, 3.0, 1.0, 0.008)
    np.testing.assert_allclose(tilt[:, 1] / linear[:, 1], [1 / 3, 1.0, 3.0], rtol=1e-12)
    np.testing.assert_array_equal(tilt[:, 0], 0.0)
    with pytest.raises(ConfigError, match="ramp"):
        PadAlignment(1, max_tilt=0.01, ramp=-0.001)


def test_pads_sit_flat_on_faces_the_bases_turn_away_from():
    """arm1's base turned 0.4 deg about two axes (unknown to the controller): with the admittance
    its pad ends flat on its face while held; with the pads' orientation fixed it stays tilted."""
    short = TrialSetup(run=RunSpec("short", "3 cm lift", 0.0, 0.03, 0.0))
    nominal = draw(Spread.none(), short.scene(), np.random.default_rng(0))
    a = np.radians(0.4)
    pert = dataclasses.replace(nominal, base_error=((0.0, 0.0, 0.0, 0.0, a, a), (0.0,) * 6))
    angles = {}
    fixed = dataclasses.replace(short.grasp(), tilt_gain=0.0, carry_tilt_gain=0.0)
    for name, params in (("fixed", fixed), ("aligned", short.grasp())):
        row = trial(dataclasses.replace(short, params=params), pert, 0)
        assert row["status"] == "ok" and not row["contact_lost"], row["message"]
        angles[name] = row["pad_face_angle_peak_deg"]
    assert angles["fixed"] > 0.3
    assert angles["aligned"] < 0.5 * angles["fixed"]
