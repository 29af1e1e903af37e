"""User-facing errors of the forecaster. ``exosim`` prints them as one line and exits with 2."""

from __future__ import annotations


class ForecasterError(Exception):
    """Base of every forecaster error caused by bad input (files, arguments, checkpoints)."""


class DataError(ForecasterError):
    """A dataset file or row is missing or corrupt. The message names the file and the row."""

    def __init__(self, path: str, problem: str, row: int | None = None):
        self.path = str(path)
        self.row = row
        self.problem = problem
        where = self.path if row is None else f"{self.path} row {row}"
        super().__init__(f"{where}: {problem}")


class CheckpointError(ForecasterError):
    """A checkpoint that cannot be read or does not match its config or this code's version."""


class ConfigError(ForecasterError):
    """An unknown model or config name, or an inconsistent model configuration."""


class InputError(ForecasterError):
    """An input to ``predict`` with the wrong shape, channel count or value range."""


class DeviceError(ForecasterError):
    """A requested torch device that is not available here (e.g. ``cuda`` without a GPU)."""
