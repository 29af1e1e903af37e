"""Forecaster latency (batch 1, one CPU thread, torch and onnxruntime) and GPU training speed.

    python bench/bench_forecaster.py                 # paper + small configs, CPU latency
    python bench/bench_forecaster.py --configs small # quicker
    python bench/bench_forecaster.py --gpu-epoch     # one paper-config epoch over 28,402
                                                     # synthetic strides on CUDA: strides/s

Prints Markdown rows for BENCHMARKS.md ("## Forecaster"). Latency is the median of
``--repeats`` forward passes after warm-up, on normalised inputs; "predict" adds the
interface's preprocessing of raw inputs (19 x 120 kinematics, two 480 x 640 depth frames).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from forecaster.export import example_inputs, export_module
from forecaster.model import CONFIGS, SFTIK
from forecaster.registry import NeuralForecaster, compile_for_inference


def cpu_name() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown CPU"


def median_ms(fn, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def onnxruntime_ms(model, xs, repeats: int) -> float:
    """Median onnxruntime latency, ms, of ``model`` exported to ONNX, one thread, batch 1."""
    import onnxruntime as ort

    with tempfile.TemporaryDirectory() as tmp:
        path = export_module(model, Path(tmp) / "model.onnx")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        feed = {n: x.numpy() for n, x in zip(model.config.inputs, xs, strict=True)}
        return median_ms(lambda: sess.run(None, feed), repeats)


def cpu_latency(name: str, repeats: int) -> dict[str, float]:

    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = SFTIK(CONFIGS[name]).eval()
    xs = example_inputs(model.config)
    with torch.inference_mode():
        t_torch = median_ms(lambda: model(*xs), repeats)
    f = NeuralForecaster(model, name)
    rng = np.random.default_rng(0)
    k, a, b = (
        rng.normal(size=(19, 120)),
        rng.uniform(0.3, 6, (480, 640)),
        rng.uniform(0.3, 6, (480, 640)),
    )
    t_predict = median_ms(lambda: f.predict(k, a, b), repeats)
    compiled = compile_for_inference(model)
    with torch.no_grad():
        t0 = time.perf_counter()
        compiled(*xs)  # compiles
        t_compile_s = time.perf_counter() - t0
        t_compiled = median_ms(lambda: compiled(*xs), repeats)
    t_ort = onnxruntime_ms(model, xs, repeats)
    return {
        "torch_ms": t_torch,
        "torch_compiled_ms": t_compiled,
        "compile_s": t_compile_s,
        "predict_ms": t_predict,
        "onnxruntime_ms": t_ort,
    }


def gpu_epoch(n: int = 28_402, batch: int = 32) -> dict:
    """One training epoch of the paper config over ``n`` random strides held on the GPU."""
    if not torch.cuda.is_available():
        raise SystemExit("--gpu-epoch needs a CUDA GPU")
    dev = "cuda"
    torch.manual_seed(0)
    model = SFTIK(CONFIGS["paper"]).to(dev).train()
    opt = torch.optim.Adam(model.parameters(), lr=2e-4)
    kin = torch.rand(n, 19, 100, device=dev) * 0.2 - 0.1
    img = torch.rand(n, 1, 224, 224, device=dev, dtype=torch.float16)  # 2.8 GB as float16
    target = torch.rand(n, 100, device=dev)

    def step(idx):
        nxt = torch.roll(idx, 1)
        y = model(kin[idx], img[idx].float(), img[nxt].float())
        loss = torch.nn.functional.mse_loss(y, target[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for _ in range(5):  # warm-up
        step(torch.randint(0, n, (batch,), device=dev))
    torch.cuda.synchronize()
    order = torch.randperm(n, device=dev)
    t0 = time.perf_counter()
    for s in range(0, n, batch):
        step(order[s : s + batch])
    torch.cuda.synchronize()
    dt = time.perf_counter() - t0
    return {"device": torch.cuda.get_device_name(), "seconds": dt, "strides_per_s": n / dt}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="+", default=["paper", "small"])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--gpu-epoch", action="store_true")
    args = ap.parse_args()
    if args.gpu_epoch:
        r = gpu_epoch()
        print(f"| SFTIK paper, 1 epoch of 28,402 synthetic strides, batch 32, fp32 | {r['device']} "
              f"| {r['seconds']:.1f} s | {r['strides_per_s']:.0f} strides/s |")  # fmt: skip
        return
    print(f"CPU: {cpu_name()}; torch {torch.__version__}; batch 1; one thread")
    print(
        "| config | torch eager (ms) | torch.compile (ms; compile s) | predict() incl. "
        "preprocessing (ms) | onnxruntime (ms) |"
    )
    print("|---|---|---|---|---|")
    for name in args.configs:
        r = cpu_latency(name, args.repeats)
        print(
            f"| {name} | {r['torch_ms']:.1f} | {r['torch_compiled_ms']:.1f}; "
            f"{r['compile_s']:.0f} | {r['predict_ms']:.1f} | {r['onnxruntime_ms']:.1f} |"
        )


if __name__ == "__main__":
    main()
