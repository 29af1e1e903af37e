"""Parameters and multiply-accumulates (MACs) per sample, counted by torch itself.

``torch.utils.flop_counter.FlopCounterMode`` counts FLOPs = 2 x MACs of every matrix
product and convolution a forward pass dispatches; the model is built on the ``meta``
device, so nothing is allocated or computed (the paper model counts in about a second).
Linear and convolution layers dispatch ``mm`` / ``addmm`` / ``convolution`` (an LSTM too);
attention's two matrix products dispatch ``bmm`` (scaled_dot_product_attention decomposes to
them on ``meta``). ``gmacs`` is the paper's convention (linear + convolution only);
``gmacs_with_attention`` adds the attention products. Norms, activations and softmax are
not counted, as in the paper.
"""

from __future__ import annotations

import torch
import torch.nn as nn
from torch.utils.flop_counter import FlopCounterMode

from forecaster.model import ImageEmbed, SFTIKConfig, blocks
from forecaster.zoo import build_model, get_config

LINEAR_CONV_OPS = {"aten.mm", "aten.addmm", "aten.convolution", "aten._convolution"}
ATTENTION_OPS = {"aten.bmm", "aten.baddbmm"}


def _count(module: nn.Module, *inputs: torch.Tensor) -> tuple[float, float]:
    with FlopCounterMode(display=False) as fc, torch.no_grad():
        module(*inputs)
    counts = {str(op): n for op, n in fc.get_flop_counts().get("Global", {}).items()}
    unknown = set(counts) - LINEAR_CONV_OPS - ATTENTION_OPS
    if unknown:
        raise RuntimeError(f"uncategorised counted ops {sorted(unknown)}")
    lc = sum(n for op, n in counts.items() if op in LINEAR_CONV_OPS) / 2
    att = sum(n for op, n in counts.items() if op in ATTENTION_OPS) / 2
    return lc, att


def model_cost(model_name: str, config) -> dict:
    """{"model", "config", "params", "gmacs", "gmacs_with_attention"} for one sample."""
    cfg = get_config(model_name, config) if isinstance(config, str) else config
    with torch.device("meta"):
        model = build_model(model_name, cfg).eval()
        kin = torch.empty(1, cfg.kin_channels, cfg.kin_samples)
        img = torch.empty(1, cfg.image_channels, *cfg.image_size)
    use = set(cfg.inputs)
    args = [
        kin if "kinematics" in use else None,
        img if "image_prev" in use else None,
        img if "image_next" in use else None,
    ]
    lc, att = _count(model, *args)
    return {
        "model": model_name,
        "config": config if isinstance(config, str) else "custom",
        "params": sum(p.numel() for p in model.parameters()),
        "gmacs": lc / 1e9,
        "gmacs_with_attention": (lc + att) / 1e9,
    }


class _ImageBranch(nn.Module):
    def __init__(self, cfg: SFTIKConfig, n_blocks: int):
        super().__init__()
        self.embed = ImageEmbed(cfg)
        self.blocks = blocks(n_blocks, cfg)

    def forward(self, img):
        return self.blocks(self.embed(img))


def image_branch_gmacs(cfg: SFTIKConfig, n_blocks: int = 6) -> float:
    """G MACs of one image's patch embedding plus ``n_blocks`` blocks (the paper's table of
    image-embedding variants: depth width / height / square patches, RGB, RGB-D)."""
    with torch.device("meta"):
        branch = _ImageBranch(cfg, n_blocks).eval()
        img = torch.empty(1, cfg.image_channels, *cfg.image_size)
    return _count(branch, img)[0] / 1e9
