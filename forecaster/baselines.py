"""The paper's learned baselines, written from their descriptions (no torchvision).

- ViT-PatchTST: channel-independent PatchTST on the kinematics, one ViT-B/16 (shared) on
  each image, a small transformer fusing the three features, a linear head.
- ResNet-LSTM: a 3-layer LSTM on the kinematics, one ResNet-34 (shared, 1-channel) per image,
  an MLP head.
- MobileNet-MLP: an MLP on the flattened kinematics, one MobileNetV2 (shared, 1-channel) per
  image, an MLP head.

Every model takes ``(kinematics (B, 19, 100), image_prev (B, C, H, W), image_next)`` and
returns the ensuing stride in the unit range, (B, 100), like ``SFTIK``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
import torch.nn as nn

from forecaster.errors import ConfigError
from forecaster.model import IMAGE_CHANNELS, INPUTS, Block


@dataclass(frozen=True)
class _BaseConfig:
    image_input: str = "depth"
    image_size: tuple[int, int] = (224, 224)
    inputs: tuple[str, ...] = INPUTS
    kin_channels: int = 19
    kin_samples: int = 100
    out_samples: int = 100

    @property
    def image_channels(self) -> int:
        return IMAGE_CHANNELS[self.image_input]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict):
        names = {f.name for f in fields(cls)}
        if set(d) - names:
            raise ConfigError(f"unknown {cls.__name__} fields {sorted(set(d) - names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


# --- ViT-PatchTST ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ViTPatchTSTConfig(_BaseConfig):
    ts_d: int = 128  # PatchTST d_model
    ts_layers: int = 3
    ts_heads: int = 16
    ts_ff_ratio: int = 2  # PatchTST's d_ff = 256
    patch_len: int = 10  # kinematic patches of 10 samples, stride 10
    vit_d: int = 768  # ViT-B/16
    vit_layers: int = 12
    vit_heads: int = 12
    vit_patch: int = 16
    feat: int = 512  # each modality's feature, and the fusion transformer's width
    fuse_layers: int = 3
    fuse_heads: int = 8


class PatchTST(nn.Module):
    """Channel-independent PatchTST encoder: (B, C, T) -> (B, feat)."""

    def __init__(self, c: ViTPatchTSTConfig):
        super().__init__()
        self.len = c.patch_len
        n = c.kin_samples // c.patch_len
        self.embed = nn.Linear(c.patch_len, c.ts_d)
        self.pos = nn.Parameter(torch.randn(1, n, c.ts_d) * 0.02)
        self.blocks = nn.Sequential(
            *(Block(c.ts_d, c.ts_heads, c.ts_ff_ratio) for _ in range(c.ts_layers))
        )
        self.out = nn.Linear(c.kin_channels * n * c.ts_d, c.feat)

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        b, ch, _ = k.shape
        p = k.unfold(2, self.len, self.len)  # (B, C, P, L)
        x = self.embed(p).reshape(b * ch, p.shape[2], -1) + self.pos  # (B C, P, d)
        x = self.blocks(x).reshape(b, -1)  # (B, C P d)
        return self.out(x)  # (B, feat)


class ViT(nn.Module):
    """ViT with a class token: (B, C, H, W) -> (B, out)."""

    def __init__(
        self, ch: int, size: tuple[int, int], d: int, layers: int, heads: int, patch: int, out: int
    ):
        super().__init__()
        self.embed = nn.Conv2d(ch, d, kernel_size=patch, stride=patch)
        n = (size[0] // patch) * (size[1] // patch)
        self.cls = nn.Parameter(torch.zeros(1, 1, d))
        self.pos = nn.Parameter(torch.randn(1, n + 1, d) * 0.02)
        self.blocks = nn.Sequential(*(Block(d, heads, 4) for _ in range(layers)))
        self.norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, out)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        x = self.embed(img).flatten(2).transpose(1, 2)  # (B, N, d)
        x = torch.cat([self.cls.expand(x.shape[0], -1, -1), x], dim=1) + self.pos
        return self.out(self.norm(self.blocks(x))[:, 0])  # (B, out)


class ViTPatchTST(nn.Module):
    def __init__(self, c: ViTPatchTSTConfig):
        super().__init__()
        self.config = c
        self.ts = PatchTST(c)
        self.vit = ViT(
            c.image_channels, c.image_size, c.vit_d, c.vit_layers, c.vit_heads, c.vit_patch, c.feat
        )
        self.type_pos = nn.Parameter(torch.randn(1, 3, c.feat) * 0.02)
        self.fuse = nn.Sequential(*(Block(c.feat, c.fuse_heads, 4) for _ in range(c.fuse_layers)))
        self.head = nn.Linear(3 * c.feat, c.out_samples)

    def forward(self, kinematics, image_prev, image_next):
        x = torch.stack([self.ts(kinematics), self.vit(image_prev), self.vit(image_next)], 1)
        return self.head(self.fuse(x + self.type_pos).flatten(1))  # (B, 100)


# --- ResNet-LSTM ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ResNetLSTMConfig(_BaseConfig):
    lstm_hidden: int = 256
    lstm_layers: int = 3
    resnet_layers: tuple[int, ...] = (3, 4, 6, 3)  # ResNet-34
    resnet_widths: tuple[int, ...] = (64, 128, 256, 512)
    feat: int = 256  # per-image feature
    head_hidden: int = 256


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x):
        y = self.bn2(self.conv2(torch.relu(self.bn1(self.conv1(x)))))
        return torch.relu(y + (x if self.down is None else self.down(x)))


class ResNet(nn.Module):
    """ResNet with basic blocks (ResNet-34 for layers 3, 4, 6, 3): (B, C, H, W) -> (B, out)."""

    def __init__(self, ch: int, layers: tuple[int, ...], widths: tuple[int, ...], out: int):
        super().__init__()
        w0 = widths[0]
        self.stem = nn.Sequential(
            nn.Conv2d(ch, w0, 7, 2, 3, bias=False),
            nn.BatchNorm2d(w0),
            nn.ReLU(),
            nn.MaxPool2d(3, 2, 1),
        )
        stages, cin = [], w0
        for i, (n, w) in enumerate(zip(layers, widths, strict=True)):
            for j in range(n):
                stages.append(BasicBlock(cin, w, 2 if (j == 0 and i > 0) else 1))
                cin = w
        self.stages = nn.Sequential(*stages)
        self.fc = nn.Linear(cin, out)

    def forward(self, x):
        return self.fc(self.stages(self.stem(x)).mean(dim=(2, 3)))


class ResNetLSTM(nn.Module):
    def __init__(self, c: ResNetLSTMConfig):
        super().__init__()
        self.config = c
        self.lstm = nn.LSTM(c.kin_channels, c.lstm_hidden, c.lstm_layers, batch_first=True)
        self.resnet = ResNet(c.image_channels, c.resnet_layers, c.resnet_widths, c.feat)
        self.head = nn.Sequential(
            nn.Linear(c.lstm_hidden + 2 * c.feat, c.head_hidden),
            nn.ReLU(),
            nn.Linear(c.head_hidden, c.out_samples),
        )

    def forward(self, kinematics, image_prev, image_next):
        h = self.lstm(kinematics.transpose(1, 2))[0][:, -1]  # (B, hidden): last time step
        x = torch.cat([h, self.resnet(image_prev), self.resnet(image_next)], dim=1)
        return self.head(x)


# --- MobileNet-MLP -----------------------------------------------------------------------------
@dataclass(frozen=True)
class MobileNetMLPConfig(_BaseConfig):
    width_mult: float = 1.0  # MobileNetV2 1.0
    kin_hidden: int = 256
    feat: int = 128  # kinematic and per-image features
    head_hidden: int = 256


# (expansion t, channels c, repeats n, first stride s): MobileNetV2's table
_MBV2 = (
    (1, 16, 1, 1),
    (6, 24, 2, 2),
    (6, 32, 3, 2),
    (6, 64, 4, 2),
    (6, 96, 3, 1),
    (6, 160, 3, 2),
    (6, 320, 1, 1),
)


def _cbr(cin: int, cout: int, k: int, s: int, groups: int = 1) -> list[nn.Module]:
    return [
        nn.Conv2d(cin, cout, k, s, k // 2, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU6(),
    ]


class InvertedResidual(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, t: int):
        super().__init__()
        hid = cin * t
        layers = _cbr(cin, hid, 1, 1) if t != 1 else []
        layers += _cbr(hid, hid, 3, stride, groups=hid)
        layers += [nn.Conv2d(hid, cout, 1, bias=False), nn.BatchNorm2d(cout)]
        self.body = nn.Sequential(*layers)
        self.residual = stride == 1 and cin == cout

    def forward(self, x):
        return x + self.body(x) if self.residual else self.body(x)


class MobileNetV2(nn.Module):
    """MobileNetV2: (B, C, H, W) -> (B, out)."""

    def __init__(self, ch: int, width_mult: float, out: int):
        super().__init__()

        def w(c: int) -> int:
            return max(8, int(c * width_mult + 4) // 8 * 8)

        layers, cin = _cbr(ch, w(32), 3, 2), w(32)
        for t, c, n, s in _MBV2:
            for j in range(n):
                layers.append(InvertedResidual(cin, w(c), s if j == 0 else 1, t))
                cin = w(c)
        last = max(1280, w(1280))
        layers += _cbr(cin, last, 1, 1)
        self.features = nn.Sequential(*layers)
        self.fc = nn.Linear(last, out)

    def forward(self, x):
        return self.fc(self.features(x).mean(dim=(2, 3)))


class MobileNetMLP(nn.Module):
    def __init__(self, c: MobileNetMLPConfig):
        super().__init__()
        self.config = c
        self.kin = nn.Sequential(
            nn.Flatten(),
            nn.Linear(c.kin_channels * c.kin_samples, c.kin_hidden),
            nn.ReLU(),
            nn.Linear(c.kin_hidden, c.feat),
        )
        self.cnn = MobileNetV2(c.image_channels, c.width_mult, c.feat)
        self.head = nn.Sequential(
            nn.Linear(3 * c.feat, c.head_hidden), nn.ReLU(), nn.Linear(c.head_hidden, c.out_samples)
        )

    def forward(self, kinematics, image_prev, image_next):
        x = torch.cat([self.kin(kinematics), self.cnn(image_prev), self.cnn(image_next)], 1)
        return self.head(x)


BASELINE_CONFIGS: dict[str, dict[str, _BaseConfig]] = {
    "vit-patchtst": {
        "paper": ViTPatchTSTConfig(),
        "small": ViTPatchTSTConfig(
            ts_d=32,
            ts_layers=1,
            ts_heads=4,
            vit_d=96,
            vit_layers=2,
            vit_heads=4,
            feat=64,
            fuse_layers=1,
            fuse_heads=4,
        ),
        "tiny": ViTPatchTSTConfig(
            ts_d=16,
            ts_layers=1,
            ts_heads=2,
            vit_d=32,
            vit_layers=1,
            vit_heads=2,
            vit_patch=32,
            feat=32,
            fuse_layers=1,
            fuse_heads=2,
        ),
    },
    "resnet-lstm": {
        "paper": ResNetLSTMConfig(),
        "small": ResNetLSTMConfig(
            lstm_hidden=64,
            lstm_layers=2,
            resnet_layers=(1, 1, 1, 1),
            resnet_widths=(16, 32, 64, 128),
            feat=64,
            head_hidden=128,
        ),
        "tiny": ResNetLSTMConfig(
            lstm_hidden=16,
            lstm_layers=1,
            resnet_layers=(1, 1),
            resnet_widths=(8, 16),
            feat=16,
            head_hidden=32,
        ),
    },
    "mobilenet-mlp": {
        "paper": MobileNetMLPConfig(),
        "small": MobileNetMLPConfig(width_mult=0.35, kin_hidden=128, feat=64, head_hidden=128),
        "tiny": MobileNetMLPConfig(width_mult=0.1, kin_hidden=32, feat=16, head_hidden=32),
    },
}
BASELINE_CLASSES = {
    "vit-patchtst": (ViTPatchTST, ViTPatchTSTConfig),
    "resnet-lstm": (ResNetLSTM, ResNetLSTMConfig),
    "mobilenet-mlp": (MobileNetMLP, MobileNetMLPConfig),
}
