"""The localizer's decision: rivals tried harder before an unrivalled best wins, and the depth
scaling of the ambiguity margin and evidence bounds (a subset of benchmarks/bench_localization.py)."""

from dataclasses import replace

import numpy as np
import pytest

from coopkin.vision.decide import Decider, decide, decide_rivals
from coopkin.vision.scenes import judge, render, sample_scene
from coopkin.vision.verified import VerifiedLocalizer
from coopkin.vision.verified_params import VerifiedParams

#: Reported seeds beside a look-alike that no camera can tell from the object (its differing end
#: hidden; scenes.indistinct): main before the challenge and the anchored starts (da9ebc9) answered
#: "ok" in all three. Since the anchored starts (hypotheses.open_ends) the look-alike's own
#: hypothesis is generated, so the answer is ambiguous with or without the challenge.
INDISTINCT = (143, 251, 261)


@pytest.mark.parametrize("seed", INDISTINCT)
def test_a_lookalike_whose_differing_end_is_hidden_makes_the_answer_ambiguous(seed):
    scene = sample_scene(seed)
    assert scene.indistinct and scene.expected == "ambiguous"
    frame, model = render(scene), scene.model()
    for params in (VerifiedParams(), replace(VerifiedParams(), challenge_segments=0)):
        res = VerifiedLocalizer(model, params).localize(frame)
        assert res.status == "ambiguous" and res.T_camera_object is None
        assert res.rival_score >= res.score - params.ambiguity_margin and not res.rival_same


def test_a_lookalike_the_camera_can_tell_apart_is_not_made_a_rival():
    # Seed 10000: a look-alike 0.59 m away scores 0.98 centred and explains 97.3 % of its segment;
    # slid along the table it explains no more, so the object stays ok and right.
    scene = sample_scene(10000)
    model = scene.model()
    res = VerifiedLocalizer(model).localize(render(scene))
    j = judge(scene, res.status, res.T_camera_object, model.symmetries)
    assert scene.expected == "ok" and res.status == "ok" and j["right"]


def test_a_far_best_needs_a_wider_margin_and_more_evidence():
    p = replace(VerifiedParams(), ok_score=0.9, ambiguity_margin=0.02, decisive_z=6.0, far_m=1.5)
    assert decide(0.99, 0.5, 0.96, p, 0.0, True, 0.0, depth_m=1.0) == "ok"
    assert decide(0.99, 0.5, 0.96, p, 0.0, True, 0.0, depth_m=2.4) == "ambiguous"  # margin 0.032
    assert decide(0.99, 0.5, 0.98, p, 7.0, True, 0.0, depth_m=1.0) == "ok"
    assert decide(0.99, 0.5, 0.98, p, 7.0, True, 0.0, depth_m=2.4) == "ambiguous"  # bound 9.6
    assert decide(0.99, 0.5, 0.98, p, 10.0, True, 0.0, depth_m=2.4) == "ok"
    with pytest.raises(ValueError, match="far_m"):
        replace(p, far_m=0.0)
    with pytest.raises(ValueError, match="challenge_step"):
        replace(p, challenge_step=0.0)


def _twin_10067():
    """Seed 10067 (calibration): the L block beside its twin 0.37 m away, localized."""
    scene = sample_scene(10067)
    assert scene.twin and scene.expected == "ambiguous"
    return VerifiedLocalizer(scene.model()).localize(render(scene))


def test_a_twin_is_a_rival_even_when_a_flip_of_the_object_scores_higher():
    # Seed 10067: before the two-rival rule the best was compared with its own flip alone, which it
    # beat decisively, and the answer was "ok" beside the twin 0.37 m away (bench_localization.py
    # records of seeds 10000-10099). Both rivals are now weighed; since the levelled, anchored
    # hypotheses (261582d) the flip is the close one (0.981 against 0.996), which the likelihood
    # of discriminate.pose_z beats (22.2, lturn; the paired residual test's 3.2 did not).
    res = _twin_10067()
    assert {r.same for r in res.rivals} == {True, False}
    flip = next(r for r in res.rivals if r.same)
    p = VerifiedParams()
    assert flip.score >= res.score - p.ambiguity_margin and flip.z > p.decisive_z


@pytest.mark.xfail(strict=True, reason="the twin is not hypothesized at its pose (best there: 0.667, 99 mm "
                   "from it), so once the flip is beaten nothing makes the answer ambiguous: a false ok")
def test_a_twin_beside_the_object_leaves_the_answer_ambiguous():
    res = _twin_10067()
    assert res.status == "ambiguous" and res.T_camera_object is None


def test_a_rival_elsewhere_that_shows_too_little_is_no_equal_candidate():
    p = replace(VerifiedParams(), ok_score=0.9, ambiguity_margin=0.02, min_shown=0.4)
    # A close rival elsewhere (score 0.99), never beaten decisively (decisive_z_elsewhere 1e9):
    assert decide(1.0, 0.9, 0.99, p, 0.0, False, 0.0, rival_shown=0.6) == "ambiguous"
    assert decide(1.0, 0.9, 0.99, p, 0.0, False, 0.0, rival_shown=0.3) == "ok"
    # Another pose of the same object shares the object's pixels: the rule is not for it.
    assert decide(1.0, 0.9, 0.99, p, 0.0, True, 0.0, rival_shown=0.3) == "ambiguous"


def test_a_lookalike_cut_by_the_image_border_gets_a_hypothesis_and_makes_the_answer_ambiguous():
    # Seed 68 (reported): a look-alike 32 mm taller that no camera tells from the object, cut by the
    # image border; the poses that fit it have 40-46 % of the model in view. With min_in_view 0.5
    # it had no hypothesis and the object's pose was called ok (a false ok); at the calibrated 0.35
    # its own hypothesis is a close rival.
    scene = sample_scene(68)
    assert scene.expected == "ambiguous"
    frame, model = render(scene), scene.model()
    res = VerifiedLocalizer(model).localize(frame)
    assert res.status == "ambiguous" and res.T_camera_object is None and not res.rival_same
    assert VerifiedLocalizer(model, replace(VerifiedParams(), min_in_view=0.5)).localize(frame).status == "ok"


def test_no_return_nearer_than_the_sensor_range_is_not_evidence_against():
    from coopkin.vision.camera import Intrinsics
    from coopkin.vision.model import box_model
    from coopkin.vision.verify import ModelRenderer, verify

    ren = ModelRenderer(box_model([0.2, 0.2, 0.2]))
    T = np.eye(4)
    T[2, 3] = 0.45  # the front face 0.35 m from the camera
    near = Intrinsics.from_fov(160, 120, z_min=0.5)
    box = ren.render(T, near, slice(0, 120), slice(0, 160))
    depth = np.where(np.isfinite(box), np.nan, 1.0)  # a wall 1 m away, no return from the box
    v = verify(ren, depth, near, T)
    assert v.rendered > 0 and v.missing == 0 and v.agree == 0
    v = verify(ren, depth, Intrinsics.from_fov(160, 120, z_min=0.3), T)
    assert v.missing > 0.9 * v.rendered  # all but the silhouette, where the wall shows beside it
    assert v.shown == v.rendered * v.stride**2


def test_a_lookalike_that_shows_a_fifth_of_the_objects_pixels_leaves_the_answer_ok():
    # Seed 10083 (calibration): a look-alike elsewhere fits at 0.997 but shows 0.20 of the pixels
    # the best's pose covers (bench_localization.py records at 78659e1); without the rule it made
    # the answer ambiguous.
    scene = sample_scene(10083)
    assert scene.expected == "ok"
    frame, model = render(scene), scene.model()
    res = VerifiedLocalizer(model).localize(frame)
    j = judge(scene, res.status, res.T_camera_object, model.symmetries)
    assert res.status == "ok" and j["right"]
    elsewhere = [r for r in res.rivals if not r.same]
    assert elsewhere and elsewhere[0].shown < VerifiedParams().min_shown
    assert elsewhere[0].score >= res.score - VerifiedParams().ambiguity_margin
    off = VerifiedLocalizer(model, replace(VerifiedParams(), min_shown=0.0)).localize(frame)
    assert off.status == "ambiguous"


def test_lookalikes_are_verified_at_the_stride_of_the_hypothesis_they_challenge(monkeypatch):
    # Seed 60, a 0.082 m cube 1.34 m away: its right hypothesis is verified at stride 1; a look-alike
    # 20 mm longer adapted its own stride to 2 and paired_z compared counts on 4x fewer pixels
    # (against 47 vs 219: z 10.4, "decisive"), so the right pose was dropped as a look-alike.
    scene = sample_scene(60)
    model = scene.model()
    loc = VerifiedLocalizer(model)
    seen = []
    original = Decider._lookalike

    def spy(self, h, depth, K, plane):
        if judge(scene, "ok", h.T_camera_object, model.symmetries)["position_error_mm"] < 10:
            seen.append((h.verdict.stride, [w.stride for w in self._lookalike_verdicts(h, depth, K, plane)],
                         original(self, h, depth, K, plane)))
        return original(self, h, depth, K, plane)

    monkeypatch.setattr(Decider, "_lookalike", spy)
    loc.localize(render(scene))
    assert seen, "the right pose was among the hypotheses at 261582d"
    for stride, strides, is_lookalike in seen:
        assert set(strides) == {stride}
        assert not is_lookalike


def test_a_lookalike_whose_longer_side_shows_in_the_residuals_leaves_the_answer_ok():
    # Seed 10071 (calibration): a look-alike elsewhere fits at 0.991 against the object's 1.000 and
    # the paired counts cannot tell it from a twin; the depth residuals prefer a model 20 mm off in
    # one dimension there by z 10.2 (bench_localization.py --seeds records of this rule), so it is
    # another object. With the look-alike rule off the answer was ambiguous.
    scene = sample_scene(10071)
    assert scene.expected == "ok" and not scene.twin
    frame, model = render(scene), scene.model()
    res = VerifiedLocalizer(model).localize(frame)
    assert res.status == "ok" and judge(scene, res.status, res.T_camera_object, model.symmetries)["right"]
    elsewhere = [r for r in res.rivals if not r.same]
    p = VerifiedParams()
    assert elsewhere and elsewhere[0].score >= res.score - p.ambiguity_margin
    assert elsewhere[0].other_z >= p.other_object_z and elsewhere[0].shown >= p.min_shown
    off = VerifiedLocalizer(model, replace(p, other_object_z=1e9)).localize(frame)
    assert off.status == "ambiguous"


def test_a_rival_elsewhere_that_a_lookalike_explains_is_another_object():
    p = replace(VerifiedParams(), ok_score=0.9, ambiguity_margin=0.02, other_object_z=5.0)
    assert decide(1.0, 0.9, 0.99, p, 0.0, False, 0.0, rival_other_z=4.9) == "ambiguous"
    assert decide(1.0, 0.9, 0.99, p, 0.0, False, 0.0, rival_other_z=5.0) == "ok"
    # Another pose of the same object is not another object, whatever a look-alike explains.
    assert decide(1.0, 0.9, 0.99, p, 0.0, True, 0.0, rival_other_z=9.0) == "ambiguous"


def test_a_best_whose_yaw_the_data_do_not_fix_is_too_uncertain_to_be_ok():
    p = replace(VerifiedParams(), ok_score=0.9, max_yaw_sigma_deg=1.0)
    assert decide(1.0, 0.9, 0.0, p, yaw_sigma_deg=0.5) == "ok"
    assert decide(1.0, 0.9, 0.0, p, yaw_sigma_deg=1.5) == "ambiguous"
    assert decide(0.8, 0.9, 0.0, p, yaw_sigma_deg=1.5) == "object not found"
    assert decide_rivals(1.0, 0.9, [], p, yaw_sigma_deg=float("inf")) == ("ambiguous", None)
