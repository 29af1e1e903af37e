"""Learned model families by name: ``build_model("sftik", "paper")``."""

from __future__ import annotations

import torch.nn as nn

from forecaster.baselines import BASELINE_CLASSES, BASELINE_CONFIGS
from forecaster.errors import ConfigError
from forecaster.model import CONFIGS, SFTIK, SFTIKConfig

FAMILIES: dict[str, tuple[type[nn.Module], type, dict]] = {
    "sftik": (SFTIK, SFTIKConfig, CONFIGS),
    **{
        name: (cls, cfg_cls, BASELINE_CONFIGS[name])
        for name, (cls, cfg_cls) in BASELINE_CLASSES.items()
    },
}


def model_names() -> list[str]:
    return list(FAMILIES)


def get_config(model: str, config: str):
    """The named config of a model family, e.g. ``get_config("sftik", "small")``."""
    if model not in FAMILIES:
        raise ConfigError(f"unknown model {model!r}; choose one of {model_names()}")
    named = FAMILIES[model][2]
    if config not in named:
        raise ConfigError(f"unknown config {config!r} for {model}; choose one of {sorted(named)}")
    return named[config]


def config_from_dict(model: str, d: dict):
    if model not in FAMILIES:
        raise ConfigError(f"unknown model {model!r}; choose one of {model_names()}")
    return FAMILIES[model][1].from_dict(d)


def build_model(model: str, config) -> nn.Module:
    """A freshly initialised model; ``config`` is a name or a config object of that family."""
    cfg = get_config(model, config) if isinstance(config, str) else config
    cls, cfg_cls, _ = FAMILIES[model]
    if not isinstance(cfg, cfg_cls):
        raise ConfigError(f"{model} needs a {cfg_cls.__name__}, got {type(cfg).__name__}")
    return cls(cfg)
