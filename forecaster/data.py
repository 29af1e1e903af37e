"""The released TIHK data layout: reader, writer, and one stride's record.

Layout (one run of one subject)::

    ROOT/S01/01/meta_left.csv    one row per stride of the left leg
    ROOT/S01/01/meta_right.csv   one row per stride of the right leg
    ROOT/S01/01/depth/NAME.png   16-bit grayscale PNG, depth in millimetres, any resolution
    ROOT/S01/01/color/NAME.png   optional 8-bit RGB, the same NAME as the depth frame

CSV columns: 0 = image at the start of the preceding stride, 1 = image at the start of the
ensuing stride, 2 = terrain label (LG, US, DS, UR, DR); these three are read by position,
their header names are not relied on. The rest are read by name and hold text lists
"[v1, v2, ...]" of any length: ``{Pre|Cur}_Thigh_Angle`` and ``{Pre|Cur}_Back_Angle`` (deg),
``{Pre|Cur}_{Left|Right|Back}_{ACC|GYRO}_{X|Y|Z}`` (g, deg/s). ``Pre_`` is the preceding
stride, ``Cur_`` the ensuing one. The thigh angle is the thigh of the CSV's side.

``write_run`` writes exactly this layout (the simulator's dataset exporter uses it);
``read_run`` reads one file back into ``StrideRecord``s. ``forecaster.packed`` builds the
training cache from a whole ROOT.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from exosim.conventions import TERRAIN_LABELS, TIHK_LABEL

import numpy as np
from PIL import Image

from forecaster.errors import DataError
from forecaster.preprocess import AXES, IMU_NAMES

SIDES = ("left", "right")
FROM_TIHK = {v: k for k, v in TIHK_LABEL.items()}  # "LG" -> "LW", ...
SUBJECT_DIR = re.compile(r"^S\d+$")
RUN_DIR = re.compile(r"^\d+$")
POSITIONAL_HEADER = ("Pre_Image", "Cur_Image", "Label")  # names we write; never read
csv.field_size_limit(1 << 26)  # a long stride's list can exceed csv's 128 kB default


def imu_columns(prefix: str, kind: str) -> list[str]:
    """``imu_columns("Pre", "ACC")`` -> Pre_Left_ACC_X ... Pre_Back_ACC_Z (9 names)."""
    return [f"{prefix}_{imu}_{kind}_{ax}" for imu in IMU_NAMES for ax in AXES]


SERIES_COLUMNS: tuple[str, ...] = tuple(
    [f"{p}_{q}_Angle" for q in ("Thigh", "Back") for p in ("Pre", "Cur")]
    + [c for p in ("Pre", "Cur") for kind in ("ACC", "GYRO") for c in imu_columns(p, kind)]
)


@dataclass(frozen=True)
class StrideSignals:
    """One stride's signals at the IMU rate (any length T, one T for all channels).

    thigh_deg: (T,) thigh angle of the CSV's side, deg, + = flexion (knee forward).
    back_deg: (T,) pelvis (back IMU) sagittal angle, deg, + = leaning forward.
    acc_g: (3, 3, T) acceleration, g, [IMU: left thigh, right thigh, back][axis X, Y, Z],
        in each IMU's own frame.
    gyro_dps: (3, 3, T) angular velocity, deg/s, same indexing.
    """

    thigh_deg: np.ndarray
    back_deg: np.ndarray
    acc_g: np.ndarray
    gyro_dps: np.ndarray

    def __post_init__(self) -> None:
        t = np.shape(self.thigh_deg)
        if len(t) != 1 or t[0] < 1:
            raise ValueError(f"thigh_deg must be (T,) with T >= 1, got shape {t}")
        for name, want in (("back_deg", t), ("acc_g", (3, 3) + t), ("gyro_dps", (3, 3) + t)):
            if np.shape(getattr(self, name)) != want:
                raise ValueError(
                    f"{name} must have shape {want}, got {np.shape(getattr(self, name))}"
                )

    def kinematics(self) -> np.ndarray:
        """The forecaster's 19 raw channels (19, T): thigh deg, 9 acc g, 9 gyro deg/s."""
        return np.concatenate(
            [
                np.asarray(self.thigh_deg, float)[None],
                np.reshape(self.acc_g, (9, -1)),
                np.reshape(self.gyro_dps, (9, -1)),
            ]
        )


@dataclass(frozen=True)
class StrideRecord:
    """One CSV row: a stride (``cur``) with the stride before it (``pre``).

    image_prev / image_next: file names (in depth/ and color/) of the frames at the start of
    the preceding and of the ensuing stride. terrain: label of the ensuing stride in the
    exosim spelling, one of LW, SA, SD, RA, RD (written as LG, US, DS, UR, DR).
    """

    image_prev: str
    image_next: str
    terrain: str
    pre: StrideSignals
    cur: StrideSignals

    def __post_init__(self) -> None:
        if self.terrain not in TERRAIN_LABELS:
            raise ValueError(f"terrain must be one of {TERRAIN_LABELS}, got {self.terrain!r}")


def _signals_columns(prefix: str, s: StrideSignals) -> dict[str, np.ndarray]:
    out = {f"{prefix}_Thigh_Angle": s.thigh_deg, f"{prefix}_Back_Angle": s.back_deg}
    for kind, arr in (("ACC", s.acc_g), ("GYRO", s.gyro_dps)):
        out.update(zip(imu_columns(prefix, kind), np.reshape(arr, (9, -1)), strict=True))
    return out


def format_series(values: Sequence[float]) -> str:
    """A series as the released files write it: "[v1, v2, ...]" (shortest exact floats)."""
    return str([float(v) for v in values])


def parse_series(text: str) -> np.ndarray:
    """Parse "[v1, v2, ...]" into float64; raises ValueError on anything else."""
    s = text.strip()
    if len(s) < 3 or s[0] != "[" or s[-1] != "]":
        raise ValueError(f"not a text list: {s[:40]!r}")
    out = np.array(s[1:-1].split(","), dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError("holds NaN or infinite values")
    return out


def write_depth_png(path: Path | str, depth_m: np.ndarray) -> None:
    """Depth (H, W) in metres -> 16-bit grayscale PNG in millimetres (rounded, 0..65535).

    Pillow writes uint16 arrays as mode "I;16" PNGs, so no hand-made encoder is needed.
    zlib level 3: a 224 x 224 sim frame encodes in 4 ms instead of 15 ms at Pillow's default
    (6), for files 4 % larger (the dataset export writes two key frames per stride).
    """
    mm = np.clip(np.rint(np.asarray(depth_m, dtype=np.float64) * 1000.0), 0, 65535)
    Image.fromarray(mm.astype(np.uint16)).save(path, format="PNG", compress_level=3)


def read_depth_png(path: Path | str) -> np.ndarray:
    """A 16-bit depth PNG (mm) -> (H, W) float32 metres. Fails with DataError naming the file."""
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            arr = np.array(im)
    except FileNotFoundError:
        raise DataError(str(path), "depth image missing") from None
    except Exception as exc:  # PIL raises many types for a damaged file
        raise DataError(str(path), f"unreadable depth image ({exc})") from None
    if mode not in ("I;16", "I;16B", "I;16L", "I") or arr.ndim != 2:
        raise DataError(str(path), f"expected a 16-bit grayscale PNG in mm, got mode {mode}")
    return arr.astype(np.float32) / 1000.0


def write_color_png(path: Path | str, rgb: np.ndarray) -> None:
    Image.fromarray(np.asarray(rgb, dtype=np.uint8), mode="RGB").save(path, format="PNG")


def read_color_png(path: Path | str) -> np.ndarray:
    """An RGB PNG -> (H, W, 3) uint8. Fails with DataError naming the file."""
    try:
        with Image.open(path) as im:
            return np.array(im.convert("RGB"))
    except FileNotFoundError:
        raise DataError(str(path), "colour image missing") from None
    except Exception as exc:
        raise DataError(str(path), f"unreadable colour image ({exc})") from None


def write_run(
    run_dir: Path | str,
    side: str,
    rows: Sequence[StrideRecord],
    depth_m: Mapping[str, np.ndarray] | None = None,
    color: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write ``meta_{side}.csv`` (and the given images) into ``run_dir``, the released layout.

    depth_m: file name -> (H, W) depth in metres, written to depth/ as 16-bit mm PNG.
    color: file name -> (H, W, 3) uint8, written to color/. Both sides share the image
    folders, so images may be given with either side. Returns the CSV path.
    """
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    run = Path(run_dir)
    (run / "depth").mkdir(parents=True, exist_ok=True)
    for name, img in (depth_m or {}).items():
        write_depth_png(run / "depth" / name, img)
    if color:
        (run / "color").mkdir(exist_ok=True)
        for name, img in color.items():
            write_color_png(run / "color" / name, img)
    path = run / f"meta_{side}.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(POSITIONAL_HEADER + SERIES_COLUMNS)
        for r in rows:
            cols = {**_signals_columns("Pre", r.pre), **_signals_columns("Cur", r.cur)}
            w.writerow(
                [r.image_prev, r.image_next, TIHK_LABEL[r.terrain]]
                + [format_series(cols[c]) for c in SERIES_COLUMNS]
            )
    return path


def terrain_label(raw: str) -> str:
    """A file's label (TIHK LG/US/DS/UR/DR, or exosim LW/SA/SD/RA/RD) -> exosim spelling."""
    s = raw.strip()
    if s in FROM_TIHK:
        return FROM_TIHK[s]
    if s in TERRAIN_LABELS:
        return s
    raise ValueError(f"terrain label {s!r} not one of {tuple(FROM_TIHK)}")


def read_csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a meta CSV; DataError if missing, empty or lacking columns."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise DataError(str(path), "file missing") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(str(path), f"unreadable CSV ({exc})") from None
    if not rows:
        raise DataError(str(path), "empty file, no header")
    return rows[0], rows[1:]


def _signals_from_row(get, prefix: str) -> StrideSignals:
    return StrideSignals(
        thigh_deg=get(f"{prefix}_Thigh_Angle"),
        back_deg=get(f"{prefix}_Back_Angle"),
        acc_g=np.stack([get(c) for c in imu_columns(prefix, "ACC")]).reshape(3, 3, -1),
        gyro_dps=np.stack([get(c) for c in imu_columns(prefix, "GYRO")]).reshape(3, 3, -1),
    )


def read_run(run_dir: Path | str, side: str) -> list[StrideRecord]:
    """Read ``meta_{side}.csv`` of a run into records (every series column required)."""
    path = Path(run_dir) / f"meta_{side}.csv"
    header, rows = read_csv_rows(path)
    col = column_index(path, header, SERIES_COLUMNS)
    out = []
    for i, row in enumerate(rows, start=1):
        try:
            check_row_width(row, header)

            def get(name, row=row):
                return parse_series(row[col[name]])

            out.append(
                StrideRecord(
                    row[0].strip(),
                    row[1].strip(),
                    terrain_label(row[2]),
                    _signals_from_row(get, "Pre"),
                    _signals_from_row(get, "Cur"),
                )
            )
        except ValueError as exc:
            raise DataError(str(path), str(exc), row=i) from None
    return out


def column_index(path: Path, header: list[str], needed: Sequence[str]) -> dict[str, int]:
    """Position of each needed named column; DataError listing the missing ones."""
    names = [h.strip() for h in header]
    missing = [c for c in needed if c not in names]
    if missing or len(names) < 3:
        raise DataError(str(path), f"missing columns {missing} (has {len(names)} columns)")
    return {c: names.index(c) for c in needed}


def check_row_width(row: list[str], header: list[str]) -> None:
    if len(row) != len(header):
        raise ValueError(f"has {len(row)} fields, header has {len(header)}")


def find_runs(root: Path | str) -> list[tuple[str, str, Path]]:
    """(subject, run, run_dir) for every ROOT/Sxx/rr folder holding a meta CSV, sorted."""
    base = Path(root)
    if not base.is_dir():
        raise DataError(str(base), "data folder missing")
    runs = []
    for sdir in sorted(p for p in base.iterdir() if p.is_dir() and SUBJECT_DIR.match(p.name)):
        for rdir in sorted(p for p in sdir.iterdir() if p.is_dir() and RUN_DIR.match(p.name)):
            if any((rdir / f"meta_{s}.csv").exists() for s in SIDES):
                runs.append((sdir.name, rdir.name, rdir))
    if not runs:
        raise DataError(str(base), "no ROOT/Sxx/rr/meta_left.csv or meta_right.csv found")
    return runs
