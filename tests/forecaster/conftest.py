"""Shared fixtures: a small dataset in the released layout, written once per session."""

from __future__ import annotations

import shutil

import pytest
import torch

from forecaster.fixtures import write_fixture


@pytest.fixture(scope="session")
def fixture_root(tmp_path_factory):
    """3 subjects x 1 run x 2 sides x 12 strides (72 strides), 48 x 64 depth frames."""
    root = tmp_path_factory.mktemp("tihk")
    records = write_fixture(root, subjects=("S01", "S02", "S03"), strides=12, seed=0)
    return root, records


@pytest.fixture
def fixture_copy(fixture_root, tmp_path):
    """A private copy of the fixture dataset that a test may damage."""
    root, records = fixture_root
    dst = tmp_path / "data"
    shutil.copytree(root, dst, ignore=shutil.ignore_patterns(".forecaster-cache"))
    return dst, records


@pytest.fixture(autouse=True)
def _one_thread():
    """Same thread count in every test, so CPU results are bit-reproducible."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
