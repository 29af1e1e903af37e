from dataclasses import replace

import pytest
import torch

from forecaster.errors import ConfigError
from forecaster.model import CONFIGS, PAPER, SFTIK, SFTIKConfig, n_params, weight_megabytes


def _paper_params(d=768, blocks=18, patch=224 * 16, ch=1, n_img=14):
    block = 12 * d * d + 13 * d  # qkv, proj, 2-layer MLP (4 d), two LayerNorms
    kin = 190 * d + d + 10 * d  # patch Linear + positions
    img = patch * ch * d + d + n_img * d  # conv + positions
    head = d * 256 + 256 + 256 * 100 + 100
    return blocks * block + kin + img + head


def test_paper_parameter_count_by_hand():
    with torch.device("meta"):
        m = SFTIK(PAPER)
    assert n_params(m) == _paper_params() == 130_722_660  # the paper: about 130.7 M


def test_token_counts():
    assert PAPER.n_kin_tokens == 10 and PAPER.n_image_tokens == 14
    assert CONFIGS["height-patch"].n_image_tokens == 14
    assert CONFIGS["square-patch"].n_image_tokens == 196


def _narrow(cfg: SFTIKConfig) -> SFTIKConfig:
    return replace(cfg, d_emb=16, n_heads=2, n1=1, n2=1, head_hidden=8)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_named_config_runs(name):
    cfg = _narrow(CONFIGS[name])
    torch.manual_seed(0)
    m = SFTIK(cfg).eval()
    k = torch.rand(2, 19, 100)
    i = torch.rand(2, cfg.image_channels, 224, 224)
    y = m(k, i, i)
    assert y.shape == (2, 100) and torch.isfinite(y).all()


def test_unused_inputs_are_ignored():
    cfg = _narrow(CONFIGS["no-imu"])
    m = SFTIK(cfg).eval()
    i = torch.rand(1, 1, 224, 224)
    assert m.kin_embed is None
    torch.testing.assert_close(m(None, None, i), m(torch.rand(1, 19, 100), torch.rand_like(i), i))


def test_sandwich_mixes_kinematics_and_next_image_only_in_stage_2():
    # With N2 = 0 the K / I_prev branch and the I_next branch never meet before the mean:
    # the output is affine in the two branch means, so changing I_next shifts the output by
    # the same amount whatever the kinematics are.
    cfg = replace(_narrow(PAPER), n2=0, head_hidden=8)
    m = SFTIK(cfg).eval()
    m.head = torch.nn.Linear(cfg.d_emb, 100)  # a linear head keeps the output affine
    k1, k2 = torch.rand(1, 19, 100), torch.rand(1, 19, 100)
    ip, a, b = (torch.rand(1, 1, 224, 224) for _ in range(3))
    d1 = m(k1, ip, a) - m(k1, ip, b)
    d2 = m(k2, ip, a) - m(k2, ip, b)
    torch.testing.assert_close(d1, d2)


def test_late_fusion_shares_one_image_stack():
    m = SFTIK(_narrow(CONFIGS["late-fusion"]))
    assert m.stage1_i is not None and m.stage1_k is not None
    assert n_params(SFTIK(_narrow(CONFIGS["late-fusion"]))) == n_params(SFTIK(_narrow(PAPER)))


def test_small_config_fits_10_mb():
    with torch.device("meta"):
        m = SFTIK(CONFIGS["small"])
    assert weight_megabytes(m) <= 10.0


def test_bad_configs_fail_with_the_value():
    with pytest.raises(ConfigError, match="fusion 'middle'"):
        SFTIKConfig(fusion="middle")
    with pytest.raises(ConfigError, match="does not tile"):
        SFTIKConfig(image_patch=(224, 15))
    with pytest.raises(ConfigError, match="no multiple of n_heads"):
        SFTIKConfig(d_emb=100, n_heads=12)


def test_config_round_trips_through_a_dict():
    for cfg in CONFIGS.values():
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.to_dict().items()}
        assert SFTIKConfig.from_dict(d) == cfg


def test_inference_patch_matmul_equals_the_conv():
    """The CPU inference path of the image embedding is the conv, reshaped (float rounding)."""
    import torch

    from forecaster.model import CONFIGS, ImageEmbed

    for name in ("tiny", "square-patch", "rgbd"):
        emb = ImageEmbed(CONFIGS[name]).eval()
        img = torch.rand(2, CONFIGS[name].image_channels, 224, 224)
        with torch.enable_grad():
            conv = emb(img).detach()  # the conv path (gradients on)
        with torch.inference_mode():
            fast = emb(img)
        torch.testing.assert_close(fast, conv, rtol=1e-5, atol=1e-5)


def test_packed_linear_inference_equals_the_plain_linear():
    """The oneDNN-packed inference path gives nn.Linear's numbers, at any row count, and
    follows the weight when it changes (as after an optimiser step)."""
    import torch

    from forecaster.model import PACK_MIN_WEIGHTS, PackedLinear

    torch.manual_seed(0)
    layer = PackedLinear(512, 1024)
    assert layer.weight.numel() >= PACK_MIN_WEIGHTS  # takes the packed path
    for shape in ((14, 512), (2, 38, 512), (1, 512)):
        x = torch.randn(*shape)
        plain = torch.nn.functional.linear(x, layer.weight, layer.bias).detach()
        with torch.inference_mode():
            fast = layer(x)
        assert fast.shape == plain.shape
        torch.testing.assert_close(fast, plain, rtol=1e-5, atol=1e-5)
    with torch.no_grad():
        layer.weight.mul_(-2.0)
        x = torch.randn(5, 512)
        torch.testing.assert_close(
            layer(x), torch.nn.functional.linear(x, layer.weight, layer.bias), rtol=1e-5, atol=1e-5
        )
    x = torch.randn(3, 512, requires_grad=True)
    layer(x).sum().backward()  # training keeps autograd
    assert x.grad is not None and layer.weight.grad is not None
