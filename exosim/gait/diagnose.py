"""The reference walk's thigh pattern, checked without physics (seconds, not a minute).

The online MHE detector (:class:`exosim.strides.mhe.OnlineMheDetector`) confirms the first
trough of a stance's thigh angle. Where the stance thigh has a flat or double trough, that
first trough is not the true MHE (the stance's minimum) and the detection misses it, in
physics and in the closed loop's phase estimate alike. Those troughs are already in the
reference kinematics, so they can be measured there: the detector runs on the reference's
own noiseless thigh angle and is scored against that angle's minimum in each planned stance
(:func:`exosim.gait.truth.mhe_times`, the same definition as the walk's ground truth).

Measured on route.yaml, S01..S10: at code 95fcfd0, 0.73 of the reference's MHEs were found
(misses by stance: SD 105, RD 101, LW 63, RA 34, SA 17; in physics the detector on the IMU
found 0.59-0.84 per subject). With the detector's recent-low depth check: 0.78 (SD 96,
RD 101, RA 34, LW 15, SA 17); and with the true MHE allowed 0.1 s past toe off as well:
0.76 (SD 96, RD 109, RA 47, LW 20, SA 20). With the ramp pelvis
(``exosim.gait.reference._MID_STANCE_RISE``): 0.86 (SD 95, RD 26, RA 14, LW 18, SA 20).
With the thigh-led push-off on level ground and ramp descent
(``exosim.gait.reference._thigh_led_push``) and the detector's 0.2 deg timed rise: 0.89
(SD 88, SA 20, RA 11, LW 8, RD 1). With the detector's 15 deg angle limit (2026-12-22): 0.92
(SD 57, SA 28, RA 11, RD 1; the reference's stair-ascent minima lie near +10..+15 deg, the
physics' near 0); in physics 0.94.

``exosim scenario reference FILE [--subject ID] [--seed N]`` prints both checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.gait.reference import ReferenceTrajectory, thigh_cycles, thigh_stats
from exosim.gait.summary import MHE_MAX_DELAY_S
from exosim.gait.truth import MHE_PRE_CONTACT_S, mhe_times
from exosim.strides.mhe import EventScore, detect_online, score_confirmations

import numpy as np

RATE_HZ = 100.0  # the thigh IMUs' rate: the detector sees the reference at this rate


def stance_trough_score(
    t: np.ndarray,
    thigh_deg: np.ndarray,
    contacts: np.ndarray,
    toe_offs: np.ndarray,
    max_delay_s: float = MHE_MAX_DELAY_S,
) -> EventScore:
    """The online MHE detector on one leg's thigh angle ``thigh_deg`` (deg, sampled at
    ``t``, s) against that angle's minimum in each stance [contact, toe off] (s): a stance
    whose first trough is not its lowest is a miss."""
    truth = mhe_times(t, thigh_deg, np.asarray(contacts, float), np.asarray(toe_offs, float))
    events = detect_online(t, thigh_deg)
    return score_confirmations([e.t_confirmed for e in events], truth, max_delay_s)


@dataclass(frozen=True)
class ReferenceCheck:
    """``recall``/``precision``: both legs pooled; ``missed``: missed MHEs per label of the
    stance they fall in; ``thigh``: per terrain label the reference's thigh statistics (deg,
    :func:`exosim.gait.reference.thigh_stats`, zeroed at quiet standing like the IMUs;
    strides cut at the planned MHEs)."""

    recall: float
    precision: float
    n_true: int
    missed: dict[str, int]
    thigh: dict[str, dict[str, float]]


def check_reference(ref: ReferenceTrajectory) -> ReferenceCheck:
    """Trough check and thigh statistics of a reference (see the module docstring)."""
    t = np.arange(0.0, ref.t_end, 1.0 / RATE_HZ)
    thigh = ref.sample_many(t).thigh_deg
    n_true = n_det = n_match = 0
    missed: dict[str, int] = {}
    for k, side in enumerate(cv.SIDES):
        steps = [f for f in ref.plan.of_side(side) if not f.standing]
        on = np.array([f.t_contact for f in steps])
        off = np.array([f.t_toe_off for f in steps])
        sc = stance_trough_score(t, thigh[:, k], on, off[np.isfinite(off)])
        n_true, n_det, n_match = n_true + sc.n_true, n_det + sc.n_detected, n_match + sc.n_matched
        for g in sc.missed:
            # the stance whose window (from MHE_PRE_CONTACT_S before contact) holds it
            j = max(int(np.searchsorted(on, g + MHE_PRE_CONTACT_S)) - 1, 0)
            missed[steps[j].label] = missed.get(steps[j].label, 0) + 1
    # zeroed at quiet standing, as the IMU's on-board angle and gait.md's bands are
    zero = float(np.mean(thigh[0]))
    stats = {lab: thigh_stats(c - zero) for lab, c in thigh_cycles(ref).items()}
    return ReferenceCheck(
        recall=n_match / n_true if n_true else math.nan,
        precision=n_match / n_det if n_det else math.nan,
        n_true=n_true,
        missed=dict(sorted(missed.items())),
        thigh={lab: stats[lab] for lab in cv.TERRAIN_LABELS if lab in stats},
    )
