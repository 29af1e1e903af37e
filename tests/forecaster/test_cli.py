import json

from exosim.cli import main

import pytest


def test_flops_json(capsys):
    assert main(["flops", "--model", "sftik", "--config", "paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"model", "config", "params", "gmacs", "gmacs_with_attention"}
    assert out["params"] == 130_722_660 and round(out["gmacs"], 2) == 3.31


def test_train_evaluate_export(fixture_root, tmp_path, capsys):
    root, _ = fixture_root
    out = tmp_path / "run"
    args = ["train", "--data", str(root), "--model", "sftik", "--config", "tiny", "--epochs", "2",
            "--out", str(out), "--fold", "1"]  # fmt: skip
    assert main(args) == 0
    assert (out / "best.pt").is_file() and (out / "last.pt").is_file()
    assert main(args) == 0  # a finished run resumes to its end at once
    capsys.readouterr()
    assert main(["evaluate-forecaster", "--data", str(root), "--checkpoint", str(out / "best.pt"),
                 "--json", "--plots", str(tmp_path / "plots")]) == 0  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert rep["fold"] == 1 and rep["overall"]["n"] == 24  # fold 1 tests S02 (of S01..S03)
    assert set(rep) >= {"overall", "terrain", "transitions"}
    assert set(rep["overall"]) >= {"rmse_deg", "rmse_sd_deg", "pcc", "pcc_sd", "n"}
    assert (tmp_path / "plots" / "forecast_vs_actual.png").is_file()
    assert main(["export-onnx", str(out / "best.pt"), str(tmp_path / "m.onnx")]) == 0
    assert "deg" in capsys.readouterr().out


def test_references_evaluate_without_a_checkpoint(fixture_root, tmp_path, capsys):
    root, _ = fixture_root
    for ref in ("last-stride", "terrain-mean"):
        assert main(["evaluate-forecaster", "--data", str(root), "--model", ref, "--json"]) == 0
        rep = json.loads(capsys.readouterr().out)
        assert rep["forecaster"] == ref and rep["overall"]["n"] == 24
    assert (
        main(["train", "--data", str(root), "--model", "terrain-mean", "--out", str(tmp_path)]) == 0
    )
    capsys.readouterr()
    assert main(["evaluate-forecaster", "--data", str(root), "--checkpoint",
                 str(tmp_path / "best.pt"), "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["forecaster"] == "terrain-mean"


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["train", "--data", "/nonexistent", "--model", "sftik", "--out", "/tmp/x"],
            "data folder missing",
        ),
        (["flops", "--model", "gpt", "--config", "paper"], "unknown model 'gpt'"),
        (
            ["evaluate-forecaster", "--data", ".", "--checkpoint", "/nonexistent.pt"],
            "checkpoint file missing",
        ),
    ],
)
def test_user_errors_are_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
