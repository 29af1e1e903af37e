import csv

import numpy as np
import pytest
from PIL import Image

from forecaster.data import SERIES_COLUMNS, read_depth_png, read_run, write_depth_png
from forecaster.errors import DataError
from forecaster.packed import load_packed


def test_fixture_is_written_in_the_released_layout(fixture_root):
    root, _ = fixture_root
    run = root / "S01" / "01"
    assert (run / "meta_left.csv").is_file() and (run / "meta_right.csv").is_file()
    pngs = sorted((run / "depth").glob("*.png"))
    assert len(pngs) == 26  # 13 frames per side
    with Image.open(pngs[0]) as im:
        assert im.mode == "I;16" and im.size == (64, 48)  # 16-bit grey, camera resolution
    with open(run / "meta_left.csv", newline="") as f:
        header, first = next(csv.reader(f)), next(csv.reader(f))
    assert (
        set(SERIES_COLUMNS) <= set(header) and len(header) == 3 + 4 + 36
    )  # images, label, angles, IMUs
    assert first[2] in ("LG", "US", "DS", "UR", "DR")  # released spelling of the labels
    assert first[3].startswith("[") and ", " in first[3]  # a text list "[v1, v2, ...]"


def test_reader_round_trips_the_fixture(fixture_root):
    root, records = fixture_root
    for (subject, run, side), written in records.items():
        got = read_run(root / subject / run, side)
        assert len(got) == len(written)
        for a, b in zip(got, written, strict=True):
            assert (a.image_prev, a.image_next, a.terrain) == (
                b.image_prev,
                b.image_next,
                b.terrain,
            )
            for part in ("pre", "cur"):
                x, y = getattr(a, part), getattr(b, part)
                for f in ("thigh_deg", "back_deg", "acc_g", "gyro_dps"):
                    np.testing.assert_array_equal(getattr(x, f), getattr(y, f))  # exact floats


def test_depth_png_holds_millimetres(tmp_path):
    d = np.array([[0.0, 1.2345], [4.9996, 70.0]])
    write_depth_png(tmp_path / "d.png", d)
    raw = np.array(Image.open(tmp_path / "d.png"))
    assert raw.dtype == np.uint16 and raw.tolist() == [[0, 1234], [5000, 65535]]
    np.testing.assert_allclose(read_depth_png(tmp_path / "d.png"), [[0, 1.234], [5.0, 65.535]])


def test_leading_columns_are_read_by_position(fixture_copy):
    root, _ = fixture_copy
    path = root / "S01" / "01" / "meta_left.csv"
    rows = list(csv.reader(open(path, newline="")))
    rows[0][:3] = ["whatever", "names", "here"]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    data = load_packed(root)
    assert len(data) == 72


def test_packed_arrays_match_the_files(fixture_root):
    root, records = fixture_root
    data = load_packed(root)
    assert (
        len(data) == 72 and data.kin.shape == (72, 19, 100) and data.depth.shape[1:] == (224, 224)
    )
    i = int(np.flatnonzero((data.subject == "S02") & (data.side == "right"))[3])
    rec = records[("S02", "01", "right")][3]
    assert data.row[i] == 4 and data.terrain[i] == rec.terrain
    # previous stride's thigh angle, resampled to 100: first and last samples are kept
    assert data.prev_deg[i][0] == pytest.approx(rec.pre.thigh_deg[0], abs=1e-4)
    assert data.prev_deg[i][-1] == pytest.approx(rec.pre.thigh_deg[-1], abs=1e-4)
    assert data.kin[i, 1, 0] == pytest.approx(rec.pre.acc_g[0, 0, 0] / 16, abs=1e-6)
    assert data.kin[i, 18, 0] == pytest.approx(rec.pre.gyro_dps[2, 2, 0] / 2000, abs=1e-6)
    np.testing.assert_allclose(
        np.sin(np.radians(data.target_deg[i])), 2 * data.target[i] - 1, atol=1e-5
    )
    # transitions: the label differs from the previous row's label of the same file
    labels = [r.terrain for r in records[("S02", "01", "right")]]
    expect = [j > 0 and labels[j] != labels[j - 1] for j in range(len(labels))]
    m = (data.subject == "S02") & (data.side == "right")
    assert data.transition[m].tolist() == expect


def test_cache_is_reused_and_rebuilt_when_a_file_changes(fixture_copy):
    root, _ = fixture_copy
    a = load_packed(root)
    manifest = root / ".forecaster-cache" / "224x224" / "manifest.json"
    t0 = manifest.stat().st_mtime_ns
    load_packed(root)
    assert manifest.stat().st_mtime_ns == t0  # reused
    png = root / "S01" / "01" / "depth" / "000001.png"
    write_depth_png(png, np.full((48, 64), 2.5))
    b = load_packed(root)
    assert manifest.stat().st_mtime_ns != t0
    i = int(np.flatnonzero((b.subject == "S01") & (b.side == "left"))[0])  # next image 000001
    assert not np.array_equal(a.depth[a.img_next[i]], b.depth[b.img_next[i]])
    assert np.all(b.depth[b.img_next[i]] == round(0.5 * 65535))


def _corrupt_row(root, row: int):
    path = root / "S02" / "01" / "meta_right.csv"
    lines = path.read_text().splitlines()
    lines[row] = lines[row].replace("[", "[oops ", 1)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_corrupt_row_names_file_and_row(fixture_copy):
    root, _ = fixture_copy
    path = _corrupt_row(root, 5)
    with pytest.raises(DataError) as e:
        load_packed(root)
    assert str(path) in str(e.value) and "row 5" in str(e.value)


def test_bad_rows_can_be_skipped_and_counted(fixture_copy):
    root, _ = fixture_copy
    _corrupt_row(root, 5)
    (root / "S03" / "01" / "depth" / "000003.png").unlink()  # left strides 3 and 4 use it
    data = load_packed(root, on_error="skip")
    assert len(data) == 72 - 3 and len(data.skipped) == 3
    assert any("row 5" in s for s in data.skipped)


def test_a_missing_image_names_the_row_and_the_image(fixture_copy):
    root, _ = fixture_copy
    (root / "S03" / "01" / "depth" / "000003.png").unlink()
    with pytest.raises(DataError, match=r"meta_left.csv row 3: image: depth image missing.*000003"):
        load_packed(root)


def test_a_corrupt_png_and_a_missing_column_fail_clearly(fixture_copy, tmp_path):
    root, _ = fixture_copy
    (root / "S01" / "01" / "depth" / "000000.png").write_bytes(b"not a png")
    with pytest.raises(DataError, match="unreadable depth image"):
        load_packed(root)
    path = root / "S02" / "01" / "meta_left.csv"
    rows = list(csv.reader(open(path, newline="")))
    k = rows[0].index("Pre_Back_GYRO_Z")
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([r[:k] + r[k + 1 :] for r in rows])
    with pytest.raises(DataError, match=r"missing columns \['Pre_Back_GYRO_Z'\]"):
        read_run(path.parent, "left")


def test_no_dataset_fails_naming_the_folder(tmp_path):
    with pytest.raises(DataError, match="no ROOT/Sxx/rr"):
        load_packed(tmp_path)


def test_color_frames_load_for_rgb_and_rgbd(tmp_path):
    from forecaster.fixtures import write_fixture

    write_fixture(tmp_path, subjects=("S01", "S02", "S03"), strides=3, color=True)
    data = load_packed(tmp_path, color=True)
    idx = np.arange(4)
    rgbd = data.images(idx, "next", "rgbd")
    assert rgbd.shape == (4, 4, 224, 224) and 0.0 <= rgbd.min() and rgbd.max() <= 1.0
    np.testing.assert_array_equal(rgbd[:, :3], data.images(idx, "next", "rgb"))
    np.testing.assert_array_equal(rgbd[:, 3:], data.images(idx, "next", "depth"))
    with pytest.raises(DataError, match="needs color/ images"):
        load_packed(tmp_path).images(idx, "next", "rgb")
