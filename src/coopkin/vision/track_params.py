"""The particle tracker's parameters and the constants of its depth likelihood
(:class:`coopkin.vision.tracker.ParticleTracker`)."""

from __future__ import annotations

from dataclasses import dataclass

#: Log-likelihood of a point whose pixel shows nothing there (or outside the image), and of one that
#: is hidden behind an occluder or has no depth (a neutral value close to a good match's).
LL_MISS = -4.5
LL_HIDDEN = -1.0
#: The points of one particle are correlated; their summed log-likelihood is scaled to this many
#: independent measurements.
TEMPERATURE_POINTS = 30.0


@dataclass(frozen=True)
class TrackerParams:
    """Particles, motion noise per frame ([m], [rad]), likelihood widths [m] (depth and occlusion
    margin, both widened where ``sigma_depth_per_m2`` z^2 exceeds ``sigma_depth``), visible points used,
    the ICP measurement (its information: the ICP's Gauss-Newton matrix scaled to ``icp_points``
    independent points with the fit's residual, at least ``icp_noise_floor`` [m], plus the widest
    noise ``icp_sigma_position`` / ``icp_sigma_rotation`` ([m], [rad]) in every direction; a
    particle beyond ``icp_gate`` standard deviations gets the gate's weight, so a wrong fit cannot
    outvote the depth image) and the fraction of particles drawn around it,
    loss threshold (fraction of matching points) and frames before declaring loss; every
    ``verify_every`` frames (every frame for the first ``probation_frames`` after a start or a
    re-localization) the estimate is verified against the whole depth image
    (:func:`coopkin.vision.verify.verify`, ``verify_rays`` pixels) and ``verify_frames`` checks in a
    row scoring below ``verify_score`` (the localizer's score scale) call a global localization
    near it: a pose more than ``distinct_mm`` / ``distinct_deg`` away replaces it (a consistent but
    wrong pose: a flip, an offset, a look-alike), the same pose confirms it and lowers the
    rejection threshold to ``confirm_margin`` below the confirmed score (something touching the
    object, such as the gripper's pads, that the verification cannot explain), none declares it
    lost unless at least ``keep_match`` of the visible model points still match (then the
    localization is asked again after the next ``verify_frames`` failing checks). The ICP is robust
    (a pass within ``refine_coarse``, then within ``refine_distance`` [m]),
    on at most ``refine_points`` measured points, none of them within ``plane_margin`` +
    ``plane_margin_per_m2`` z^2 [m] of the support plane (z: the point's depth [m]). With ``outline``,
    a translation whose ICP information is below ``weak_ratio`` of the strongest is set by the
    outline of the object's image (``outline_rays`` pixels; an offset beyond ``search_range`` [m] is
    not trusted), which adds ``outline_sigma`` [m] of information along it. A score in between and
    ``confident_score`` runs a global localization every ``recheck_every`` checks: a distinct pose
    found "ok" with a higher score replaces the estimate (a look-alike that fits almost as well).
    On the first frame after a start or a re-localization and every ``explain_every`` frames, the
    fraction of the measured points near the estimate (at most ``explain_points``) that the model
    explains there (:func:`coopkin.vision.verify.segment_explained`) is checked: below
    ``min_explained`` the model's other distinct axis turns at the same place are refined
    (:mod:`coopkin.vision.track_rivals`), and the one explaining the most replaces the estimate when
    it explains at least ``min_explained`` and ``rival_gain`` more, and verifies above the rejection
    threshold (a turned pose whose fit the depth image alone does not reject). A check that
    rejects the estimate first tries it moved by each of ``slide_offsets`` [m] along the
    translation the frame's ICP left weak (below ``weak_ratio``): the best, when it verifies
    ``slide_gain`` higher, moves the estimate and the particles (a fit that slid along a face the
    camera barely sees, its far end hidden). Every ``settle_every`` frames, once the support plane
    is known, the estimate set resting on it (:func:`coopkin.vision.track_rivals.settled`) is
    verified against the frame's ICP measurement (not set resting) with ``settle_rays`` pixels
    (finer than ``verify_rays``; the cost is spread over the frames between): when it verifies at
    least as well, the estimate and the particles are set resting, and so are the ICP measurement
    and the estimate of every frame up to the next such check (a tilt and a lift the ICP keeps
    where an occluder hides the faces that would correct them, which the finer verification sees).
    A pose more than ``settle_deg`` of tilt or ``settle_height`` [m] of height from resting (a
    lifted object) is never set resting."""

    particles: int = 200
    sigma_position: float = 0.001
    sigma_rotation: float = 0.004
    sigma_depth: float = 0.006
    sigma_depth_per_m2: float = 0.0025
    occlusion_margin: float = 0.015
    model_points: int = 120
    velocity_gain: float = 0.3
    icp_sigma_position: float = 0.0015
    icp_sigma_rotation: float = 0.01
    icp_inject: float = 0.05
    icp_points: float = 30.0
    icp_noise_floor: float = 0.001
    icp_gate: float = 4.0
    outline: bool = True
    weak_ratio: float = 0.15
    search_range: float = 0.008
    outline_rays: int = 3000
    outline_sigma: float = 0.001
    refine: bool = True
    refine_iterations: int = 8
    refine_distance: float = 0.012
    refine_coarse: float = 0.025
    plane_margin: float = 0.003
    plane_margin_per_m2: float = 0.0025
    roi_stride: int = 2
    refine_points: int = 1000
    refine_tolerance: float = 2e-5
    lost_fraction: float = 0.35
    keep_match: float = 0.6
    lost_frames: int = 3
    max_speed: float = 0.5
    verify_every: int = 3
    probation_frames: int = 15
    verify_score: float = 0.92
    verify_frames: int = 3
    verify_rays: int = 1500
    confident_score: float = 0.97
    recheck_every: int = 5
    confirm_margin: float = 0.05
    distinct_mm: float = 10.0
    distinct_deg: float = 5.0
    explain_every: int = 10
    explain_points: int = 400
    min_explained: float = 0.975
    rival_gain: float = 0.03
    slide_offsets: tuple[float, ...] = (-0.012, -0.008, -0.004, 0.004, 0.008, 0.012)
    slide_gain: float = 0.03
    settle_every: int = 6
    settle_deg: float = 8.0
    settle_height: float = 0.008
    settle_rays: int = 20000
    seed: int = 0
