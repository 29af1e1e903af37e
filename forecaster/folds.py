"""Cross-validation splits by subject.

Folds are numbered 0..4. With exactly the subjects S01..S10 the paper's five folds are used,
in the paper's order (test / validation): fold 0 (S08, S09 / S02), 1 (S04, S06 / S03),
2 (S02, S07 / S09), 3 (S03, S05 / S04), 4 (S01, S10 / S05).

Otherwise (any other set of n >= 3 subjects) a leave-subjects-out rule: sort the subjects;
t = max(1, round(n / 5)) test subjects per fold; fold k (0..4) tests the t subjects starting
at position k * t (wrapping around), validates on the next subject after them, and trains
on the rest. With n = 3: fold 0 tests s1 and validates on s2, fold 1 tests s2 / s3, fold 2
tests s3 / s1, and folds 3, 4 repeat folds 0, 1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from forecaster.errors import ConfigError

PAPER_SUBJECTS = tuple(f"S{i:02d}" for i in range(1, 11))
PAPER_FOLDS: dict[int, tuple[tuple[str, ...], str]] = {
    0: (("S08", "S09"), "S02"),
    1: (("S04", "S06"), "S03"),
    2: (("S02", "S07"), "S09"),
    3: (("S03", "S05"), "S04"),
    4: (("S01", "S10"), "S05"),
}
N_FOLDS = 5


@dataclass(frozen=True)
class Split:
    train: tuple[str, ...]
    val: tuple[str, ...]
    test: tuple[str, ...]
    rule: str  # "paper" or "leave-subjects-out"


def fold_split(subjects: Iterable[str], fold: int) -> Split:
    """The subjects of each part for ``fold`` (0..4); see the module docstring."""
    subs = sorted(set(subjects))
    if fold not in range(N_FOLDS):
        raise ConfigError(f"fold must be 0..{N_FOLDS - 1}, got {fold}")
    if tuple(subs) == PAPER_SUBJECTS:
        test, val = PAPER_FOLDS[fold]
        train = tuple(s for s in subs if s not in test and s != val)
        return Split(train, (val,), tuple(test), "paper")
    n = len(subs)
    if n < 3:
        raise ConfigError(f"need at least 3 subjects for train/val/test folds, got {subs}")
    t = max(1, round(n / 5))
    start = (fold * t) % n
    test = tuple(subs[(start + i) % n] for i in range(t))
    val = (subs[(start + t) % n],)
    train = tuple(s for s in subs if s not in test and s not in val)
    return Split(train, val, test, "leave-subjects-out")
