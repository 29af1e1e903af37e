"""The ``exosim`` command line.

Each command lives in the module that owns its feature and exposes ``register(subparsers)``;
this file only collects them and turns user errors into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

import exosim  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from exosim.errors import ExosimError

# Modules that contribute commands, in the order they appear in --help.
COMMAND_MODULES = [
    "exosim.commands.scenario",
    "exosim.commands.demo",
    "exosim.commands.walk",
    "exosim.commands.gait_check",
    "exosim.commands.dataset",
    "exosim.commands.view",
    "exosim.commands.run",
    "exosim.commands.regress",
    "exosim.commands.sweep",
    "exosim.commands.report",
    "exosim.commands.bench",
    "forecaster.cli",
]


def _user_error_types() -> tuple[type[BaseException], ...]:
    types: list[type[BaseException]] = [ExosimError]
    try:
        from forecaster.errors import ForecasterError

        types.append(ForecasterError)
    except ImportError:  # the forecaster package is optional for the world alone
        pass
    return tuple(types)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="exosim", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"exosim {exosim.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a feature not built yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except _user_error_types() as exc:
        msg = str(exc).strip() or type(exc).__name__
        for line in msg.splitlines():
            print(f"exosim {args.command}: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"exosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
