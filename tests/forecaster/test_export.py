import numpy as np
import torch

from forecaster.export import export_module, max_difference_deg
from forecaster.model import CONFIGS, SFTIK


def test_onnxruntime_equals_torch_within_1e_4_deg(tmp_path):
    torch.manual_seed(0)
    model = SFTIK(CONFIGS["small"]).eval()
    path = export_module(model, tmp_path / "small.onnx")
    assert path.stat().st_size > 1e6
    assert max_difference_deg(model, path, batch=3) < 1e-4


def test_export_without_imu_takes_only_the_next_image(tmp_path):
    from dataclasses import replace

    import onnxruntime as ort

    cfg = replace(CONFIGS["no-imu"], d_emb=32, n_heads=2, n1=1, n2=1)
    model = SFTIK(cfg).eval()
    path = export_module(model, tmp_path / "m.onnx")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["image_next"]
    assert np.isfinite(
        sess.run(
            None,
            {"image_next": np.random.default_rng(0).random((2, 1, 224, 224), dtype=np.float32)},
        )[0]
    ).all()
