"""The decision of verified global localization (:mod:`coopkin.vision.verified`): which of the
hypotheses is the best and which are its distinct rivals, and whether the best is ``ok``.

The best hypothesis is reported ``ok`` only when its score and visible coverage pass thresholds
calibrated on scenes that are not used for reporting (``benchmarks/bench_localization.py
--calibrate``), and when no distinct hypothesis (another place, or an orientation that is not a
symmetry) comes within the ambiguity margin — then the status is ``ambiguous`` and no pose is
given — unless the data prefer the best decisively: re-verified densely, the rival has more pixels
against it than the best by a calibrated number of Poisson standard deviations (:func:`paired_z`;
a stricter bound for a rival on another cluster, which may be an identical twin whose fit is
poorer)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .camera import Intrinsics
from .discriminate import pose_z, shape_z
from .model import ObjectModel, rotation_error_deg
from .uncertainty import yaw_sigma_deg
from .verified_params import VerifiedParams
from .verify import ModelRenderer, Verdict, lookalikes, segment_explained, verify

STATUSES = ("ok", "ambiguous", "object not found", "empty frame")


class Hypothesis(NamedTuple):
    """A refined pose, its verdict, the cluster it came from, that cluster's pixels and the
    fraction of the cluster's points the pose explains (:func:`segment_explained`)."""

    T_camera_object: np.ndarray
    verdict: Verdict
    cluster: int
    segment: np.ndarray
    explained: float = 1.0


class Rival(NamedTuple):
    """A distinct rival of the best hypothesis: its score, whether it is another pose of the same
    object (:meth:`Decider.apart`), the paired and rate evidence against it
    (:func:`paired_z`, :func:`rate_z`; for another pose of the same object ``z`` is
    :func:`coopkin.vision.discriminate.pose_z`), for a rival elsewhere how decisively a look-alike
    explains its place beyond what one explains at the best's (:meth:`Decider.lookalike_z` there,
    less the best's when positive: two places that a look-alike fits tell nothing), the pixels it shows
    (:attr:`Verdict.shown`) per pixel the best's pose covers, and itself."""

    score: float
    same: bool
    z: float = 0.0
    rate_z: float = 0.0
    other_z: float = 0.0
    shown: float = 1.0
    hypothesis: Hypothesis | None = None


class Verified(NamedTuple):
    """Outcome: ``status`` (one of :data:`STATUSES`), the pose only when ok, the best score and
    coverage, the best distinct rival's score, the time [s], hypotheses verified, the support
    plane (n, d) in the camera frame when one was found, the best hypothesis, how decisively the
    data prefer it to that rival (:func:`paired_z`; 0 when there is none) and whether the rival
    is another pose of the same object (:meth:`Decider.apart`) rather than an object
    elsewhere, the rate test against it (:func:`rate_z`), every hypothesis (best score first) and
    the depth of the best's centre [m], the rival's :attr:`Rival.other_z`, and every rival (the
    best distinct pose of the same object, the best one elsewhere); the rival reported is the one
    that made the answer ambiguous, else the best-scored; and the best's expected yaw error
    (:func:`coopkin.vision.uncertainty.yaw_sigma_deg`) [deg]."""

    status: str
    T_camera_object: np.ndarray | None
    score: float
    coverage: float
    rival_score: float
    time_s: float
    candidates: int
    plane: np.ndarray | None
    best: Hypothesis | None = None
    rival_z: float = 0.0
    rival_same: bool = False
    rival_rate_z: float = 0.0
    hypotheses: tuple[Hypothesis, ...] = ()
    depth_m: float = 0.0
    rival_other_z: float = 0.0
    rivals: tuple[Rival, ...] = ()
    yaw_sigma_deg: float = 0.0


def paired_z(best: Verdict, rival: Verdict) -> float:
    """How many standard deviations (Poisson) the rival's evidence against exceeds the best's, both
    verified densely: two poses of one object (a flip, a near symmetry) differ in the pixels where
    one of them is contradicted."""
    return (rival.against - best.against) / float(np.sqrt(rival.against + best.against + 1.0))


def rate_z(best: Verdict, rival: Verdict) -> float:
    """How many standard deviations the rival's rate of evidence against (per compared pixel)
    exceeds the best's (two-proportion test): an object elsewhere seen with more pixels, as a
    twin may be, has more pixels against it at the same rate."""
    n1, n2 = best.agree + best.against, rival.agree + rival.against
    if n1 <= 0 or n2 <= 0:
        return 0.0
    pooled = (best.against + rival.against) / (n1 + n2)
    se = np.sqrt(max(pooled * (1 - pooled), 1e-12) * (1 / n1 + 1 / n2))
    return float((rival.against / n2 - best.against / n1) / se)


def decide(score: float, coverage: float, rival: float, params: VerifiedParams, rival_z: float = 0.0,
           rival_same: bool = False, rival_rate_z: float = 0.0, depth_m: float = 0.0,
           rival_other_z: float = 0.0, rival_shown: float = 1.0, yaw_sigma_deg: float = 0.0) -> str:
    """Status of the best hypothesis given its score, visible coverage, best distinct rival's score,
    how decisively the data prefer the best to that rival and whether the rival is another pose
    of the same object (:func:`paired_z` against ``decisive_z``) or an object elsewhere, which may
    be a twin seen with more or fewer pixels (:func:`rate_z` against ``decisive_z_elsewhere``).
    Beyond ``far_m`` the margin and both bounds grow in proportion to the best's depth ``depth_m``
    [m] (the noise grows faster than the pixels shrink: a far difference is less certain). A rival
    elsewhere that a look-alike explains by ``other_object_z`` more decisively than the model
    (``rival_other_z``: :attr:`Rival.other_z`) is another object, not a twin: it does not make the
    answer ambiguous; nor does one that shows fewer than ``min_shown`` pixels per pixel of the
    best's pose (``rival_shown``): no camera tells what it is, and so little of it is no equal
    candidate. A best whose yaw the data fix to no better than ``max_yaw_sigma_deg`` (one standard
    deviation, ``yaw_sigma_deg``) is too uncertain to be ok: ambiguous."""
    if score < params.ok_score or coverage < params.min_coverage:
        return "object not found"
    if yaw_sigma_deg > params.max_yaw_sigma_deg:
        return "ambiguous"
    far = max(1.0, depth_m / params.far_m)
    close = rival >= score - far * params.ambiguity_margin or rival >= params.rival_floor
    z, bound = (rival_z, params.decisive_z) if rival_same else (rival_rate_z, params.decisive_z_elsewhere)
    other_object = rival_other_z >= params.other_object_z or rival_shown < params.min_shown
    if close and not rival_same and other_object:
        return "ok"
    if close and z < far * bound:
        return "ambiguous"
    return "ok"


def decide_rivals(score: float, coverage: float, rivals: Sequence[Rival], params: VerifiedParams,
                  depth_m: float = 0.0, yaw_sigma_deg: float = 0.0) -> tuple[str, Rival | None]:
    """:func:`decide` against every rival: ambiguous when any one is close and not decisively
    beaten (that rival is returned with the status), or when the yaw is too uncertain."""
    alone = decide(score, coverage, 0.0, params, yaw_sigma_deg=yaw_sigma_deg)
    if alone != "ok":
        return alone, None
    for r in rivals:
        status = decide(score, coverage, r.score, params, r.z, r.same, r.rate_z, depth_m, r.other_z, r.shown)
        if status != "ok":
            return status, r if status == "ambiguous" else None
    return "ok", None


class Decider:
    """Picks the best hypothesis and its rivals, and decides its status (:func:`decide_rivals`)."""

    def __init__(self, model: ObjectModel, params: VerifiedParams, renderer: ModelRenderer) -> None:
        self.model = model
        self.params = params
        self.renderer = renderer
        self.diag = float(np.linalg.norm(model.extent))
        self.lookalikes = lookalikes(model, params.lookalike_step, params.verify)

    def distinct(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether two poses differ by more than the distinctness bounds (modulo symmetry)."""
        dp = 1e3 * float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
        dr = rotation_error_deg(a[:3, :3], b[:3, :3], self.model.symmetries)
        return dp > self.params.distinct_mm or dr > self.params.distinct_deg

    def _lookalike(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None) -> bool:
        """Whether an object 20 mm off in one dimension fits the data better than the model: a
        score higher by ``lookalike_margin`` and decisively less evidence against it
        (:func:`paired_z` at least ``lookalike_z``; a few dropouts on one face are not decisive)."""
        p, v = self.params, h.verdict
        return any(w.score > v.score + p.lookalike_margin and paired_z(w, v) >= p.lookalike_z
                   for w in self._lookalike_verdicts(h, depth, K, plane))

    def _lookalike_verdicts(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None):
        """The look-alikes' verdicts at ``h``'s pose, one at a time, at the pixel stride of ``h``'s
        own verdict (a bigger look-alike would otherwise be verified on a coarser grid, and
        :func:`paired_z` compares counts)."""
        return (verify(r, depth, K, h.T_camera_object, plane, segment=h.segment, stride=h.verdict.stride)
                for r in self.lookalikes)

    def lookalike_z(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None) -> float:
        """How decisively a look-alike 20 mm off in one dimension explains ``h``'s place better than
        the model (:func:`coopkin.vision.discriminate.shape_z` on ``shape_rays`` pixels: the depth
        residuals where their renders differ; negative: none does). Far away a 20 mm longer face
        lies inside the agreement tolerance, so counting agreeing pixels could not tell."""
        return shape_z(self.renderer, self.lookalikes, depth, K, h.T_camera_object, plane, h.segment,
                       self.params.shape_rays)

    def apart(self, a: Hypothesis, b: Hypothesis) -> bool:
        """Whether two hypotheses are more than half the model's diagonal apart: not two poses of one
        object (those may differ by a flip), though an object behind another may share its pixels."""
        return float(np.linalg.norm(a.T_camera_object[:3, 3] - b.T_camera_object[:3, 3])) > 0.5 * self.diag

    def _challengers(self, hyps: list[Hypothesis], best: Hypothesis, rival: Hypothesis | None,
                     depth: np.ndarray, K: Intrinsics, plane: np.ndarray | None,
                     clouds: list[np.ndarray]) -> Hypothesis | None:
        """The rival after trying harder on the other segments (apart from the best's: another
        cluster, half the model's diagonal away) whose
        best hypothesis scores within ``challenge_window`` of the best, at most
        ``challenge_segments`` of them, best first (:meth:`_challenge`): one that then explains
        its segment and is not a look-alike outscores the rival found so far."""
        p, seen, tried = self.params, set(), 0
        for h in hyps:
            if tried >= p.challenge_segments or h.verdict.score < best.verdict.score - p.challenge_window:
                break
            if plane is None or h.cluster in seen or h.cluster == best.cluster or not self.apart(h, best):
                continue
            seen.add(h.cluster)
            tried += 1
            c = self._challenge(h, depth, K, plane, clouds[h.cluster])
            if (c.explained >= p.min_explained and (rival is None or c.verdict.score > rival.verdict.score)
                    and not self._lookalike(c, depth, K, plane)):
                rival = c
        return rival

    def _challenge(self, h: Hypothesis, depth: np.ndarray, K: Intrinsics, plane: np.ndarray,
                   points: np.ndarray) -> Hypothesis:
        """``h`` slid along the support plane along each of the model's horizontal axes, by steps of
        ``challenge_step`` up to ``challenge_reach`` [m] (a look-alike differs by up to 60 mm), the
        best placement (compared on ``prescore_rays`` pixels, the best three verified in full): a
        look-alike whose differing end is hidden is explained by the object anchored at its seen
        end, not centred on it as its footprint was."""
        p, T0, n, placed = self.params, h.T_camera_object, plane[:3], [h.T_camera_object]
        n_steps = round(p.challenge_reach / p.challenge_step)
        steps = [p.challenge_step * i for i in range(-n_steps, n_steps + 1) if i]
        for k in range(3):
            a = T0[:3, k] - (T0[:3, k] @ n) * n
            if np.linalg.norm(a) < 0.5:
                continue
            for step in steps:
                T = T0.copy()
                T[:3, 3] += step * a / np.linalg.norm(a)
                placed.append(T)
        coarse = [verify(self.renderer, depth, K, T, plane, p.prescore_rays, h.segment).score for T in placed]
        full = [(verify(self.renderer, depth, K, placed[i], plane, segment=h.segment), i)
                for i in np.argsort(coarse)[::-1][:3]]
        v, i = max(full, key=lambda x: x[0].score)
        if v.score <= h.verdict.score:
            return h
        T = placed[i]
        return Hypothesis(T, v, h.cluster, h.segment, segment_explained(self.renderer, points, K, T, plane))

    def outcome(self, hyps: list[Hypothesis], plane: np.ndarray | None, elapsed: float,
                depth: np.ndarray, K: Intrinsics, clouds: list[np.ndarray]) -> Verified:
        """The best of ``hyps`` (found in ``depth``, from the segments ``clouds``), its distinct
        rivals and its status; ``elapsed`` [s] is reported as the time."""
        p = self.params
        if not hyps:
            return Verified("object not found", None, 0.0, 0.0, 0.0, elapsed, 0, plane)
        hyps = sorted(hyps, key=lambda h: -h.verdict.score)
        # Best first, each checked until the best and its best distinct rival are both this object:
        # a pose that leaves part of its segment unexplained is not (part of a bigger object, or a
        # wrong pose), nor one that a look-alike explains better (those within ``lookalike_window``
        # of the best; at most ``lookalike_checks`` dropped). The window does not depend on the
        # decision's thresholds, so they can be calibrated on recorded trials.
        best: Hypothesis | None = None
        rivals: dict[bool, Hypothesis] = {}  # the best distinct pose of the same object, and elsewhere
        dropped = 0
        for h in hyps:
            if best is not None and (not self.distinct(h.T_camera_object, best.T_camera_object)
                                     or (not self.apart(h, best)) in rivals):
                continue
            relevant = best is None or h.verdict.score >= best.verdict.score - p.lookalike_window
            if h.explained < p.min_explained:
                continue
            if relevant and dropped < p.lookalike_checks and self._lookalike(h, depth, K, plane):
                dropped += 1
                continue
            if best is None:
                best = h
                continue
            rivals[not self.apart(h, best)] = h
            if len(rivals) == 2:
                break
        if best is None:
            return Verified("object not found", None, 0.0, 0.0, 0.0, elapsed, len(hyps), plane)
        if False not in rivals or rivals[False].verdict.score < best.verdict.score - p.ambiguity_margin:
            challenger = self._challengers(hyps, best, rivals.get(False), depth, K, plane, clouds)
            if challenger is not None:
                rivals[False] = challenger
        T = best.T_camera_object
        depth_m = float((T[:3, :3] @ self.renderer.centre + T[:3, 3])[2])
        dense = verify(self.renderer, depth, K, T, plane, p.paired_rays, best.segment) if rivals else None
        out = [self._rival(best, dense, h, same, depth, K, plane) for same, h in sorted(rivals.items())]
        s, cov = best.verdict.score, best.verdict.coverage
        yaw = yaw_sigma_deg(self.renderer, depth, K, T, plane, best.segment) if plane is not None else 0.0
        status, top = decide_rivals(s, cov, out, p, depth_m, yaw)
        pose = T if status == "ok" else None
        # The rival reported: the one that made the answer ambiguous, else the best-scored.
        top = top or max(out, key=lambda x: x.score, default=Rival(0.0, False))
        return Verified(status, pose, s, cov, top.score, elapsed, len(hyps), plane, best, top.z, top.same,
                        top.rate_z, tuple(hyps), depth_m, top.other_z, tuple(out), yaw)

    def _rival(self, best: Hypothesis, dense: Verdict, h: Hypothesis, same: bool, depth: np.ndarray,
               K: Intrinsics, plane: np.ndarray | None) -> Rival:
        """A rival's evidence against the best: both verified densely (``dense``: the best's); for
        another pose of the same object the likelihood ratio of the depth image under the two
        (:func:`coopkin.vision.discriminate.pose_z`: the L block's half turn differs by 20 mm, inside
        the agreement tolerance far away, mostly on its silhouette), for a rival elsewhere the
        paired evidence and the look-alikes' evidence at both places (:attr:`Rival.other_z`), and
        the pixels it shows."""
        v = verify(self.renderer, depth, K, h.T_camera_object, plane, self.params.paired_rays, h.segment)
        other = 0.0
        if same:
            z = pose_z(self.renderer, depth, K, best.T_camera_object, h.T_camera_object, plane,
                       self.params.paired_rays)
        else:
            z = paired_z(dense, v)
            other = self.lookalike_z(h, depth, K, plane) - max(0.0, self.lookalike_z(best, depth, K, plane))
        shown = v.shown / max(dense.rendered * dense.stride**2, 1)
        return Rival(h.verdict.score, same, z, rate_z(dense, v), other, shown, h)
