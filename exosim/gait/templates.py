"""Per-terrain, phase-indexed joint-angle templates of one stride of one leg.

Phase ``phi`` in [0, 1): 0 = maximum hip extension (MHE) of that leg, 1 = the next MHE
(``shared/reference/gait.md``). Every channel is a smooth periodic curve stored as a
truncated Fourier series, in degrees:

- ``thigh``: thigh inclination from vertical, + = knee forward, 0 at quiet standing
  (:func:`exosim.conventions.thigh_angle`). The hip joint angle follows from it:
  ``hip_flex = thigh + pelvis_tilt`` (pelvis tilt + = anterior, i.e. the pelvis pitches
  forward about world +y; the thigh's world angle is ``hip_flex - pelvis_tilt``).
- ``knee``: knee flexion (+ = flexion), ``ankle``: dorsiflexion (+ = toes up),
- ``pelvis_tilt``: anterior pelvic tilt relative to standing (both legs' curves averaged),
- ``trunk``: trunk lean forward from vertical (world),
- ``pelvis_list``: the own side's hip up (+), ``pelvis_yaw``: own hip forward (+),
- ``hip_add``: hip adduction, ``shoulder``: the own arm's flexion, ``elbow``: elbow flexion.

Sources
-------
- LW: the shipped myoassist level-walking curves (github.com/neumovelab/myoassist,
  ``ctrl_optim/optim/ref_data/ref_kinematics_radians.csv``, Apache-2.0), converted with the
  conventions of ``shared/reference/gait-data/README.md`` and rotated so MHE is phase 0
  (``data/lw_myoassist_mhe.csv``). The hip curve is used as the thigh curve (pelvis tilt
  moves only ~+-1.5 deg in level walking).
- SA, SD: Bovi et al. 2011 (Gait & Posture 33:6-13) peak values and timings: SA thigh peak
  ~60 deg at foot contact, minimum ~-6 at 63 % from contact, toe off at 67 %; SD peak ~30 at
  85 %, minimum +6 at 36 %, toe off at 68 %; knee flexion ~60 deg at SA contact and ~90 deg
  in SD late stance/early swing, SD forefoot landing with the ankle plantarflexed.
- RA, RD: key values of the literature summarised in gait.md (9 deg reference curves),
  scaled with incline.
Key points (percent of the stride from foot contact, deg) are joined by a periodic cubic
spline and reduced to ``N_HARMONICS`` harmonics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

from exosim.errors import TerrainError
from exosim.gait.footsteps import DUTY, MHE_FRACTION

import numpy as np
from scipy.interpolate import CubicSpline

N_HARMONICS = 10
CHANNELS = (
    "thigh",
    "knee",
    "ankle",
    "pelvis_tilt",
    "trunk",
    "pelvis_list",
    "pelvis_yaw",
    "hip_add",
    "shoulder",
    "elbow",
)
RAMP_REF_DEG = 9.0  # incline of the RA/RD reference curves
DATA_DIR = Path(__file__).parent / "data"

# Bands the gait engine is held to (gait.md): (peak flexion, peak extension, range), deg.
THIGH_BANDS: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "LW": ((25, 35), (-20, -10), (40, 50)),
    "RA": ((32, 50), (-20, -5), (45, 60)),
    "RD": ((18, 30), (-22, -10), (35, 50)),
    "SA": ((55, 70), (-10, 0), (55, 70)),
    "SD": ((25, 35), (0, 10), (18, 30)),
}


@dataclass(frozen=True)
class Template:
    """One stride of one leg: Fourier coefficients per channel and the event phases.

    ``coef[c]`` is ``(2 N + 1,)``: ``[a0, a1..aN, b1..bN]`` of
    ``a0 + sum a_k cos(2 pi k phi) + b_k sin(2 pi k phi)``, deg. ``phase_hs`` and
    ``phase_to`` are the phases of foot contact and toe off.
    """

    label: str
    incline_deg: float
    phase_hs: float
    phase_to: float
    coef: dict[str, np.ndarray]

    def eval(self, channel: str, phi, deriv: int = 0) -> np.ndarray:
        """Channel value (deg) or its ``deriv``-th phase derivative (deg per stride^deriv)."""
        return fourier_eval(self.coef[channel], phi, deriv)

    def eval_all(self, phi) -> dict[str, np.ndarray]:
        # the channels share one basis (same length): its cosines and sines once, not per
        # channel (the same floats as eval)
        lengths = {len(self.coef[c]) for c in CHANNELS}
        if len(lengths) != 1:
            return {c: self.eval(c, phi) for c in CHANNELS}
        c_, s_ = _basis(np.asarray(phi, dtype=float), (lengths.pop() - 1) // 2)
        out = {}
        for ch in CHANNELS:
            k = self.coef[ch]
            n = (len(k) - 1) // 2
            out[ch] = k[0] + c_ @ k[1 : n + 1] + s_ @ k[n + 1 :]
        return out

    def hip_flex(self, phi) -> np.ndarray:
        """Hip flexion, deg: ``thigh + pelvis_tilt``."""
        return self.eval("thigh", phi) + self.eval("pelvis_tilt", phi)

    def thigh_stats(self, n: int = 400) -> tuple[float, float, float]:
        """(peak flexion, peak extension, range) of the thigh curve, deg."""
        th = self.eval("thigh", np.arange(n) / n)
        return float(th.max()), float(th.min()), float(th.max() - th.min())

    def scaled(self, amplitude: float, offset_deg: float = 0.0) -> Template:
        """Sagittal excursions (thigh, knee, ankle, shoulder) scaled about their means."""
        coef = dict(self.coef)
        for c in ("thigh", "knee", "ankle", "shoulder"):
            k = coef[c].copy()
            k[1:] *= amplitude
            if c == "thigh":
                k[0] += offset_deg
            coef[c] = k
        return replace(self, coef=coef)


def _basis(phi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of 2 pi k phi, k = 1..n, shape phi.shape + (n,)."""
    arg = phi[..., None] * (2 * np.pi * np.arange(1, n + 1))
    return np.cos(arg), np.sin(arg)


def fourier_eval(coef: np.ndarray, phi, deriv: int = 0) -> np.ndarray:
    """Evaluate ``[a0, a1..aN, b1..bN]`` (or its phase derivative) at ``phi`` (any shape)."""
    phi = np.asarray(phi, dtype=float)
    n = (len(coef) - 1) // 2
    k = np.arange(1, n + 1)
    w = 2 * np.pi * k
    c, s = _basis(phi, n)
    a, b = coef[1 : n + 1], coef[n + 1 :]
    if deriv == 0:
        return coef[0] + c @ a + s @ b
    if deriv == 1:
        return s @ (-a * w) + c @ (b * w)
    if deriv == 2:
        return c @ (-a * w**2) + s @ (-b * w**2)
    raise ValueError(f"deriv must be 0, 1 or 2, got {deriv}")


def fourier_fit(values: np.ndarray, n: int = N_HARMONICS) -> np.ndarray:
    """Coefficients of the first ``n`` harmonics of uniformly sampled periodic ``values``."""
    m = len(values)
    f = np.fft.rfft(values) / m
    a = 2 * f.real[1 : n + 1]
    b = -2 * f.imag[1 : n + 1]
    return np.concatenate([[f.real[0]], a, b])


def _from_keypoints(points: list[tuple[float, float]], p_mhe: float) -> np.ndarray:
    """Fourier coefficients of a periodic spline through ``(percent from contact, deg)``."""
    ph = np.array([((p - p_mhe) / 100.0) % 1.0 for p, _ in points])
    v = np.array([v for _, v in points], dtype=float)
    o = np.argsort(ph)
    ph, v = ph[o], v[o]
    ph = np.concatenate([ph, [ph[0] + 1.0]])
    v = np.concatenate([v, [v[0]]])
    spl = CubicSpline(ph, v, bc_type="periodic")
    grid = np.arange(256) / 256.0
    return fourier_fit(spl(np.where(grid < ph[0], grid + 1.0, grid)))


def _two_cycle(mean: float, amp: float, shift: float) -> np.ndarray:
    """A + 2-per-stride cosine ``mean + amp cos(4 pi (phi - shift))``."""
    c = np.zeros(2 * N_HARMONICS + 1)
    c[0] = mean
    c[2] = amp * math.cos(4 * math.pi * shift)
    c[N_HARMONICS + 2] = amp * math.sin(4 * math.pi * shift)
    return c


def _one_cycle(mean: float, amp: float, shift: float) -> np.ndarray:
    """``mean + amp cos(2 pi (phi - shift))``."""
    c = np.zeros(2 * N_HARMONICS + 1)
    c[0] = mean
    c[1] = amp * math.cos(2 * math.pi * shift)
    c[N_HARMONICS + 1] = amp * math.sin(2 * math.pi * shift)
    return c


def _common(label: str, coef: dict[str, np.ndarray], trunk: float, tilt: float) -> Template:
    """Add the small channels (pelvis, trunk, frontal plane, arms) to sagittal curves."""
    p_mhe = 100 * MHE_FRACTION[label]
    phs = (1.0 - p_mhe / 100) % 1.0
    pto = (DUTY[label] - p_mhe / 100) % 1.0
    mid_stance = (phs + 0.25) % 1.0
    th = coef["thigh"]
    coef = dict(coef)
    coef.setdefault("pelvis_tilt", _two_cycle(tilt, 1.5, mid_stance))
    coef.setdefault("trunk", _two_cycle(trunk, 1.0, mid_stance))
    coef.setdefault("pelvis_list", _one_cycle(0.0, 3.0, mid_stance))
    coef.setdefault("pelvis_yaw", _one_cycle(0.0, 4.0, phs))
    coef.setdefault("hip_add", _one_cycle(1.0, 3.0, mid_stance))
    shoulder = -0.45 * th.copy()
    shoulder[0] = 0.0
    coef.setdefault("shoulder", shoulder)
    coef.setdefault("elbow", _one_cycle(18.0, 6.0, phs))
    return Template(label, 0.0, phs, pto, coef)


# --- key points (percent of the stride from foot contact, deg) ------------------------------
_SA = {
    "thigh": [(0, 60), (8, 58), (20, 47), (35, 28), (50, 9), (63, -5), (70, -2), (78, 12),
              (86, 35), (93, 53), (97, 59.5)],
    "knee": [(0, 62), (10, 58), (25, 35), (40, 15), (55, 10), (63, 18), (70, 45), (78, 80),
             (84, 92), (92, 80), (97, 68)],
    "ankle": [(0, 8), (15, 15), (35, 12), (50, 5), (60, -8), (68, -18), (76, -5), (85, 10),
              (95, 10)],
}  # fmt: skip
_SD = {
    "thigh": [(0, 19), (10, 13), (22, 8), (36, 6), (50, 10), (62, 17), (70, 23), (78, 28),
              (85, 30), (92, 27), (97, 22)],
    "knee": [(0, 10), (8, 25), (20, 35), (35, 38), (50, 55), (62, 78), (72, 92), (80, 88),
             (88, 55), (95, 20)],
    "ankle": [(0, -22), (8, -5), (25, 8), (45, 15), (60, 22), (68, 12), (78, -8), (88, -22),
              (95, -25)],
}  # fmt: skip
_RA9 = {
    "thigh": [(0, 43), (10, 38), (25, 24), (40, 8), (50, -3), (57, -11), (64, -7), (72, 6),
              (82, 27), (90, 40), (96, 43.5)],
    "knee": [(0, 20), (12, 25), (30, 15), (45, 10), (55, 15), (62, 35), (72, 62), (80, 68),
             (90, 40), (97, 22)],
    "ankle": [(0, 8), (15, 15), (40, 20), (55, 10), (62, -10), (70, -8), (80, 5), (92, 8)],
}  # fmt: skip
_RD9 = {
    "thigh": [(0, 20), (10, 16), (25, 5), (40, -7), (53, -17), (62, -11), (72, 3), (82, 18),
              (90, 22.5), (96, 22)],
    "knee": [(0, 8), (12, 28), (25, 22), (40, 15), (53, 30), (62, 50), (72, 70), (80, 60),
             (90, 25), (97, 10)],
    "ankle": [(0, -8), (10, -10), (30, 5), (50, 12), (60, -12), (70, -15), (85, -5), (95, -8)],
}  # fmt: skip


@cache
def _base(label: str) -> Template:
    if label == "LW":
        d = np.loadtxt(DATA_DIR / "lw_myoassist_mhe.csv", delimiter=",", comments="#")
        knee = d[:, 2] - d[:, 2].min() + 2.0  # the source dips to -1.6 deg; keep >= 2 deg
        coef = {
            "thigh": fourier_fit(d[:, 1]),
            "knee": fourier_fit(knee),
            "ankle": fourier_fit(d[:, 3]),
        }
        trunk = fourier_fit(d[:, 4] - d[:, 4].mean() + 3.0)
        coef["trunk"] = trunk
        return _common("LW", coef, trunk=3.0, tilt=0.0)
    table = {"SA": (_SA, 9.0, 4.0), "SD": (_SD, 3.0, 1.0), "RA": (_RA9, 6.0, 2.0),
             "RD": (_RD9, 2.0, -1.0)}  # fmt: skip
    if label not in table:
        raise TerrainError(f"unknown terrain label {label!r}; expected one of LW SA SD RA RD")
    keys, trunk, tilt = table[label]
    p = 100 * MHE_FRACTION[label]
    coef = {c: _from_keypoints(v, p) for c, v in keys.items()}
    t = _common(label, coef, trunk=trunk, tilt=tilt)
    return replace(t, incline_deg=RAMP_REF_DEG if label in ("RA", "RD") else 0.0)


def ramp_weight(incline_deg: float) -> float:
    """Weight of the 9-deg ramp curve against level walking at ``|incline_deg|``."""
    a = abs(float(incline_deg))
    return float(np.clip(0.4 + 0.6 * a / RAMP_REF_DEG, 0.0, 1.1)) if a > 0.5 else a / 0.5 * 0.4


def blend(a: Template, b: Template, w: float) -> Template:
    """``(1 - w) a + w b``, channel by channel and for the event phases."""
    coef = {c: (1 - w) * a.coef[c] + w * b.coef[c] for c in CHANNELS}
    return Template(
        b.label if w >= 0.5 else a.label,
        (1 - w) * a.incline_deg + w * b.incline_deg,
        (1 - w) * a.phase_hs + w * b.phase_hs,
        (1 - w) * a.phase_to + w * b.phase_to,
        coef,
    )


@cache
def template_for(label: str, incline_deg: float = 0.0) -> Template:
    """The template of terrain ``label``; ramps (RA/RD) at ``|incline_deg|`` degrees."""
    if label in ("RA", "RD"):
        t = blend(_base("LW"), _base(label), ramp_weight(incline_deg))
        return replace(t, label=label, incline_deg=abs(float(incline_deg)))
    return _base(label)


def subject_template(
    label: str, incline_deg: float, amplitude: float, jitter: float = 0.0
) -> Template:
    """Template scaled by the subject's ``amplitude`` and a stride's relative ``jitter``."""
    return template_for(label, round(abs(incline_deg), 1)).scaled(amplitude * (1.0 + jitter))
