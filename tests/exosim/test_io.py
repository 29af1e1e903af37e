"""exosim.io: atomic writes; the .npz writer's files read back unchanged with np.load."""

from __future__ import annotations

from exosim.io import write_json, write_npz, write_text

import numpy as np
import pytest


def test_write_npz_round_trips_every_dtype_bit_for_bit(tmp_path):
    rng = np.random.default_rng(0)
    arrays = {
        "depth/mm": rng.integers(0, 5000, (3, 8, 8)).astype(np.uint16),
        "truth/t": np.array([0.0, 0.01, np.nan, -np.inf]),
        "labels": np.array(["LW", "SA", "SD"]),
        "flags": np.array([True, False]),
        "empty": np.zeros((0, 3)),
        "scalar": np.float32(1.5),
    }
    path = tmp_path / "log.npz"
    write_npz(path, **arrays)
    with np.load(path) as got:
        assert sorted(got.files) == sorted(arrays)
        for k, v in arrays.items():
            v = np.asanyarray(v)
            assert got[k].dtype == v.dtype and got[k].shape == v.shape, k
            assert got[k].tobytes() == v.tobytes(), k
    assert [p.name for p in tmp_path.iterdir()] == ["log.npz"]  # no temporary left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "log.npz"
    write_npz(path, a=np.arange(3))
    with pytest.raises(ValueError):  # object arrays would need pickle: refused
        write_npz(path, a=np.array([{"x": 1}], dtype=object))
    with np.load(path) as got:
        np.testing.assert_array_equal(got["a"], np.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["log.npz"]
    write_json(tmp_path / "s.json", {"k": 1})
    assert (tmp_path / "s.json").read_text() == '{\n  "k": 1\n}\n'


def test_write_text_replaces_whole_files_only(tmp_path):
    path = tmp_path / "report.md"
    write_text(path, "# one\n")
    write_text(path, "# two\n")
    assert path.read_text() == "# two\n"
    with pytest.raises(TypeError):  # not text: the old file stays
        write_text(path, b"bytes")
    assert path.read_text() == "# two\n"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]
