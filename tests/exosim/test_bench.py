"""exosim bench: the BENCHMARKS.md block is appended once, then replaced in place; the
markdown names the machine. (The measurements themselves are not tested: they are timings.)"""

from __future__ import annotations

from exosim.commands import bench
from exosim.errors import ConfigError

import pytest

INFO = {"cpu": "Test CPU", "cores": "2", "load_avg_1min": "0.5", "python": "3.11",
        "mujoco": "4.0.1", "torch": "2.13", "onnxruntime": "1.32", "date_utc": "today"}  # fmt: skip


def test_block_is_appended_once_then_replaced(tmp_path):
    p = tmp_path / "BENCHMARKS.md"
    p.write_text("# Benchmarks\n\nhand-written text\n")
    bench.update_benchmarks(p, bench.markdown_block([("run", "rtf", "4.0")], INFO))
    bench.update_benchmarks(p, bench.markdown_block([("run", "rtf", "5.0")], INFO))
    text = p.read_text()
    assert text.startswith("# Benchmarks\n\nhand-written text\n")
    assert text.count(bench.BEGIN) == 1 and text.count(bench.END) == 1
    assert "| run | rtf | 5.0 |" in text and "| run | rtf | 4.0 |" not in text
    assert "Test CPU, 2 cores" in text


def test_a_lone_marker_is_refused(tmp_path):
    p = tmp_path / "B.md"
    p.write_text(f"x\n{bench.BEGIN}\n")
    with pytest.raises(ConfigError, match="only one of the markers"):
        bench.update_benchmarks(p, bench.markdown_block([], INFO))


def test_run_all_with_every_part_skipped_writes_the_machine(tmp_path, capsys):
    p = tmp_path / "B.md"
    rc = bench.main(["--skip", *bench.PARTS, "--write", "--benchmarks", str(p)])
    assert rc == 0
    assert bench.cpu_name() in p.read_text()
    assert "| part | quantity | value |" in capsys.readouterr().out
