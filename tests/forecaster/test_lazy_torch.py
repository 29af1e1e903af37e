"""The command line and the dataset writer do not import torch until a forecaster is used."""

from __future__ import annotations

import subprocess
import sys


def _imports_torch(code: str) -> bool:
    probe = f"import sys\n{code}\nprint('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1] == "True"


def test_parser_and_dataset_writer_leave_torch_unimported():
    assert not _imports_torch("import exosim.cli as c; c.build_parser()")
    assert not _imports_torch("import exosim.dataset, forecaster.data, forecaster.errors")


def test_the_package_names_still_resolve_and_then_import_torch():
    assert _imports_torch("import forecaster; assert callable(forecaster.load_forecaster)")
    assert _imports_torch("from forecaster import Forecaster, available_forecasters")
