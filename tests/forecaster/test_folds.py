import pytest

from forecaster.errors import ConfigError
from forecaster.folds import PAPER_SUBJECTS, fold_split


def test_paper_folds_as_published():
    expect = {0: (("S08", "S09"), "S02"), 1: (("S04", "S06"), "S03"), 2: (("S02", "S07"), "S09"),
              3: (("S03", "S05"), "S04"), 4: (("S01", "S10"), "S05")}  # fmt: skip
    for k, (test, val) in expect.items():
        s = fold_split(PAPER_SUBJECTS, k)
        assert s.rule == "paper" and s.test == test and s.val == (val,)
        assert len(s.train) == 7 and not set(s.train) & set(s.test + s.val)


def test_every_paper_subject_is_tested_once():
    tested = [t for k in range(5) for t in fold_split(PAPER_SUBJECTS, k).test]
    assert sorted(tested) == list(PAPER_SUBJECTS)


def test_other_subject_sets_rotate_leave_subjects_out():
    s = fold_split(["S03", "S01", "S02"], 0)
    assert (s.test, s.val, s.train, s.rule) == (("S01",), ("S02",), ("S03",), "leave-subjects-out")
    assert fold_split(["S01", "S02", "S03"], 2).test == ("S03",)
    assert fold_split(["S01", "S02", "S03"], 2).val == ("S01",)
    s = fold_split([f"S{i:02d}" for i in range(1, 12)], 1)  # 11 subjects: 2 test each fold
    assert s.test == ("S03", "S04") and s.val == ("S05",) and len(s.train) == 8


def test_bad_folds_fail():
    with pytest.raises(ConfigError, match=r"fold must be 0\.\.4"):
        fold_split(PAPER_SUBJECTS, 5)
    with pytest.raises(ConfigError, match="at least 3 subjects"):
        fold_split(["S01", "S02"], 0)
