"""A whole dataset ROOT packed into arrays, cached next to the data so epochs skip the CSVs.

``load_packed(root)`` parses every ``meta_{left,right}.csv`` once, normalises the inputs as
the paper does (``forecaster.preprocess``), resizes each image once, and stores the result
under ``ROOT/.forecaster-cache/<H>x<W>[-color]/`` (``meta.npz`` + memory-mapped image
``.npy`` files). The cache is rebuilt when any CSV or image changes (size or mtime), when
the cache format changes, or when ``rebuild=True``.

A missing or corrupt file or row raises ``DataError`` naming the file and row; with
``on_error="skip"`` it is skipped and counted in ``PackedData.skipped`` instead.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forecaster.data import (
    SIDES,
    column_index,
    find_runs,
    parse_series,
    read_color_png,
    read_csv_rows,
    read_depth_png,
    terrain_label,
)
from forecaster.errors import DataError
from forecaster.preprocess import (
    KINEMATIC_CHANNELS,
    PAPER_NORMALISATION,
    Normalisation,
    angle_to_unit,
    normalise_color,
    normalise_depth,
    normalise_kinematics,
    resample,
)

CACHE_VERSION = 1
CACHE_DIRNAME = ".forecaster-cache"
KIN_COLUMNS = tuple(f"Pre_{c}" for c in KINEMATIC_CHANNELS)
NEEDED_COLUMNS = KIN_COLUMNS + ("Cur_Thigh_Angle",)
DEPTH_SCALE = 65535.0  # normalised depth in [0, 1] stored as uint16 (0.08 mm steps)


@dataclass(frozen=True)
class PackedData:
    """N strides of a dataset, ready for batching. Images are shared between strides.

    kin (N, 19, 100) float32 normalised previous-stride kinematics; target (N, 100) float32
    ensuing thigh angle in the unit range; target_deg / prev_deg (N, 100) the ensuing and
    previous thigh angles resampled, deg. img_prev / img_next (N,) index depth (M, H, W)
    uint16 (normalised depth x 65535) and color (M, H, W, 3) uint8 if loaded.
    subject, run, side, terrain (exosim labels), prev_terrain ("" for a file's first row),
    csv, row: where each stride came from.
    """

    root: str
    kin: np.ndarray
    target: np.ndarray
    target_deg: np.ndarray
    prev_deg: np.ndarray
    img_prev: np.ndarray
    img_next: np.ndarray
    depth: np.ndarray
    color: np.ndarray | None
    subject: np.ndarray
    run: np.ndarray
    side: np.ndarray
    terrain: np.ndarray
    prev_terrain: np.ndarray
    csv: np.ndarray
    row: np.ndarray
    skipped: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return len(self.kin)

    @property
    def transition(self) -> np.ndarray:
        """(N,) bool: the stride's label differs from the previous stride's (same file)."""
        return (self.prev_terrain != "") & (self.prev_terrain != self.terrain)

    def images(self, idx: np.ndarray, which: str, image_input: str) -> np.ndarray:
        """(B, C, H, W) float32 model input for strides ``idx``; which = prev | next."""
        m = (self.img_prev if which == "prev" else self.img_next)[idx]
        parts = []
        if image_input in ("rgb", "rgbd"):
            if self.color is None:
                raise DataError(
                    self.root, f"{image_input} input needs color/ images; load with color=True"
                )
            parts.append(self.color[m].astype(np.float32).transpose(0, 3, 1, 2) / 255.0)
        if image_input in ("depth", "rgbd"):
            parts.append(self.depth[m].astype(np.float32)[:, None] / DEPTH_SCALE)
        return np.ascontiguousarray(np.concatenate(parts, axis=1))


def load_packed(
    root: Path | str,
    image_size: tuple[int, int] = (224, 224),
    *,
    color: bool = False,
    on_error: str = "raise",
    cache_dir: Path | str | None = None,
    rebuild: bool = False,
    norm: Normalisation = PAPER_NORMALISATION,
    workers: int | None = None,
) -> PackedData:
    """Load ROOT (the released layout) through its cache; see the module docstring."""
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
    root = Path(root)
    runs = find_runs(root)
    key = f"{image_size[0]}x{image_size[1]}" + ("-color" if color else "")
    fp = _fingerprint(runs, color, on_error, norm, image_size)
    cdir = _cache_dir(root, cache_dir) / key
    if not rebuild and _manifest(cdir).get("fingerprint") == fp:
        return _open(root, cdir, color)
    tmp = Path(tempfile.mkdtemp(prefix=key + ".", dir=cdir.parent))
    try:
        _build(runs, tmp, image_size, color, on_error, norm, workers)
        (tmp / "manifest.json").write_text(
            json.dumps({"fingerprint": fp, "version": CACHE_VERSION})
        )
        if cdir.exists():
            shutil.rmtree(cdir)
        os.replace(tmp, cdir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return _open(root, cdir, color)


def _cache_dir(root: Path, cache_dir: Path | str | None) -> Path:
    base = Path(cache_dir) if cache_dir is not None else root / CACHE_DIRNAME
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(
            str(base), f"cannot create the cache folder ({exc}); pass --cache DIR"
        ) from None
    return base


def _manifest(cdir: Path) -> dict:
    try:
        return json.loads((cdir / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}


def _fingerprint(runs, color, on_error, norm, image_size) -> str:
    h = hashlib.sha256(repr((CACHE_VERSION, color, on_error, norm, tuple(image_size))).encode())
    for _, _, rdir in runs:
        files = [rdir / f"meta_{s}.csv" for s in SIDES]
        for sub in ("depth", "color") if color else ("depth",):
            d = rdir / sub
            files += sorted(d.iterdir()) if d.is_dir() else []
        for f in files:
            try:
                st = f.stat()
                h.update(f"{f}|{st.st_size}|{st.st_mtime_ns}\n".encode())
            except FileNotFoundError:
                h.update(f"{f}|missing\n".encode())
    return h.hexdigest()


def _parse_file(path, header, rows, where, on_error, skipped, out, norm):
    subject, run, side, rdir = where
    try:
        col = column_index(path, header, NEEDED_COLUMNS)
    except DataError as exc:
        if on_error == "raise":
            raise
        skipped.append(str(exc))
        return
    prev_label = ""
    for i, row in enumerate(rows, start=1):
        try:
            if len(row) != len(header):
                raise ValueError(f"has {len(row)} fields, header has {len(header)}")
            label = terrain_label(row[2])
            if not row[0].strip() or not row[1].strip():
                raise ValueError("empty image file name in column 0 or 1")
            raw = [parse_series(row[col[c]]) for c in KIN_COLUMNS]
            kin = np.stack([resample(r, norm.samples) for r in raw])
            cur = resample(parse_series(row[col["Cur_Thigh_Angle"]]), norm.samples)
        except ValueError as exc:
            if on_error == "raise":
                raise DataError(str(path), str(exc), row=i) from None
            skipped.append(str(DataError(str(path), str(exc), row=i)))
            prev_label = ""
            continue
        out.append(
            dict(
                kin=normalise_kinematics(kin, norm),
                target=angle_to_unit(cur),
                target_deg=cur,
                prev_deg=kin[0],
                prev_name=row[0].strip(),
                next_name=row[1].strip(),
                subject=subject,
                run=run,
                side=side,
                run_dir=str(rdir),
                terrain=label,
                prev_terrain=prev_label,
                csv=str(path),
                row=i,
            )
        )
        prev_label = label


def _build(runs, out_dir: Path, image_size, color, on_error, norm, workers) -> None:
    strides: list[dict] = []
    skipped: list[str] = []
    for subject, run, rdir in runs:
        for side in SIDES:
            path = rdir / f"meta_{side}.csv"
            if not path.exists():
                continue
            try:
                header, rows = read_csv_rows(path)
            except DataError as exc:
                if on_error == "raise":
                    raise
                skipped.append(str(exc))
                continue
            _parse_file(
                path, header, rows, (subject, run, side, rdir), on_error, skipped, strides, norm
            )
    # Unique images, each loaded and resized once; a bad image fails (or drops) its strides.
    keys: dict[tuple[str, str], int] = {}
    for s in strides:
        for name in ("prev_name", "next_name"):
            keys.setdefault((s["run_dir"], s[name]), len(keys))
    h, w = image_size
    depth = np.lib.format.open_memmap(
        out_dir / "depth.npy", "w+", np.uint16, (max(len(keys), 1), h, w)
    )
    cols = None
    if color:
        shape = (max(len(keys), 1), h, w, 3)
        cols = np.lib.format.open_memmap(out_dir / "color.npy", "w+", np.uint8, shape)
    bad: dict[int, str] = {}

    def load(item):
        (rdir, name), m = item
        try:
            d = normalise_depth(read_depth_png(Path(rdir) / "depth" / name), image_size, norm)
            depth[m] = np.rint(d * DEPTH_SCALE).astype(np.uint16)
            if cols is not None:
                c = normalise_color(read_color_png(Path(rdir) / "color" / name), image_size, norm)
                cols[m] = np.rint(c.transpose(1, 2, 0) * 255.0).astype(np.uint8)
        except DataError as exc:
            bad[m] = exc.problem + f" ({exc.path})"

    with ThreadPoolExecutor(max_workers=workers or min(8, os.cpu_count() or 1)) as pool:
        list(pool.map(load, keys.items()))
    keep = []
    for s in strides:
        ms = [keys[(s["run_dir"], s[n])] for n in ("prev_name", "next_name")]
        problem = next((bad[m] for m in ms if m in bad), None)
        if problem is None:
            s["img_prev"], s["img_next"] = ms
            keep.append(s)
        elif on_error == "raise":
            raise DataError(s["csv"], f"image: {problem}", row=s["row"])
        else:
            skipped.append(str(DataError(s["csv"], f"image: {problem}", row=s["row"])))
    depth.flush()
    if cols is not None:
        cols.flush()
    if not keep:
        raise DataError(
            str(runs[0][2].parent.parent),
            "no usable strides" + (f" ({len(skipped)} skipped)" if skipped else ""),
        )

    def arr(name, dtype):
        return np.array([s[name] for s in keep], dtype=dtype)

    np.savez(
        out_dir / "meta.npz",
        kin=arr("kin", np.float32),
        target=arr("target", np.float32),
        target_deg=arr("target_deg", np.float32),
        prev_deg=arr("prev_deg", np.float32),
        img_prev=arr("img_prev", np.int32),
        img_next=arr("img_next", np.int32),
        subject=arr("subject", str),
        run=arr("run", str),
        side=arr("side", str),
        terrain=arr("terrain", str),
        prev_terrain=arr("prev_terrain", str),
        csv=arr("csv", str),
        row=arr("row", np.int32),
        skipped=np.array(skipped, dtype=str),
    )


def _open(root: Path, cdir: Path, color: bool) -> PackedData:
    with np.load(cdir / "meta.npz") as z:
        meta = {k: z[k] for k in z.files}
    skipped = tuple(str(s) for s in meta.pop("skipped"))
    depth = np.load(cdir / "depth.npy", mmap_mode="r")
    cols = np.load(cdir / "color.npy", mmap_mode="r") if color else None
    return PackedData(root=str(root), depth=depth, color=cols, skipped=skipped, **meta)
