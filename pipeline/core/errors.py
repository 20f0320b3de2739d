"""One exception root for bad input; the CLI prints its message on one line and exits non-zero."""

from __future__ import annotations


class PipelineError(Exception):
    """Bad input or configuration (not a bug). Message: "<file>: <field>: expected ..., got ..."."""

    def __init__(self, source: object, field: str, problem: str):
        self.source = str(source)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.source}: {field}: {problem}" if field else f"{self.source}: {problem}")


class ConfigError(PipelineError):
    """A configuration value is missing or invalid."""


class TrialFormatError(PipelineError):
    """An MCAP trial or a recorded log does not follow the trial contract."""


class ModelFileError(PipelineError):
    """A model file is malformed or its parameters are invalid."""
