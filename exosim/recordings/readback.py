"""Read a recording back with rerun's own reader (``rerun.chunk.RrdReader``).

>>> entities = read_recording("runs/demo/demo.rrd")  # doctest: +SKIP
>>> entities["world/camera/image/depth"].rate_hz    # doctest: +SKIP
15.0

Only the first recording store of the file is read (the blueprint is not).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from exosim.recordings import TIMELINE, RecordingError

import numpy as np


@dataclass(frozen=True, eq=False)
class EntitySummary:
    """What a recording holds at one entity path.

    ``static_rows``: rows logged as static (timeless). ``times_s``: sorted ``sim_time`` of
    every temporal row, s. ``components``: the archetype:component columns seen.
    """

    path: str
    static_rows: int
    times_s: np.ndarray
    components: frozenset[str]

    @property
    def rows(self) -> int:
        """Temporal rows on the simulation timeline."""
        return int(self.times_s.size)

    @property
    def rate_hz(self) -> float:
        """Mean row rate over the entity's own span, Hz (0 with fewer than two rows)."""
        if self.rows < 2:
            return 0.0
        span = float(self.times_s[-1] - self.times_s[0])
        return (self.rows - 1) / span if span > 0 else 0.0


def read_recording(path: str | os.PathLike) -> dict[str, EntitySummary]:
    """Every entity of the recording at ``path`` (paths without the leading "/").

    RecordingError if the file is missing or is not a readable rerun recording.
    """
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"no such recording: {path}")
    try:
        chunks = list(RrdReader(path).stream())
    except (ValueError, OSError, RuntimeError) as exc:
        raise RecordingError(f"{path}: not a readable rerun recording ({exc})") from exc
    static: dict[str, int] = {}
    times: dict[str, list[np.ndarray]] = {}
    comps: dict[str, set[str]] = {}
    for ch in chunks:
        name = ch.entity_path.lstrip("/")
        if name.startswith("__"):  # recording properties
            continue
        batch = ch.to_record_batch()
        comps.setdefault(name, set()).update(c for c in batch.schema.names if ":" in c)
        static.setdefault(name, 0)
        times.setdefault(name, [])
        if ch.is_static:
            static[name] += ch.num_rows
        elif TIMELINE in batch.schema.names:
            col = batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False)
            times[name].append(col.astype(np.float64) * 1e-9)  # durations are nanoseconds
    return {
        n: EntitySummary(
            path=n,
            static_rows=static[n],
            times_s=np.sort(np.concatenate(times[n])) if times[n] else np.zeros(0),
            components=frozenset(comps[n]),
        )
        for n in sorted(static)
    }
