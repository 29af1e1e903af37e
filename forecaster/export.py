"""ONNX export of a learned checkpoint; the graph outputs degrees.

Inputs (float32, batch axis dynamic), only those the config uses:
``kinematics`` (B, 19, 100) normalised, ``image_prev`` and ``image_next`` (B, C, H, W)
normalised (see ``forecaster.preprocess``). Output ``thigh_deg`` (B, 100), + = flexion.
Uses torch's TorchScript-based exporter (the dynamo exporter needs onnxscript, which is not
installed); opset 17.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

from forecaster.checkpoint import build_from_checkpoint, load_checkpoint
from forecaster.errors import CheckpointError
from forecaster.preprocess import unit_to_angle_torch

OPSET = 17


class DegreesOut(nn.Module):
    """Wraps a model so that it takes only its used inputs and returns degrees."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model
        self.inputs = tuple(model.config.inputs)

    def forward(self, *xs: torch.Tensor) -> torch.Tensor:
        given = dict(zip(self.inputs, xs, strict=True))
        y = self.model(given.get("kinematics"), given.get("image_prev"), given.get("image_next"))
        return unit_to_angle_torch(y)


def example_inputs(cfg, batch: int = 1, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """Random inputs in the normalised ranges, in ``cfg.inputs`` order."""
    g = torch.Generator().manual_seed(seed)
    shapes = {
        "kinematics": (batch, cfg.kin_channels, cfg.kin_samples),
        "image_prev": (batch, cfg.image_channels, *cfg.image_size),
        "image_next": (batch, cfg.image_channels, *cfg.image_size),
    }
    out = []
    for name in cfg.inputs:
        x = torch.rand(shapes[name], generator=g)
        out.append(x * 0.2 - 0.1 if name == "kinematics" else x)
    return tuple(out)


def export_module(model: nn.Module, path: Path | str) -> Path:
    """Export ``model`` (eval mode) with a degrees output to ``path``."""
    wrapped = DegreesOut(model.eval()).eval()
    names = list(wrapped.inputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation and tracer notes
        torch.onnx.export(
            wrapped,
            example_inputs(model.config),
            str(path),
            dynamo=False,
            input_names=names,
            output_names=["thigh_deg"],
            opset_version=OPSET,
            dynamic_axes={n: {0: "batch"} for n in names + ["thigh_deg"]},
        )
    return Path(path)


def export_onnx(checkpoint: Path | str, out: Path | str) -> Path:
    ckpt = load_checkpoint(checkpoint)
    if ckpt.model == "terrain-mean":
        raise CheckpointError(f"{checkpoint}: terrain-mean has no network to export")
    return export_module(build_from_checkpoint(ckpt), out)


def max_difference_deg(model: nn.Module, onnx_path: Path | str, batch: int = 4) -> float:
    """Largest |onnxruntime - torch| over random inputs, deg."""
    import onnxruntime as ort

    xs = example_inputs(model.config, batch=batch, seed=1)
    with torch.no_grad():
        ref = DegreesOut(model.eval())(*xs).numpy()
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {n: x.numpy() for n, x in zip(model.config.inputs, xs, strict=True)})[0]
    return float(np.abs(got - ref).max())
