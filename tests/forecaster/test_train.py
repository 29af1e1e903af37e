import math

import numpy as np
import pytest
import torch

from forecaster.checkpoint import build_from_checkpoint, load_checkpoint
from forecaster.errors import CheckpointError, DeviceError
from forecaster.fixtures import write_fixture
from forecaster.model import CONFIGS
from forecaster.packed import load_packed
from forecaster.registry import NeuralForecaster
from forecaster.train import Interrupted, TrainConfig, evaluate_loss, lr_factor, train
from forecaster.zoo import build_model

TINY = CONFIGS["tiny"]


def test_paper_schedule_hand_values():
    assert lr_factor(0) == pytest.approx(0.2)
    assert lr_factor(25) == pytest.approx(0.6)  # half-way up the cosine ramp 0.2 -> 1
    assert lr_factor(50) == pytest.approx(1.0)
    assert lr_factor(115) == pytest.approx(0.51)  # half-way down 1 -> 0.02
    assert lr_factor(180) == pytest.approx(0.02) and lr_factor(199) == 0.02
    # other epoch counts scale the same curve
    assert lr_factor(5, 20) == pytest.approx(1.0) and lr_factor(18, 20) == pytest.approx(0.02)


@pytest.fixture(scope="module")
def data(fixture_root):
    return load_packed(fixture_root[0])


def _split(data):
    return np.flatnonzero(data.subject != "S03"), np.flatnonzero(data.subject == "S03")


def test_a_few_epochs_lower_the_validation_loss(data, tmp_path):
    tr, va = _split(data)
    torch.manual_seed(0)
    before = evaluate_loss(build_model("sftik", TINY), data, va, "cpu")
    tcfg = TrainConfig(epochs=4, batch_size=8, progress=False)  # 6 steps an epoch
    res = train(data, "sftik", "tiny", TINY, tr, va, tmp_path, tcfg)
    assert res.best_val_loss < 0.7 * before
    assert [h["epoch"] for h in res.history] == [1, 2, 3, 4]
    assert res.best_path.is_file() and res.last_path.is_file()
    best = load_checkpoint(res.best_path)
    assert best.train["val_loss"] == pytest.approx(min(h["val_loss"] for h in res.history))


def _weights(path):
    return load_checkpoint(path).state_dict


def test_interrupted_run_resumes_to_the_same_weights(data, tmp_path):
    tr, va = _split(data)
    tcfg = TrainConfig(epochs=3, seed=7, progress=False)
    full = train(data, "sftik", "tiny", TINY, tr, va, tmp_path / "a", tcfg)
    with pytest.raises(Interrupted):  # 2 batches per epoch: dies inside epoch 2
        train(data, "sftik", "tiny", TINY, tr, va, tmp_path / "b", tcfg, stop_after_batches=3)
    assert load_checkpoint(tmp_path / "b" / "last.pt").train["epoch_done"] == 1
    resumed = train(data, "sftik", "tiny", TINY, tr, va, tmp_path / "b", tcfg)
    assert resumed.history == full.history
    a, b = _weights(full.last_path), _weights(resumed.last_path)
    assert all(torch.equal(a[k], b[k]) for k in a)  # bit-identical: deterministic on CPU
    c = train(
        data,
        "sftik",
        "tiny",
        TINY,
        tr,
        va,
        tmp_path / "c",
        TrainConfig(epochs=1, seed=8, progress=False),
    )
    assert not torch.equal(_weights(c.last_path)["head.3.weight"], a["head.3.weight"])


def test_resuming_a_different_run_is_refused(data, tmp_path):
    tr, va = _split(data)
    train(data, "sftik", "tiny", TINY, tr, va, tmp_path, TrainConfig(epochs=1, progress=False))
    with pytest.raises(CheckpointError, match="different run"):
        train(
            data,
            "sftik",
            "tiny",
            TINY,
            tr,
            va,
            tmp_path,
            TrainConfig(epochs=1, seed=3, progress=False),
        )


def test_cuda_without_a_gpu_is_a_clear_error(data, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    tr, va = _split(data)
    with pytest.raises(DeviceError, match="no CUDA GPU"):
        train(data, "sftik", "tiny", TINY, tr, va, tmp_path, TrainConfig(epochs=1, device="cuda"))


@pytest.mark.slow
def test_small_model_overfits_64_strides(tmp_path):
    write_fixture(tmp_path / "d", subjects=("S01", "S02"), strides=32, seed=0)
    data = load_packed(tmp_path / "d")
    idx = np.flatnonzero(data.side == "left")[:64]
    # 8 steps an epoch at 3e-3 (the paper's 2e-4 and batch 32 take far longer to memorise)
    tcfg = TrainConfig(epochs=300, lr=3e-3, batch_size=8, progress=False)
    res = train(data, "sftik", "tiny", TINY, idx, idx, tmp_path / "run", tcfg)
    f = NeuralForecaster(build_from_checkpoint(load_checkpoint(res.best_path)), "tiny")
    err = f.predict_packed(data, idx) - data.target_deg[idx]
    rmse = math.sqrt(float(np.mean(err**2)))
    print(f"overfit RMSE {rmse:.3f} deg")
    assert rmse < 1.0
