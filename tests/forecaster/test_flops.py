from dataclasses import replace

import pytest

from forecaster.flops import image_branch_gmacs, model_cost
from forecaster.model import PAPER


def test_paper_params_and_macs():
    c = model_cost("sftik", "paper")
    assert c["params"] / 1e6 == pytest.approx(130.7, abs=0.2)
    assert c["gmacs"] == pytest.approx(3.31, abs=0.02)
    # attention's two products add ~0.02 G (sftik.md)
    assert c["gmacs_with_attention"] - c["gmacs"] == pytest.approx(0.02, abs=0.005)


def test_paper_macs_by_hand():
    d = 768
    per_token_block = 3 * d * d + d * d + 2 * 4 * d * d  # qkv, proj, MLP
    blocks = (24 + 14) * 6 + 38 * 6  # token-blocks: stage 1 both branches, then stage 2
    embed = 10 * 190 * d + 2 * 14 * 224 * 16 * d
    head = d * 256 + 256 * 100
    assert model_cost("sftik", "paper")["gmacs"] * 1e9 == blocks * per_token_block + embed + head


@pytest.mark.parametrize(
    "change, expect",
    [
        ({}, 0.63),  # depth, width-level patch
        ({"image_patch": (16, 224)}, 0.63),  # height-level patch
        ({"image_patch": (16, 16)}, 8.37),  # square patch
        ({"image_input": "rgb"}, 0.71),
        ({"image_input": "rgbd"}, 0.75),
    ],
)
def test_image_embedding_variants_match_the_paper(change, expect):
    assert image_branch_gmacs(replace(PAPER, **change), n_blocks=6) == pytest.approx(
        expect, abs=0.02
    )


def test_vit_patchtst_matches_the_paper():
    assert model_cost("vit-patchtst", "paper")["gmacs"] == pytest.approx(33.7, abs=0.1)
