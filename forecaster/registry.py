"""One inference interface for every forecaster, chosen by name.

>>> f = load_forecaster("last-stride")
>>> f.predict(kinematics, image_prev, image_next).shape      # doctest: +SKIP
(100,)

``predict(kinematics, image_prev, image_next, *, terrain=None)``:
    kinematics: (19, T) the previous stride in raw units, any T: row 0 the thigh angle of
        the side being forecast (deg, + = flexion), rows 1-9 acc X, Y, Z of the left thigh,
        right thigh and back IMUs (g), rows 10-18 their gyro X, Y, Z (deg/s).
    image_prev, image_next: (H, W) depth in metres, any resolution, at the start of the
        previous and of the ensuing stride.
    terrain: the ensuing stride's label (LW, SA, SD, RA, RD); only ``terrain-mean`` uses it.
    returns: (100,) the ensuing stride's thigh angle, deg, + = flexion.
Resampling and normalisation happen inside. ``predict_batch`` takes sequences of the same.

Names: ``sftik`` (= ``sftik:small``), ``sftik:<config>`` (paper, small, no-imu, ...),
``vit-patchtst``, ``resnet-lstm``, ``mobilenet-mlp`` (each ``[:<config>]``), ``last-stride``
and ``terrain-mean``. Other packages add theirs (the simulator's ``oracle``) with
``register_forecaster(name, factory)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path

from exosim.conventions import TERRAIN_LABELS

import numpy as np
import torch

from forecaster.checkpoint import Checkpoint, build_from_checkpoint, load_checkpoint
from forecaster.errors import CheckpointError, ConfigError, InputError
from forecaster.preprocess import (
    PAPER_NORMALISATION,
    Normalisation,
    normalise_color,
    normalise_depth,
    normalise_kinematics,
    resample,
    unit_to_angle,
)

# Bundled checkpoints, <model>-<config>.pt: models/checkpoints/ of the repository (the
# issue's place for the default forecaster, with its model card).
WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "models" / "checkpoints"
DEFAULT_CONFIG = "small"


class Forecaster(ABC):
    """Forecasts the ensuing stride's thigh angle (100 samples, deg); see the module doc."""

    name: str = "forecaster"

    def predict(
        self,
        kinematics: np.ndarray,
        image_prev: np.ndarray,
        image_next: np.ndarray,
        *,
        terrain: str | None = None,
        color_prev: np.ndarray | None = None,
        color_next: np.ndarray | None = None,
    ) -> np.ndarray:
        """One stride: (19, T) raw kinematics, (H, W) depth m x 2 -> (100,) deg."""
        out = self.predict_batch(
            [kinematics],
            [image_prev],
            [image_next],
            terrain=[terrain],
            color_prev=None if color_prev is None else [color_prev],
            color_next=None if color_next is None else [color_next],
        )
        return out[0]

    @abstractmethod
    def predict_batch(
        self,
        kinematics: Sequence[np.ndarray],
        image_prev: Sequence[np.ndarray],
        image_next: Sequence[np.ndarray],
        *,
        terrain: Sequence[str | None] | None = None,
        color_prev: Sequence[np.ndarray] | None = None,
        color_next: Sequence[np.ndarray] | None = None,
    ) -> np.ndarray:
        """B strides -> (B, 100) deg."""

    def predict_packed(self, data, idx: np.ndarray) -> np.ndarray:
        """Forecasts (len(idx), 100) deg for strides of a ``PackedData`` (evaluation)."""
        raise NotImplementedError(f"{self.name} cannot forecast from a packed dataset")


def _check_batch(kinematics, image_prev, image_next) -> int:
    n = len(kinematics)
    if len(image_prev) != n or len(image_next) != n:
        raise InputError(
            f"batch sizes differ: {n} kinematics, {len(image_prev)} image_prev, "
            f"{len(image_next)} image_next"
        )
    return n


class LastStride(Forecaster):
    """The previous stride's thigh angle again (kinematics row 0, resampled to 100)."""

    name = "last-stride"

    def predict_batch(self, kinematics, image_prev, image_next, **_) -> np.ndarray:
        _check_batch(kinematics, image_prev, image_next)
        rows = []
        for k in kinematics:
            k = np.asarray(k, dtype=np.float64)
            if k.ndim != 2 or k.shape[0] < 1:
                raise InputError(f"kinematics must have shape (19, T), got {k.shape}")
            rows.append(resample(k[0]))
        return np.stack(rows)

    def predict_packed(self, data, idx):
        return np.asarray(data.prev_deg[idx], dtype=np.float64)


class TerrainMean(Forecaster):
    """The mean training stride (deg) of the ensuing stride's terrain label."""

    name = "terrain-mean"

    def __init__(self, means_deg: dict[str, np.ndarray]):
        self.means_deg = {k: np.asarray(v, dtype=np.float64) for k, v in means_deg.items()}

    @classmethod
    def fit(cls, target_deg: np.ndarray, terrain: np.ndarray) -> TerrainMean:
        """Means per label of (N, 100) strides; a label absent from training is left out."""
        return cls(
            {
                t: target_deg[terrain == t].mean(axis=0)
                for t in TERRAIN_LABELS
                if np.any(terrain == t)
            }
        )

    def _mean(self, t: str | None) -> np.ndarray:
        if t is None:
            raise InputError("terrain-mean needs the ensuing stride's terrain label (terrain=...)")
        if t not in self.means_deg:
            raise InputError(f"terrain {t!r} has no training mean; known: {sorted(self.means_deg)}")
        return self.means_deg[t]

    def predict_batch(self, kinematics, image_prev, image_next, *, terrain=None, **_):
        n = _check_batch(kinematics, image_prev, image_next)
        labels = list(terrain) if terrain is not None else [None] * n
        if len(labels) != n:
            raise InputError(f"{len(labels)} terrain labels for a batch of {n}")
        return np.stack([self._mean(t) for t in labels])

    def predict_packed(self, data, idx):
        return np.stack([self._mean(str(t)) for t in data.terrain[idx]])

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {k: torch.tensor(v) for k, v in self.means_deg.items()}


class NeuralForecaster(Forecaster):
    """A learned model (SFTIK or a baseline) behind the common interface."""

    def __init__(
        self,
        model: torch.nn.Module,
        name: str,
        norm: Normalisation = PAPER_NORMALISATION,
        device: str = "cpu",
        compile: bool = False,
    ):
        self.model = model.to(device).eval()
        self.name = name
        self.norm = norm
        self.device = device
        self.config = model.config
        # torch.compile (inductor) with frozen, pre-packed weights: the paper config at batch 1
        # on one CPU thread runs in ~89 ms instead of ~143 ms eager (BENCHMARKS.md), same
        # outputs to ~1e-6; the first call compiles (~1 min for the paper config).
        self._forward = compile_for_inference(self.model) if compile else self.model

    def _images(self, depth, color) -> np.ndarray:
        cfg, size = self.config, tuple(self.config.image_size)
        parts = []
        if cfg.image_input in ("rgb", "rgbd"):
            if color is None:
                raise InputError(
                    f"{self.name} takes {cfg.image_input} images: pass color_prev/next"
                )
            parts.append(np.stack([normalise_color(c, size, self.norm) for c in color]))
        if cfg.image_input in ("depth", "rgbd"):
            parts.append(np.stack([normalise_depth(d, size, self.norm) for d in depth])[:, None])
        return np.concatenate(parts, axis=1)

    def forward_normalised(self, kin, img_prev, img_next) -> np.ndarray:
        """Normalised inputs (numpy) -> (B, 100) deg."""
        t = [
            None if a is None else torch.as_tensor(a, device=self.device)
            for a in (kin, img_prev, img_next)
        ]
        with torch.no_grad():
            y = self._forward(*t)
        return unit_to_angle(y.float().cpu().numpy())

    def predict_batch(
        self, kinematics, image_prev, image_next, *, terrain=None, color_prev=None, color_next=None
    ):
        _check_batch(kinematics, image_prev, image_next)
        use = set(self.config.inputs)
        kin = np.stack([normalise_kinematics(k, self.norm) for k in kinematics])
        ip = self._images(image_prev, color_prev) if "image_prev" in use else None
        inx = self._images(image_next, color_next) if "image_next" in use else None
        return self.forward_normalised(kin, ip, inx)

    def predict_packed(self, data, idx, batch_size: int = 64):
        use, mode = set(self.config.inputs), self.config.image_input
        out = []
        for s in range(0, len(idx), batch_size):
            b = idx[s : s + batch_size]
            ip = data.images(b, "prev", mode) if "image_prev" in use else None
            inx = data.images(b, "next", mode) if "image_next" in use else None
            out.append(self.forward_normalised(data.kin[b], ip, inx))
        return np.concatenate(out) if out else np.zeros((0, 100))


def compile_for_inference(model: torch.nn.Module):
    """``torch.compile`` for inference: inductor with frozen weights and weight pre-packing."""
    return torch.compile(model, options={"freezing": True, "cpp.weight_prepack": True})


Factory = Callable[..., Forecaster]
_REGISTRY: dict[str, Factory] = {}


def register_forecaster(name: str, factory: Factory) -> None:
    """Make ``load_forecaster(name, ...)`` call ``factory(checkpoint=..., **options)``.

    ``factory`` must accept ``checkpoint`` (str | None) and arbitrary keyword options (it may
    ignore them: device, untrained) and return a ``Forecaster``. A name registered again is
    replaced. The simulator registers ``oracle`` (the true ensuing stride) this way.
    """
    if not name or ":" in name:
        raise ConfigError(f"forecaster name must be non-empty without ':', got {name!r}")
    _REGISTRY[name] = factory


def available_forecasters() -> list[str]:
    return sorted(_REGISTRY)


def load_forecaster(
    name: str,
    checkpoint: str | Path | None = None,
    *,
    device: str = "cpu",
    untrained: bool = False,
    compile: bool = False,
) -> Forecaster:
    """The forecaster called ``name`` (``family[:config]``), weights from ``checkpoint``.

    Without a checkpoint a learned model uses the bundled
    ``models/checkpoints/<family>-<config>.pt``; if there is none, ``untrained=True`` gives
    freshly initialised weights (seed 0, for plumbing tests), else ``CheckpointError``.
    ``compile=True`` runs learned models through ``torch.compile`` (see
    ``NeuralForecaster``; worth it for the paper config).
    """
    family = name.split(":", 1)[0]
    if family not in _REGISTRY:
        raise ConfigError(f"unknown forecaster {name!r}; choose one of {available_forecasters()}")
    opts = {"device": device, "untrained": untrained, "compile": compile}
    if ":" in name:
        opts["config"] = name.split(":", 1)[1]
    return _REGISTRY[family](checkpoint=None if checkpoint is None else str(checkpoint), **opts)


def from_checkpoint(ckpt: Checkpoint, device: str = "cpu", compile: bool = False) -> Forecaster:
    """The forecaster stored in a loaded checkpoint (a learned model or terrain-mean)."""
    if ckpt.model == "terrain-mean":
        return TerrainMean({k: v.numpy() for k, v in ckpt.state_dict.items()})
    model = build_from_checkpoint(ckpt)
    name = f"{ckpt.model}:{ckpt.config_name}"
    return NeuralForecaster(model, name, ckpt.normalisation, device, compile=compile)


def _neural_factory(family: str) -> Factory:
    def factory(checkpoint=None, *, config=None, device="cpu", untrained=False, compile=False, **_):
        from forecaster.train import resolve_device
        from forecaster.zoo import build_model, get_config

        dev = resolve_device(device)
        if checkpoint is None:
            cname = config or DEFAULT_CONFIG
            bundled = WEIGHTS_DIR / f"{family}-{cname}.pt"
            if bundled.is_file():
                checkpoint = str(bundled)
            elif untrained:
                get_config(family, cname)  # validates the name
                torch.manual_seed(0)
                return NeuralForecaster(
                    build_model(family, cname), f"{family}:{cname}", device=dev, compile=compile
                )
            else:
                raise CheckpointError(
                    f"no checkpoint given for {family}:{cname} and none bundled at {bundled}; "
                    "pass checkpoint=PATH (or untrained=True)"
                )
        ckpt = load_checkpoint(checkpoint)
        if ckpt.model != family:
            raise CheckpointError(f"{checkpoint}: holds a {ckpt.model} model, not {family}")
        if config is not None and ckpt.config_name != config:
            want = get_config(family, config).to_dict()
            if want != ckpt.config:
                raise CheckpointError(
                    f"{checkpoint}: config {ckpt.config_name!r}, asked for {config!r}"
                )
        return from_checkpoint(ckpt, dev, compile=compile)

    return factory


def _terrain_mean_factory(checkpoint=None, **_) -> Forecaster:
    if checkpoint is None:
        raise CheckpointError("terrain-mean needs a checkpoint (exosim train --model terrain-mean)")
    ckpt = load_checkpoint(checkpoint)
    if ckpt.model != "terrain-mean":
        raise CheckpointError(f"{checkpoint}: holds a {ckpt.model} model, not terrain-mean")
    return from_checkpoint(ckpt)


def _register_builtins() -> None:
    from forecaster.zoo import model_names

    for family in model_names():
        register_forecaster(family, _neural_factory(family))
    register_forecaster("last-stride", lambda checkpoint=None, **_: LastStride())
    register_forecaster("terrain-mean", _terrain_mean_factory)


_register_builtins()
