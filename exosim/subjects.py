"""Virtual subjects: body size and gait style.

Ten built-in subjects ``S01``..``S10`` were drawn once from the paper's population
(6 male, 4 female, height 1.724 +- 0.107 m, BMI 20-26 kg/m^2) and are fixed here, so that
``S03`` is the same person forever. Gait traits are seeded per subject from the same draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from exosim.errors import SubjectError

Sex = Literal["male", "female"]

HEIGHT_RANGE_M = (1.40, 2.10)
MASS_RANGE_KG = (35.0, 150.0)
BMI_RANGE = (15.0, 45.0)


@dataclass(frozen=True)
class GaitStyle:
    """Per-subject gait traits. Speeds m/s, cadence steps/min, scales dimensionless."""

    level_speed_mps: float = 1.25  # self-selected level speed (healthy adults 1.0-1.5)
    stair_speed_mps: float = 0.45  # horizontal speed on stairs (~0.4-0.5 in people)
    step_length_scale: float = 1.0  # step length relative to the height-based norm
    amplitude_scale: float = 1.0  # scales sagittal joint excursions
    variability: float = 0.03  # stride-to-stride coefficient of variation


@dataclass(frozen=True)
class Subject:
    """A person: height m, mass kg, sex (selects de Leva's segment fractions), gait style."""

    id: str
    height_m: float
    mass_kg: float
    sex: Sex
    age_y: float = 22.0
    style: GaitStyle = field(default_factory=GaitStyle)

    def __post_init__(self) -> None:
        validate_body(self.height_m, self.mass_kg, self.sex, where=self.id)

    @property
    def bmi(self) -> float:
        return self.mass_kg / self.height_m**2


def validate_body(height_m: float, mass_kg: float, sex: str, where: str = "subject") -> None:
    """Raise SubjectError unless the body is humanly possible (ranges quoted in the message)."""
    lo, hi = HEIGHT_RANGE_M
    if not lo <= height_m <= hi:
        raise SubjectError(f"{where}: height {height_m} m is outside {lo}-{hi} m")
    lo, hi = MASS_RANGE_KG
    if not lo <= mass_kg <= hi:
        raise SubjectError(f"{where}: mass {mass_kg} kg is outside {lo}-{hi} kg")
    bmi = mass_kg / height_m**2
    lo, hi = BMI_RANGE
    if not lo <= bmi <= hi:
        raise SubjectError(
            f"{where}: BMI {bmi:.1f} kg/m^2 (mass {mass_kg} kg at height {height_m} m) "
            f"is outside {lo}-{hi}"
        )
    if sex not in ("male", "female"):
        raise SubjectError(f"{where}: sex must be 'male' or 'female', got {sex!r}")


def _s(id_, h, m, sex, age, speed, stair, step, amp, var):
    return Subject(id_, h, m, sex, age, GaitStyle(speed, stair, step, amp, var))


# id, height m, mass kg, sex, age y, level speed, stair speed, step scale, amplitude, variability
BUILTIN: dict[str, Subject] = {
    s.id: s
    for s in (
        _s("S01", 1.78, 70.0, "male", 22.0, 1.30, 0.46, 1.00, 1.00, 0.030),
        _s("S02", 1.62, 55.6, "female", 21.0, 1.20, 0.42, 0.98, 1.03, 0.035),
        _s("S03", 1.84, 79.6, "male", 24.0, 1.35, 0.48, 1.02, 0.97, 0.025),
        _s("S04", 1.70, 74.9, "male", 20.0, 1.22, 0.44, 0.97, 0.98, 0.030),
        _s("S05", 1.66, 56.2, "female", 23.0, 1.25, 0.45, 1.01, 1.02, 0.030),
        _s("S06", 1.88, 81.3, "male", 25.0, 1.38, 0.47, 1.03, 1.00, 0.028),
        _s("S07", 1.59, 57.6, "female", 19.0, 1.15, 0.41, 0.99, 1.04, 0.038),
        _s("S08", 1.74, 65.4, "male", 21.0, 1.28, 0.45, 1.00, 1.01, 0.032),
        _s("S09", 1.60, 61.2, "female", 22.0, 1.18, 0.43, 0.98, 0.99, 0.034),
        _s("S10", 1.83, 83.1, "male", 21.0, 1.32, 0.46, 1.01, 0.96, 0.027),
    )
}


def get_subject(id_: str) -> Subject:
    """The built-in subject ``id_`` (``"S01"``..``"S10"``)."""
    try:
        return BUILTIN[id_]
    except KeyError:
        raise SubjectError(
            f"unknown subject {id_!r}; built-in subjects are {', '.join(BUILTIN)}"
        ) from None


def custom_subject(
    height_m: float, mass_kg: float, sex: Sex, id_: str = "custom", **style: float
) -> Subject:
    """A subject given inline (e.g. in a scenario file), with optional gait-style overrides."""
    return Subject(id_, float(height_m), float(mass_kg), sex, style=replace(GaitStyle(), **style))


def parse_subject_list(text: str) -> list[str]:
    """``"S01..S10"`` or ``"S01,S03"`` -> list of subject ids (each checked)."""
    text = text.strip()
    if ".." in text:
        a, b = text.split("..", 1)
        ids = list(BUILTIN)
        if a not in BUILTIN or b not in BUILTIN:
            raise SubjectError(f"subject range {text!r}: both ends must be in {ids[0]}..{ids[-1]}")
        i, j = ids.index(a), ids.index(b)
        if i > j:
            raise SubjectError(f"subject range {text!r} runs backwards")
        return ids[i : j + 1]
    out = [t.strip() for t in text.split(",") if t.strip()]
    if not out:
        raise SubjectError("empty subject list")
    for t in out:
        get_subject(t)
    return out
