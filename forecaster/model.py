"""SFTIK: stride-level forecasting of the thigh angle from images and kinematics.

Shapes, for the paper config (D = 768):
    kinematics  (B, 19, 100)  -> unfold 10 x 10, flatten 19 x 10, Linear -> (B, 10, D)
    image_prev  (B, C, 224, 224) -> Conv kernel = stride = (224, 16)    -> (B, 14, D)
    image_next  (B, C, 224, 224) -> the same embedding and positions    -> (B, 14, D)
    sandwich fusion: N1 blocks on [K ; I_prev] (24 tokens) || N1 other blocks on I_next (14)
                     -> N2 blocks on the concatenation (38 tokens)
    head: mean over tokens -> Linear(D, 256) -> ReLU -> Dropout(0.2) -> Linear(256, 100)
    output (B, 100): the ensuing stride's thigh angle in the unit range (see preprocess).

Every ablation of the paper is a value of ``SFTIKConfig`` (``fusion``, ``image_patch``,
``inputs``, ``image_input``); ``CONFIGS`` names them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import torch
import torch.nn as nn
import torch.nn.functional as F

from forecaster.errors import ConfigError

INPUTS = ("kinematics", "image_prev", "image_next")
FUSIONS = ("sandwich", "early", "late")
IMAGE_CHANNELS = {"depth": 1, "rgb": 3, "rgbd": 4}


@dataclass(frozen=True)
class SFTIKConfig:
    """The only definition of an SFTIK model's shape. Defaults are the paper's."""

    d_emb: int = 768  # token width (ViT-B)
    n_heads: int = 12  # attention heads, d_emb / n_heads = 64 per head
    n1: int = 6  # blocks per branch in stage 1
    n2: int = 6  # blocks in stage 2 (after the branches are concatenated)
    mlp_ratio: int = 4  # MLP hidden = 4 x d_emb, as in ViT
    kin_channels: int = 19  # thigh angle + 9 acc + 9 gyro
    kin_samples: int = 100  # one stride resampled to 100 samples
    kin_patch_len: int = 10  # samples per kinematic patch
    kin_patch_stride: int = 10  # no overlap: 10 patches
    image_input: str = "depth"  # depth (1 channel), rgb (3) or rgbd (4)
    image_size: tuple[int, int] = (224, 224)  # (H, W) after resizing
    image_patch: tuple[int, int] = (224, 16)  # (h, w): width-level strips, 14 tokens
    fusion: str = "sandwich"  # sandwich | early | late
    inputs: tuple[str, ...] = INPUTS  # which of kinematics, image_prev, image_next are used
    head_hidden: int = 256
    head_dropout: float = 0.2
    out_samples: int = 100  # the ensuing stride, 100 samples

    def __post_init__(self) -> None:
        problems = []
        if self.d_emb % self.n_heads:
            problems.append(f"d_emb {self.d_emb} is no multiple of n_heads {self.n_heads}")
        if self.fusion not in FUSIONS:
            problems.append(f"fusion {self.fusion!r} not one of {FUSIONS}")
        if self.image_input not in IMAGE_CHANNELS:
            problems.append(f"image_input {self.image_input!r} not one of {tuple(IMAGE_CHANNELS)}")
        bad = [i for i in self.inputs if i not in INPUTS]
        if bad or not self.inputs or len(set(self.inputs)) != len(self.inputs):
            problems.append(f"inputs {self.inputs!r} must be distinct values of {INPUTS}")
        for size, patch in zip(self.image_size, self.image_patch, strict=True):
            if patch < 1 or size % patch:
                problems.append(f"image_patch {self.image_patch} does not tile {self.image_size}")
                break
        if self.kin_patch_len > self.kin_samples:
            problems.append(f"kin_patch_len {self.kin_patch_len} > {self.kin_samples} samples")
        if min(self.n1, self.n2) < 0:
            problems.append(f"n1 {self.n1} and n2 {self.n2} must be >= 0")
        if problems:
            raise ConfigError("invalid SFTIKConfig: " + "; ".join(problems))

    @property
    def image_channels(self) -> int:
        return IMAGE_CHANNELS[self.image_input]

    @property
    def n_kin_tokens(self) -> int:
        return (self.kin_samples - self.kin_patch_len) // self.kin_patch_stride + 1

    @property
    def n_image_tokens(self) -> int:
        return (self.image_size[0] // self.image_patch[0]) * (
            self.image_size[1] // self.image_patch[1]
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SFTIKConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ConfigError(f"unknown SFTIKConfig fields {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


PAPER = SFTIKConfig()
CONFIGS: dict[str, SFTIKConfig] = {
    "paper": PAPER,
    # CPU training and the bundled default: 1.7 M parameters, 7 MB of float32 weights.
    "small": SFTIKConfig(d_emb=128, n_heads=4, n1=2, n2=2),
    # tests: a few thousand parameters, trains in seconds.
    "tiny": SFTIKConfig(d_emb=32, n_heads=2, n1=1, n2=1, head_hidden=64, head_dropout=0.0),
    "early-fusion": replace(PAPER, fusion="early"),
    "late-fusion": replace(PAPER, fusion="late"),
    "height-patch": replace(PAPER, image_patch=(16, 224)),
    "square-patch": replace(PAPER, image_patch=(16, 16)),
    "no-prev-image": replace(PAPER, inputs=("kinematics", "image_next")),
    "no-imu": replace(PAPER, inputs=("image_next",)),
    "rgb": replace(PAPER, image_input="rgb"),
    "rgbd": replace(PAPER, image_input="rgbd"),
}
# The ablations at the small size, for CPU training (docs/results.md).
SMALL = CONFIGS["small"]
CONFIGS.update(
    {
        "small-early-fusion": replace(SMALL, fusion="early"),
        "small-late-fusion": replace(SMALL, fusion="late"),
        "small-no-prev-image": replace(SMALL, inputs=("kinematics", "image_next")),
        "small-no-imu": replace(SMALL, inputs=("image_next",)),
    }
)


def get_config(name: str) -> SFTIKConfig:
    if name not in CONFIGS:
        raise ConfigError(f"unknown sftik config {name!r}; choose one of {sorted(CONFIGS)}")
    return CONFIGS[name]


def _fast_path(x: torch.Tensor) -> bool:
    """Inference on the CPU, outside tracing/export: use the layout-tuned kernels below."""
    return (
        not torch.is_grad_enabled()
        and x.device.type == "cpu"
        and not torch.jit.is_tracing()
        and not torch.onnx.is_in_onnx_export()
        and not torch.compiler.is_compiling()  # dynamo / export: inductor packs on its own
    )


# Linear layers at least this large (weights, float32 elements: 1 MiB) take oneDNN's
# pre-packed kernel on the CPU inference path. MKL's sgemm behind ``F.linear`` is slow for the
# few rows (14-38 tokens) of batch-1 inference and the paper's weights don't fit in cache:
# packing once into oneDNN's blocked layout takes the paper config from ~130 to ~100 ms on one
# thread (BENCHMARKS.md). Below this size the plain call is as fast (the small config).
PACK_MIN_WEIGHTS = 1 << 18
_HAS_ONEDNN_LINEAR = torch.backends.mkldnn.is_available() and hasattr(
    torch.ops.mkldnn, "_linear_pointwise"
)


class PackedLinear(nn.Linear):
    """``nn.Linear`` whose CPU inference uses a cached oneDNN copy of the weight.

    The same parameters and state dict as ``nn.Linear`` (checkpoints don't change); training,
    autograd, tracing and export take the plain path. The packed copy is rebuilt whenever the
    weight changes (an optimiser step bumps its version).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        w = self.weight
        if not (_HAS_ONEDNN_LINEAR and w.numel() >= PACK_MIN_WEIGHTS and _fast_path(x)):
            return F.linear(x, w, self.bias)
        x2 = x.reshape(-1, x.shape[-1])
        key = (w.data_ptr(), w._version)
        if getattr(self, "_packed_key", None) != key:
            self._packed = torch.ops.mkldnn._reorder_linear_weight(w.detach(), x2.shape[0])
            self._packed_key = key
        y = torch.ops.mkldnn._linear_pointwise(
            x2.contiguous(), self._packed, self.bias, "none", [], ""
        )
        return y.reshape(*x.shape[:-1], w.shape[0])


class Attention(nn.Module):
    """Multi-head self-attention with a biased qkv projection (ViT)."""

    def __init__(self, dim: int, n_heads: int):
        super().__init__()
        self.n_heads = n_heads
        self.qkv = PackedLinear(dim, 3 * dim, bias=True)
        self.proj = PackedLinear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        qkv = self.qkv(x).reshape(b, n, 3, self.n_heads, d // self.n_heads)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each (B, H, N, d/H)
        y = F.scaled_dot_product_attention(q, k, v)  # (B, H, N, d/H)
        return self.proj(y.transpose(1, 2).reshape(b, n, d))


class Block(nn.Module):
    """Pre-norm transformer block: x + MSA(LN(x)), then x + MLP(LN(x)); no dropout."""

    def __init__(self, dim: int, n_heads: int, mlp_ratio: int):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = Attention(dim, n_heads)
        self.norm2 = nn.LayerNorm(dim)
        self.fc1 = PackedLinear(dim, mlp_ratio * dim)
        self.fc2 = PackedLinear(mlp_ratio * dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.fc2(F.gelu(self.fc1(self.norm2(x))))


def blocks(n: int, cfg: SFTIKConfig) -> nn.Sequential:
    return nn.Sequential(*(Block(cfg.d_emb, cfg.n_heads, cfg.mlp_ratio) for _ in range(n)))


class KinematicEmbed(nn.Module):
    """(B, 19, 100) -> (B, 10, D): unfold time into patches, flatten all channels of a patch."""

    def __init__(self, cfg: SFTIKConfig):
        super().__init__()
        self.len, self.stride = cfg.kin_patch_len, cfg.kin_patch_stride
        self.proj = nn.Linear(cfg.kin_channels * cfg.kin_patch_len, cfg.d_emb)
        self.pos = nn.Parameter(torch.zeros(1, cfg.n_kin_tokens, cfg.d_emb))

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        p = k.unfold(2, self.len, self.stride)  # (B, 19, P, L); dim -1 mis-exports to ONNX
        p = p.permute(0, 2, 1, 3).flatten(2)  # (B, P, 19 L)
        return self.proj(p) + self.pos  # (B, P, D)


class ImageEmbed(nn.Module):
    """(B, C, H, W) -> (B, N, D): conv with kernel = stride = patch, plus learnt positions."""

    def __init__(self, cfg: SFTIKConfig):
        super().__init__()
        self.proj = nn.Conv2d(
            cfg.image_channels, cfg.d_emb, kernel_size=cfg.image_patch, stride=cfg.image_patch
        )
        self.pos = nn.Parameter(torch.zeros(1, cfg.n_image_tokens, cfg.d_emb))

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        if _fast_path(img):
            return self._patch_matmul(img) + self.pos
        return self.proj(img).flatten(2).transpose(1, 2) + self.pos  # (B, N, D)

    def _patch_matmul(self, img: torch.Tensor) -> torch.Tensor:
        """The conv as one matrix product (kernel = stride: patches don't overlap); the same
        numbers as ``self.proj`` up to float rounding, ~5x faster at batch 1 on the CPU."""
        w = self.proj.weight  # (D, C, ph, pw)
        d, c, ph, pw = w.shape
        b, _, h, wd = img.shape
        p = img.reshape(b, c, h // ph, ph, wd // pw, pw).permute(0, 2, 4, 1, 3, 5)
        p = p.reshape(b * (h // ph) * (wd // pw), c * ph * pw)  # (B N, C ph pw), row-major
        key = (w.data_ptr(), w._version)
        if getattr(self, "_wt_key", None) != key:
            self._wt = w.detach().reshape(d, -1).t().contiguous()  # (C ph pw, D)
            self._wt_key = key
        y = torch.addmm(self.proj.bias, p, self._wt)
        return y.reshape(b, (h // ph) * (wd // pw), d)  # (B, N, D)


class SFTIK(nn.Module):
    """The paper's model; ``forward`` returns the ensuing stride in the unit range (B, 100)."""

    def __init__(self, cfg: SFTIKConfig):
        super().__init__()
        self.config = cfg
        use = set(cfg.inputs)
        self.kin_embed = KinematicEmbed(cfg) if "kinematics" in use else None
        has_image = bool(use & {"image_prev", "image_next"})
        self.img_embed = ImageEmbed(cfg) if has_image else None
        group_a = use & {"kinematics", "image_prev"}
        if cfg.fusion == "sandwich":
            # Stage 1: [K ; I_prev] through one stack, I_next through another, in parallel.
            self.stage1_a = blocks(cfg.n1, cfg) if group_a else None
            self.stage1_b = blocks(cfg.n1, cfg) if "image_next" in use else None
            self.stage2 = blocks(cfg.n2, cfg)
        elif cfg.fusion == "early":
            self.stage2 = blocks(cfg.n1 + cfg.n2, cfg)  # all tokens through 2 x 6 blocks
        else:  # late: K alone; each image through one shared stack; then fused
            self.stage1_k = blocks(cfg.n1, cfg) if "kinematics" in use else None
            self.stage1_i = blocks(cfg.n1, cfg) if has_image else None
            self.stage2 = blocks(cfg.n2, cfg)
        self.head = nn.Sequential(
            nn.Linear(cfg.d_emb, cfg.head_hidden),
            nn.ReLU(),
            nn.Dropout(cfg.head_dropout),
            nn.Linear(cfg.head_hidden, cfg.out_samples),
        )
        # Linear and conv layers keep torch's default init (uniform, bound 1/sqrt(fan_in)):
        # token scales then follow the input scales, whatever the fan-in (the 3584-input
        # image patch and the 190-input kinematic patch start on an equal footing; a timm-style
        # std 0.02 init makes image tokens 10x larger and the kinematics hard to learn).
        # Start at the unit range's middle (0 deg), away from arcsin's infinite slope at 0 / 1.
        nn.init.constant_(self.head[-1].bias, 0.5)
        for p in (self.kin_embed, self.img_embed):
            if p is not None:
                nn.init.trunc_normal_(p.pos, std=0.02)

    def forward(
        self,
        kinematics: torch.Tensor | None = None,
        image_prev: torch.Tensor | None = None,
        image_next: torch.Tensor | None = None,
    ) -> torch.Tensor:
        cfg = self.config
        use = set(cfg.inputs)
        k = self.kin_embed(kinematics) if "kinematics" in use else None  # (B, 10, D)
        ip = self.img_embed(image_prev) if "image_prev" in use else None  # (B, 14, D)
        inx = self.img_embed(image_next) if "image_next" in use else None  # (B, 14, D)
        if cfg.fusion == "sandwich":
            parts = []
            a = [t for t in (k, ip) if t is not None]
            if a:
                parts.append(self.stage1_a(torch.cat(a, dim=1)))  # (B, 24, D)
            if inx is not None:
                parts.append(self.stage1_b(inx))  # (B, 14, D)
        elif cfg.fusion == "early":
            parts = [t for t in (k, ip, inx) if t is not None]
        else:
            parts = [self.stage1_k(k)] if k is not None else []
            parts += [self.stage1_i(t) for t in (ip, inx) if t is not None]
        x = self.stage2(torch.cat(parts, dim=1))  # (B, 38, D)
        return self.head(x.mean(dim=1))  # (B, 100)


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def weight_megabytes(model: nn.Module) -> float:
    """Size of the parameters in MB (10^6 bytes) as stored (float32: 4 bytes each)."""
    return sum(p.numel() * p.element_size() for p in model.parameters()) / 1e6
