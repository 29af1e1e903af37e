"""The results page: rows trained once, evaluated on the fold's test subjects, paper numbers."""

from forecaster.fixtures import write_fixture
from forecaster.results import PAPER, ROWS, Row, build_results, findings, write_results


def test_results_page_from_a_fixture(tmp_path):
    data = tmp_path / "data"
    write_fixture(data, subjects=tuple(f"S{i:02d}" for i in range(1, 11)), strides=6, seed=1)
    rows = (Row("SFTIK (small)", "sftik", "tiny", "SFTIK"), ROWS[-2], ROWS[-1])
    res = build_results(data, tmp_path / "runs", fold=0, epochs=1, rows=rows)
    assert res["split"]["test"] == ["S08", "S09"] and res["split"]["val"] == ["S02"]
    assert set(res["rows"]) == {"SFTIK (small)", "last-stride", "terrain-mean"}
    for r in res["rows"].values():
        assert r["overall"]["n"] == 2 * 6 * 2  # 2 test subjects x 6 strides x 2 sides
    ckpt = tmp_path / "runs" / "fold0" / "sftik-tiny" / "best.pt"
    stamp = ckpt.stat().st_mtime_ns
    again = build_results(data, tmp_path / "runs", fold=0, epochs=1, rows=rows)
    assert ckpt.stat().st_mtime_ns == stamp  # evaluated, not retrained
    assert again["rows"]["last-stride"] == res["rows"]["last-stride"]
    out = tmp_path / "docs" / "results.md"
    write_results(res, out, "fixture data")
    text = out.read_text()
    assert f"{PAPER['SFTIK']['rmse']:.3f}" in text and "fixture data" in text
    assert out.with_suffix(".json").is_file()
    lines = findings(res)
    assert any("last-stride" in f for f in lines) and all("reproduced" in f for f in lines)
