"""Checkpoints: weights + ``asdict(config)`` + normalisation constants, nothing executable.

A checkpoint is a ``torch.save``d dict of tensors, numbers, strings, lists and dicts, read
back with ``torch.load(weights_only=True)`` (no code is ever unpickled)::

    {"format": 1, "code_version": {"sftik": 1, ...}[model], "model": "sftik",
     "config_name": "small", "config": asdict(SFTIKConfig), "normalisation": {...},
     "state_dict": {...}, "train": {...epoch, fold, seed, losses...},
     "optimizer": {...} (last.pt only), "extra": {...}}

Loading fails with ``CheckpointError`` when the file is unreadable, written by another
checkpoint format or model-code version, or when its weights do not fit its config.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn as nn

from forecaster.errors import CheckpointError, ConfigError
from forecaster.preprocess import Normalisation

FORMAT = 1
# Bump a family's number whenever a change to its code changes the meaning of its weights.
CODE_VERSION = {
    "sftik": 1,
    "vit-patchtst": 1,
    "resnet-lstm": 1,
    "mobilenet-mlp": 1,
    "terrain-mean": 1,
}


@dataclass(frozen=True)
class Checkpoint:
    path: str
    model: str
    config_name: str
    config: dict
    normalisation: Normalisation
    state_dict: dict
    train: dict
    optimizer: dict | None
    extra: dict


def save_checkpoint(
    path: Path | str,
    model: str,
    config_name: str,
    config: dict,
    state_dict: dict,
    normalisation: Normalisation,
    train: dict | None = None,
    optimizer: dict | None = None,
    extra: dict | None = None,
) -> None:
    """Write atomically (temp file + rename), so a kill never leaves half a checkpoint."""
    obj = {
        "format": FORMAT,
        "code_version": CODE_VERSION[model],
        "model": model,
        "config_name": config_name,
        "config": config,
        "normalisation": normalisation.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in state_dict.items()},
        "train": train or {},
        "extra": extra or {},
    }
    if optimizer is not None:
        obj["optimizer"] = optimizer
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path | str) -> Checkpoint:
    """Read and check a checkpoint's header (not yet its weights against a model)."""
    p = str(path)
    if not Path(p).is_file():
        raise CheckpointError(f"{p}: checkpoint file missing")
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated file, not a torch file, or pickled code
        raise CheckpointError(f"{p}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(obj, dict) or "format" not in obj:
        raise CheckpointError(f"{p}: not a forecaster checkpoint (no 'format' field)")
    if obj["format"] != FORMAT:
        raise CheckpointError(f"{p}: checkpoint format {obj['format']}, this code reads {FORMAT}")
    model = obj.get("model")
    if model not in CODE_VERSION:
        raise CheckpointError(f"{p}: unknown model {model!r}; known: {sorted(CODE_VERSION)}")
    if obj.get("code_version") != CODE_VERSION[model]:
        raise CheckpointError(
            f"{p}: written by {model} code version {obj.get('code_version')}, this code is "
            f"version {CODE_VERSION[model]}; retrain or use a matching exosim version"
        )
    try:
        norm = Normalisation(**obj["normalisation"])
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"{p}: bad normalisation constants ({exc})") from None
    return Checkpoint(
        path=p,
        model=model,
        config_name=str(obj.get("config_name", "")),
        config=dict(obj.get("config", {})),
        normalisation=norm,
        state_dict=obj["state_dict"],
        train=dict(obj.get("train", {})),
        optimizer=obj.get("optimizer"),
        extra=dict(obj.get("extra", {})),
    )


def build_from_checkpoint(ckpt: Checkpoint) -> nn.Module:
    """The learned model of ``ckpt`` with its weights, in eval mode, on the CPU."""
    from forecaster.zoo import build_model, config_from_dict

    try:
        cfg = config_from_dict(ckpt.model, ckpt.config)
    except (ConfigError, TypeError) as exc:
        raise CheckpointError(f"{ckpt.path}: its config does not fit this code ({exc})") from None
    model = build_model(ckpt.model, cfg)
    load_weights(model, ckpt.state_dict, ckpt.path)
    return model.eval()


def load_weights(model: nn.Module, state: dict, path: str) -> None:
    """``load_state_dict`` that names missing, unexpected and mis-shaped tensors on failure."""
    own = model.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    shapes = [
        f"{k} {tuple(state[k].shape)} vs {tuple(v.shape)}"
        for k, v in own.items()
        if k in state and tuple(state[k].shape) != tuple(v.shape)
    ]
    if missing or unexpected or shapes:
        parts = []
        for label, items in (("missing", missing), ("unexpected", unexpected), ("shape", shapes)):
            if items:
                more = f" (+{len(items) - 3} more)" if len(items) > 3 else ""
                parts.append(f"{label}: {', '.join(items[:3])}{more}")
        raise CheckpointError(f"{path}: weights do not match the config; " + "; ".join(parts))
    model.load_state_dict(state)
