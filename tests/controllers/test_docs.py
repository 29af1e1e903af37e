"""The docstring examples of every controllers module run as written."""

import doctest
import importlib

import pytest

MODULES = ["base", "phase", "impedance", "baselines", "safety", "metrics"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(f"controllers.{name}")
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0
