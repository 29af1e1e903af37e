"""Stride segmentation (MHE per leg, online and offline) and sandwich samples.

>>> from exosim.strides import OnlineMheDetector, segment_offline, score_events

``exosim.strides.mhe``: the detectors and their scoring (numpy + scipy only);
``exosim.strides.samples``: cutting a recording into :class:`StrideSample`s (imports the
forecaster's record types, so it is loaded on first use).
"""

from exosim.strides.mhe import (
    EventScore,
    MheConfig,
    MheEvent,
    OnlineMheDetector,
    confirmation_bound_s,
    detect_online,
    find_minima,
    lowpass_zero_phase,
    score_confirmations,
    score_events,
    segment_offline,
    true_mhe_times,
)

_SAMPLES = {
    "ImuStreams",
    "StrideRecorder",
    "StrideSample",
    "assemble_samples",
    "frame_name",
    "key_frame",
    "route_label_fn",
}


def __getattr__(name: str):
    if name in _SAMPLES:
        from exosim.strides import samples

        return getattr(samples, name)
    raise AttributeError(f"module 'exosim.strides' has no attribute {name!r}")


__all__ = [
    "EventScore",
    "MheConfig",
    "MheEvent",
    "OnlineMheDetector",
    "confirmation_bound_s",
    "detect_online",
    "find_minima",
    "lowpass_zero_phase",
    "score_confirmations",
    "score_events",
    "segment_offline",
    "true_mhe_times",
    *sorted(_SAMPLES),
]
