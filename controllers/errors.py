"""Typed errors of the controllers package; each message quotes the bad value.

Both subclass :class:`exosim.errors.ExosimError` (the CLI prints them as one line, exit 2)
and :class:`ValueError` (so plain ``except ValueError`` code keeps working).
"""

from __future__ import annotations

from exosim.errors import ExosimError


class ControllerError(ExosimError, ValueError):
    """Base of every error raised by ``controllers``."""


class ControllerConfigError(ControllerError):
    """A configuration that cannot work: negative gains, bad knots, inconsistent limits."""


class ControllerInputError(ControllerError):
    """A bad run-time input: non-finite value, wrong shape, non-positive ``dt``."""
