"""``exosim train``, ``evaluate-forecaster``, ``flops`` and ``export-onnx`` (see README.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from forecaster.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train a forecaster on a dataset in the TIHK layout")
    p.add_argument("--data", required=True, type=Path, help="ROOT/Sxx/rr/meta_*.csv dataset")
    p.add_argument(
        "--model",
        required=True,
        help="sftik, vit-patchtst, resnet-lstm, mobilenet-mlp or terrain-mean",
    )
    p.add_argument("--config", default="small", help="named config (paper, small, ...)")
    p.add_argument("--fold", type=int, default=0, help="cross-validation fold 0..4")
    p.add_argument("--epochs", type=int, default=200)
    p.add_argument("--device", default="cpu", help="cpu or cuda[:N]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, type=Path, help="folder for best.pt and last.pt")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=2e-4)
    p.add_argument("--restart", action="store_true", help="ignore an existing last.pt")
    _data_args(p)
    p.set_defaults(func=cmd_train)

    p = subparsers.add_parser("evaluate-forecaster", help="RMSE and PCC of a forecaster")
    p.add_argument("--data", required=True, type=Path)
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", type=Path, help="a best.pt / last.pt")
    who.add_argument(
        "--model",
        choices=["last-stride", "terrain-mean"],
        help="a reference instead of a checkpoint (terrain-mean: fitted on the "
        "fold's training subjects)",
    )
    p.add_argument("--fold", type=int, default=None, help="default: the checkpoint's, else 0")
    p.add_argument("--split", choices=["test", "val", "train", "all"], default="test")
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--plots", type=Path, help="folder for forecast-vs-actual plots")
    _data_args(p)
    p.set_defaults(func=cmd_evaluate)

    p = subparsers.add_parser("flops", help="parameters and multiply-accumulates of a model")
    p.add_argument("--model", required=True)
    p.add_argument("--config", default="paper")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_flops)

    p = subparsers.add_parser("export-onnx", help="export a checkpoint to ONNX (degrees out)")
    p.add_argument("checkpoint", type=Path)
    p.add_argument("out", type=Path)
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser(
        "results", help="results page: SFTIK, ablations and references vs the paper"
    )
    p.add_argument("--data", required=True, type=Path, help="dataset (released layout)")
    p.add_argument("--runs", required=True, type=Path, help="folder for the rows' checkpoints")
    p.add_argument("--out", type=Path, default=Path("docs/results.md"))
    p.add_argument("--fold", type=int, default=0)
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--no-train", action="store_true", help="fail instead of training a row")
    p.add_argument("--note", default="", help="a line about the data, put under the title")
    p.set_defaults(func=cmd_results)


def _data_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--skip-bad",
        action="store_true",
        help="skip (and count) missing or corrupt rows instead of failing",
    )
    p.add_argument(
        "--cache", type=Path, default=None, help="cache folder (default DATA/.forecaster-cache)"
    )


def _load(args, cfg):
    from forecaster.packed import load_packed

    data = load_packed(
        args.data,
        tuple(cfg.image_size) if cfg else (224, 224),
        color=bool(cfg) and cfg.image_input != "depth",
        on_error="skip" if args.skip_bad else "raise",
        cache_dir=args.cache,
    )
    if data.skipped:
        print(
            f"skipped {len(data.skipped)} bad rows or files; first: {data.skipped[0]}",
            file=sys.stderr,
        )
    return data


def _split_indices(data, fold: int):
    from forecaster.folds import fold_split

    split = fold_split(np.unique(data.subject).tolist(), fold)
    idx = {
        part: np.flatnonzero(np.isin(data.subject, getattr(split, part)))
        for part in ("train", "val", "test")
    }
    return split, idx


def cmd_train(args) -> int:
    from forecaster.train import TrainConfig, fit_terrain_mean, train
    from forecaster.zoo import get_config

    if args.model == "last-stride":
        raise ConfigError("last-stride needs no training; evaluate it with --model last-stride")
    cfg = None if args.model == "terrain-mean" else get_config(args.model, args.config)
    data = _load(args, cfg)
    split, idx = _split_indices(data, args.fold)
    info = {
        "fold": args.fold,
        "split_rule": split.rule,
        "train_subjects": list(split.train),
        "val_subjects": list(split.val),
        "test_subjects": list(split.test),
    }
    if cfg is None:
        path = fit_terrain_mean(data, idx["train"], args.out, info)
        print(f"terrain-mean of {len(idx['train'])} strides -> {path}")
        return 0
    for part in ("train", "val"):
        if not len(idx[part]):
            raise ConfigError(
                f"fold {args.fold} has no {part} strides (subjects {getattr(split, part)})"
            )
    tcfg = TrainConfig(
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        device=args.device,
        progress=sys.stderr.isatty(),
    )
    res = train(
        data,
        args.model,
        args.config,
        cfg,
        idx["train"],
        idx["val"],
        args.out,
        tcfg,
        run_info=info,
        restart=args.restart,
    )
    print(
        f"best validation loss {res.best_val_loss:.4e} -> {res.best_path} (last: {res.last_path})"
    )
    return 0


def cmd_evaluate(args) -> int:
    from forecaster.checkpoint import load_checkpoint
    from forecaster.evaluate import format_report, plot_terrains, summarise
    from forecaster.registry import LastStride, TerrainMean, from_checkpoint
    from forecaster.train import resolve_device
    from forecaster.zoo import config_from_dict

    ckpt = load_checkpoint(args.checkpoint) if args.checkpoint else None
    fold = args.fold if args.fold is not None else (ckpt.train.get("fold", 0) if ckpt else 0)
    cfg = (
        config_from_dict(ckpt.model, ckpt.config) if ckpt and ckpt.model != "terrain-mean" else None
    )
    data = _load(args, cfg)
    split, idx = _split_indices(data, fold)
    idx["all"] = np.arange(len(data))
    sel = idx[args.split]
    if not len(sel):
        raise ConfigError(f"fold {fold} has no {args.split} strides")
    if ckpt is not None:
        fc = from_checkpoint(ckpt, resolve_device(args.device))
    elif args.model == "terrain-mean":
        fc = TerrainMean.fit(
            np.asarray(data.target_deg[idx["train"]], float), data.terrain[idx["train"]]
        )
    else:
        fc = LastStride()
    pred = fc.predict_packed(data, sel)
    true = np.asarray(data.target_deg[sel], float)
    report = summarise(pred, true, data.subject[sel], data.terrain[sel], data.transition[sel])
    report["fold"], report["split"], report["forecaster"] = fold, args.split, fc.name
    if args.plots:
        plot_terrains(pred, true, data.terrain[sel], args.plots)
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0


def cmd_results(args) -> int:
    from forecaster.results import build_results, write_results

    res = build_results(
        args.data,
        args.runs,
        fold=args.fold,
        epochs=args.epochs,
        seed=args.seed,
        device=args.device,
        train_missing=not args.no_train,
    )
    write_results(res, args.out, args.note)
    print(f"wrote {args.out} and {args.out.with_suffix('.json')}")
    return 0


def cmd_flops(args) -> int:
    from forecaster.flops import model_cost

    cost = model_cost(args.model, args.config)
    if args.json:
        print(json.dumps(cost))
    else:
        print(
            f"{args.model}:{args.config}: {cost['params'] / 1e6:.2f} M parameters, "
            f"{cost['gmacs']:.3f} G MACs (linear + conv), "
            f"{cost['gmacs_with_attention']:.3f} G MACs with attention"
        )
    return 0


def cmd_export(args) -> int:
    from forecaster.checkpoint import build_from_checkpoint, load_checkpoint
    from forecaster.export import export_module, max_difference_deg

    ckpt = load_checkpoint(args.checkpoint)
    if ckpt.model == "terrain-mean":
        raise ConfigError(f"{args.checkpoint}: terrain-mean has no network to export")
    model = build_from_checkpoint(ckpt)
    export_module(model, args.out)
    diff = max_difference_deg(model, args.out)
    print(f"{args.out}: onnxruntime vs torch max |difference| {diff:.2e} deg")
    return 0
