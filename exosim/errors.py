"""User-facing errors. The CLI prints them as one line on stderr and exits with code 2."""


class ExosimError(Exception):
    """Base of every error caused by bad input (files, arguments, configurations)."""


class ScenarioError(ExosimError):
    """A scenario file or object is invalid. ``problems`` holds one line per problem."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        super().__init__("\n".join(f"{source}: {p}" for p in self.problems))


class SubjectError(ExosimError):
    """An unknown subject id or an impossible body."""


class TerrainError(ExosimError):
    """A terrain segment or route that cannot be built."""


class ConfigError(ExosimError):
    """Inconsistent run settings, e.g. a control period that is no multiple of the physics step."""
