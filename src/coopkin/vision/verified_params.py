"""Parameters of verified global localization (:mod:`coopkin.vision.verified`): segmentation,
hypothesis effort and the decision's thresholds (:mod:`coopkin.vision.decide`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from .verify import VerifyParams


@dataclass(frozen=True)
class VerifiedParams:
    """Segmentation (pixel stride, voxel [m], plane and cluster distances [m]), hypothesis effort
    (``max_segments`` segments prescored, the ``max_clusters`` best refined; the end-anchored starts
    of the ``anchor_segments`` best segments' ``anchor_turns`` best turns; the radius [m] of the
    normals that give the side faces' yaw),
    whether the object rests on the support plane (its lowest point within the noise tolerance of
    it, as before a grasp), the look-alike test (up to ``lookalike_checks`` hypotheses, best first
    until the best and its best distinct rival pass, are dropped when a model ``lookalike_step`` [m]
    longer or shorter in one dimension scores better by ``lookalike_margin`` with decisively less
    evidence against it, ``lookalike_z``: that is another object), and the decision thresholds
    (score, coverage, ambiguity margin, the score above which a distinct rival makes any answer
    ambiguous, the paired evidence (``paired_rays`` pixels) that overrules a close rival of the
    same object or elsewhere, the depth ``far_m`` [m] beyond which margin and evidence must grow,
    and the look-alike evidence ``other_object_z`` that makes a rival elsewhere another object),
    calibrated on held-out seeds; when no rival is close, the hypotheses of other segments within
    ``challenge_window`` of the best are tried harder (:meth:`coopkin.vision.decide.Decider._challenge`)."""

    stride: int = 2
    voxel: float = 0.006
    plane_distance: float = 0.012
    cluster_eps: float = 0.02
    cluster_min_points: int = 15
    max_clusters: int = 8
    max_segments: int = 12
    split_eps: float = 0.012
    max_unions: int = 4
    slack: float = 0.03
    prescore_keep: int = 3
    anchor_segments: int = 4
    anchor_turns: int = 3
    normal_radius: float = 0.025
    #: A pose with most of the model beyond the image border fits the little it shows whatever it
    #: is (a look-alike's corner scored 1.000 on seeds 46, 93): no hypothesis; but a look-alike cut
    #: by the border needs its own to make the answer ambiguous (seed 68's: 40-46 % in view).
    #: Calibrated on seeds 10000-10399 (trials at 7e048a6, idle; all 400 at 0.3, then the 5 that
    #: changed there at 0.35-0.45): 0.5 gives 357 right / 7 false ok, 0.45 and 0.4 359 / 5, 0.35
    #: 360 / 4, 0.3 358 / 4 (10184 and 10300 lose their right answer).
    min_in_view: float = 0.35
    prescore_rays: int = 1000
    icp_iterations: int = 20
    resting: bool = True
    #: Calibrated on seeds 10000-10099 (benchmarks/bench_localization.py --rescore ... --calibrate):
    #: the most right answers (91 %) at the fewest false ok (1, a twin whose own pose was not found;
    #: no setting avoids it); no floor, and the rate test never overrules a rival elsewhere (1e9).
    ok_score: float = 0.965
    min_coverage: float = 0.2
    ambiguity_margin: float = 0.05
    rival_floor: float = 1.01
    #: The evidence (discriminate.pose_z) that overrules a close other pose of the same object.
    #: Calibrated alone on seeds 10000-10399 (trials at c447fb0; the 26 with a close same-object
    #: rival re-run with lturn's pose_z, bench_localization.py --seeds; rescored): 4.0-6.0 give 357
    #: right / 7 false ok (the paired test before it: 355 / 6 at 6.0; the new false ok is 10067,
    #: whose twin no hypothesis finds), 3.0 and below one more (10369, a wrong best at 3.9),
    #: 7.0-14.0 356 / 7, 20.0 354 / 7; the strictest of the best is kept.
    decisive_z: float = 6.0
    decisive_z_elsewhere: float = 1e9
    far_m: float = 1e9
    #: Calibrated alone on seeds 10000-10199, the other thresholds as here (bench_localization.py
    #: --rescore ... --calibrate, calibration_other_object_z): 4.0-5.0 give 180 right / 2 false ok
    #: there (off: 176 / 2, the same two), 3.5 and below 180 / 3 (a twin at 3.7, seed 10183); the
    #: strictest of the best is kept. On seeds 10000-10399 (trials at 02ec1a8): 357 right of 400
    #: (off: 353), 4.5 one more false ok (10231).
    other_object_z: float = 5.0
    paired_rays: int = 20000
    #: Pixels compared by the look-alike residual test of a rival elsewhere and of the best
    #: (:meth:`coopkin.vision.decide.Decider.lookalike_z`).
    shape_rays: int = 5000
    lookalike_step: float = 0.02
    lookalike_margin: float = 0.01
    lookalike_z: float = 3.0
    lookalike_checks: int = 8
    lookalike_window: float = 0.15
    #: The least fraction of its cluster's points a hypothesis must explain (below it: part of a
    #: bigger object, or a wrong pose); the right poses on seeds 10000-10035 explained >= 0.983.
    min_explained: float = 0.975
    challenge_window: float = 0.15
    challenge_segments: int = 2
    challenge_step: float = 0.01
    challenge_reach: float = 0.06
    #: A rival elsewhere that shows fewer pixels than this fraction of those the best's pose covers
    #: (less what hides it) is no equal candidate (the benchmark's twins and look-alikes are in view
    #: when they show at least half as many pixels as the object alone; noise hides a few more).
    #: Calibrated on seeds 10000-10199, the other thresholds as here (bench_localization.py
    #: --rescore ... --calibrate, calibrate_shown): 0.30-0.40 give 175 right / 2 false ok there
    #: (off: 173 / 2), 0.45 and up 178 / 3 (a look-alike no camera tells apart, showing 0.42, seed
    #: 10075); the smallest of the best is kept.
    min_shown: float = 0.3
    #: The best's yaw standard deviation [deg] (coopkin.vision.uncertainty) beyond which it is too
    #: uncertain to be ok (1e9: never). Calibrated alone on seeds 10000-10399 (trials at 02ec1a8):
    #: no bound removes a false ok there (right answers reach 0.70 deg), 0.6 and below lose right ones.
    #: (Those sigmas left the lateral noise out; with it (86fe9f5) they are 1.45x larger, median of
    #: 158 trials, 1.07-2.08x 5-95 %: this bound is to be swept again before it is used.)
    max_yaw_sigma_deg: float = 1e9
    distinct_mm: float = 10.0
    distinct_deg: float = 5.0
    verify: VerifyParams = field(default_factory=lambda: VerifyParams(grazing_deg=75.0))

    def __post_init__(self) -> None:
        if not self.far_m > 0:
            raise ValueError(f"VerifiedParams.far_m must be positive, got {self.far_m}")
        if not (self.challenge_step > 0 and self.challenge_reach >= 0 and self.challenge_segments >= 0):
            raise ValueError("VerifiedParams: challenge_step must be positive, challenge_reach and "
                             "challenge_segments not negative")
