import pickle

import pytest
import torch

from forecaster.checkpoint import (
    CODE_VERSION,
    build_from_checkpoint,
    load_checkpoint,
    save_checkpoint,
)
from forecaster.errors import CheckpointError
from forecaster.model import CONFIGS, SFTIK
from forecaster.preprocess import PAPER_NORMALISATION


def _save(path, model="sftik", config=None, state=None, **kw):
    cfg = config or CONFIGS["tiny"].to_dict()
    state = state if state is not None else SFTIK(CONFIGS["tiny"]).state_dict()
    save_checkpoint(path, model, "tiny", cfg, state, PAPER_NORMALISATION, **kw)


def test_round_trip_rebuilds_the_same_model(tmp_path):
    torch.manual_seed(0)
    m = SFTIK(CONFIGS["tiny"]).eval()
    _save(tmp_path / "c.pt", state=m.state_dict())
    ck = load_checkpoint(tmp_path / "c.pt")
    assert ck.model == "sftik" and ck.config == CONFIGS["tiny"].to_dict()
    assert ck.normalisation == PAPER_NORMALISATION
    m2 = build_from_checkpoint(ck)
    x = (torch.rand(1, 19, 100), torch.rand(1, 1, 224, 224), torch.rand(1, 1, 224, 224))
    torch.testing.assert_close(m(*x), m2(*x), rtol=0, atol=0)


def test_weights_that_do_not_fit_the_config_are_named(tmp_path):
    _save(tmp_path / "c.pt", config=CONFIGS["small"].to_dict())  # tiny weights, small config
    with pytest.raises(CheckpointError, match="weights do not match the config; .*shape: "):
        build_from_checkpoint(load_checkpoint(tmp_path / "c.pt"))


def test_other_code_version_or_format_is_refused(tmp_path):
    _save(tmp_path / "c.pt")
    obj = torch.load(tmp_path / "c.pt", weights_only=True)
    obj["code_version"] = CODE_VERSION["sftik"] + 1
    torch.save(obj, tmp_path / "v.pt")
    with pytest.raises(CheckpointError, match="code version 2, this code is version 1"):
        load_checkpoint(tmp_path / "v.pt")
    obj["format"] = 99
    torch.save(obj, tmp_path / "f.pt")
    with pytest.raises(CheckpointError, match="format 99"):
        load_checkpoint(tmp_path / "f.pt")


class Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def test_code_in_a_checkpoint_is_never_unpickled(tmp_path):
    with open(tmp_path / "evil.pt", "wb") as f:
        pickle.dump({"format": 1, "x": Evil()}, f, protocol=2)
    with pytest.raises(CheckpointError, match="unreadable checkpoint"):
        load_checkpoint(tmp_path / "evil.pt")


def test_missing_and_garbage_files(tmp_path):
    with pytest.raises(CheckpointError, match="checkpoint file missing"):
        load_checkpoint(tmp_path / "none.pt")
    (tmp_path / "g.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(tmp_path / "g.pt")
