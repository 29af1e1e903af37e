"""Training as the paper does it: Adam 2e-4, batch 32, warm-up + cosine, MSE on unit range.

Learning-rate factor (``lr_factor``), for the paper's 200 epochs: a cosine ramp from 0.2 to
1 over epochs 0..50, a cosine decay from 1 to 0.02 until epoch 180, then 0.02. Other epoch
counts scale the same curve (epoch e of E reads the paper's curve at 200 e / E).

Determinism: epoch e's shuffle and dropout are seeded from (seed, e) alone, so a run that
resumes from ``last.pt`` (written atomically after every epoch) repeats exactly what an
uninterrupted run does, and a seed gives the same weights on the CPU (same thread count).
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from forecaster.checkpoint import load_checkpoint, load_weights, save_checkpoint
from forecaster.errors import CheckpointError, DeviceError
from forecaster.packed import PackedData
from forecaster.preprocess import PAPER_NORMALISATION
from forecaster.zoo import build_model

PAPER_EPOCHS = 200


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = PAPER_EPOCHS
    batch_size: int = 32
    lr: float = 2e-4  # Adam
    seed: int = 0
    device: str = "cpu"
    progress: bool = True  # tqdm bar on stderr


def lr_factor(epoch: float, epochs: int = PAPER_EPOCHS) -> float:
    """Multiplier of the base learning rate at ``epoch`` (0-based) of ``epochs``."""
    e = epoch * PAPER_EPOCHS / epochs
    if e < 50:
        return 0.2 + 0.8 * (1 - math.cos(math.pi * e / 50)) / 2
    if e < 180:
        return 0.02 + 0.98 * (1 + math.cos(math.pi * (e - 50) / 130)) / 2
    return 0.02


def resolve_device(name: str) -> str:
    if name == "cpu":
        return "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise DeviceError(f"device {name!r} asked for, but torch finds no CUDA GPU here")
        return name
    raise DeviceError(f"device must be 'cpu' or 'cuda[:N]', got {name!r}")


def batch_tensors(data: PackedData, idx: np.ndarray, cfg, device: str):
    """(kinematics, image_prev, image_next, target) tensors for strides ``idx``."""
    use, mode = set(cfg.inputs), cfg.image_input

    def t(a):
        return None if a is None else torch.from_numpy(np.ascontiguousarray(a)).to(device)

    return (
        t(data.kin[idx]),
        t(data.images(idx, "prev", mode) if "image_prev" in use else None),
        t(data.images(idx, "next", mode) if "image_next" in use else None),
        t(data.target[idx]),
    )


def evaluate_loss(model, data: PackedData, idx: np.ndarray, device: str, bs: int = 64) -> float:
    """Mean squared error on the unit-range target over strides ``idx``."""
    model.eval()
    total, n = 0.0, 0
    with torch.no_grad():
        for s in range(0, len(idx), bs):
            k, ip, inx, y = batch_tensors(data, idx[s : s + bs], model.config, device)
            total += float(torch.nn.functional.mse_loss(model(k, ip, inx), y, reduction="sum"))
            n += y.numel()
    return total / max(n, 1)


class Interrupted(RuntimeError):
    """Raised by ``train(stop_after_batches=N)``: a stand-in for a kill, for tests."""


@dataclass(frozen=True)
class TrainResult:
    best_path: Path
    last_path: Path
    best_val_loss: float
    history: tuple[dict, ...]


def train(
    data: PackedData,
    model_name: str,
    config_name: str,
    config,
    train_idx: np.ndarray,
    val_idx: np.ndarray,
    out_dir: Path | str,
    tcfg: TrainConfig = TrainConfig(),
    *,
    run_info: dict | None = None,
    stop_after_batches: int | None = None,
    restart: bool = False,
) -> TrainResult:
    """Train, writing ``best.pt`` (lowest validation loss) and ``last.pt`` into ``out_dir``.

    If ``out_dir/last.pt`` exists from the same run (model, config, seed, epochs, split), the
    run resumes from it; one from a different run is an error unless ``restart``.
    """
    device = resolve_device(tcfg.device)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    best_path, last_path = out / "best.pt", out / "last.pt"
    info = {
        "model": model_name,
        "config_name": config_name,
        "seed": tcfg.seed,
        "epochs": tcfg.epochs,
        "batch_size": tcfg.batch_size,
        "lr": tcfg.lr,
        "n_train": len(train_idx),
        "n_val": len(val_idx),
        **(run_info or {}),
    }
    torch.manual_seed(tcfg.seed)
    model = build_model(model_name, config).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=tcfg.lr)
    start, best, history = 0, math.inf, []
    if last_path.exists() and not restart:
        ck = load_checkpoint(last_path)
        same = {k: ck.train.get(k) for k in info} == info and ck.config == asdict(config)
        if not same:
            raise CheckpointError(
                f"{last_path}: holds a different run; use another --out or --restart"
            )
        load_weights(model, ck.state_dict, str(last_path))
        opt.load_state_dict(ck.optimizer)
        start, best = ck.train["epoch_done"], ck.train["best_val_loss"]
        history = list(ck.extra.get("history", []))
    norm = PAPER_NORMALISATION  # the cache is built with the paper's constants
    seen = 0
    for epoch in range(start, tcfg.epochs):
        for g in opt.param_groups:
            g["lr"] = tcfg.lr * lr_factor(epoch, tcfg.epochs)
        gen = torch.Generator().manual_seed(tcfg.seed * 1_000_003 + epoch)
        torch.manual_seed(tcfg.seed * 1_000_003 + epoch)  # dropout
        order = train_idx[torch.randperm(len(train_idx), generator=gen).numpy()]
        model.train()
        starts = range(0, len(order), tcfg.batch_size)
        bar = tqdm(
            starts,
            desc=f"epoch {epoch + 1}/{tcfg.epochs}",
            leave=False,
            file=sys.stderr,
            disable=not tcfg.progress,
            unit="batch",
        )
        total = 0.0
        for s in bar:
            if stop_after_batches is not None and seen >= stop_after_batches:
                raise Interrupted(f"stopped after {seen} batches (epoch {epoch + 1})")
            k, ip, inx, y = batch_tensors(
                data, np.sort(order[s : s + tcfg.batch_size]), config, device
            )
            loss = torch.nn.functional.mse_loss(model(k, ip, inx), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(y)
            seen += 1
            bar.set_postfix(loss=f"{loss.item():.2e}")
        val = evaluate_loss(model, data, val_idx, device)
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": total / len(order),
                "val_loss": val,
                "lr": opt.param_groups[0]["lr"],
            }
        )
        state = {"epoch_done": epoch + 1, "best_val_loss": min(best, val), **info}
        if val < best:
            best = val
            save_checkpoint(
                best_path,
                model_name,
                config_name,
                asdict(config),
                model.state_dict(),
                norm,
                train={**state, "val_loss": val},
            )
        save_checkpoint(
            last_path,
            model_name,
            config_name,
            asdict(config),
            model.state_dict(),
            norm,
            train=state,
            optimizer=opt.state_dict(),
            extra={"history": history},
        )
        if tcfg.progress:
            tqdm.write(
                f"epoch {epoch + 1}/{tcfg.epochs}: train {history[-1]['train_loss']:.3e}"
                f" val {val:.3e} (best {best:.3e})",
                file=sys.stderr,
            )
    return TrainResult(best_path, last_path, best, tuple(history))


def fit_terrain_mean(
    data: PackedData, train_idx: np.ndarray, out_dir: Path | str, info: dict
) -> Path:
    """The ``terrain-mean`` reference: mean training stride per label, saved as best.pt."""
    from forecaster.registry import TerrainMean

    ref = TerrainMean.fit(np.asarray(data.target_deg[train_idx], float), data.terrain[train_idx])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("best.pt", "last.pt"):
        save_checkpoint(
            out / name,
            "terrain-mean",
            "",
            {},
            ref.state_dict(),
            PAPER_NORMALISATION,
            train={**info, "n_train": len(train_idx)},
        )
    return out / "best.pt"
