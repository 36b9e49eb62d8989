"""The toolkit's error families: each carries a readable message naming the file, field and fix.

The CLI prints these without a traceback and exits with `exit_code`.
"""


class CcgpError(Exception):
    """Base of every error the toolkit raises on purpose."""

    exit_code = 1


class ConfigError(CcgpError):
    """A YAML file or an override is invalid."""

    exit_code = 2


class DataError(CcgpError):
    """A dataset is missing, malformed, or does not match its config."""


class CheckpointError(CcgpError):
    """A checkpoint is missing, corrupt, foreign, or of another format version."""


class PlanningError(CcgpError):
    """The planning problem is ill-posed (start or goal invalid, unknown planner)."""


class NoSolutionError(PlanningError):
    """The planner found no exact solution within its time budget."""

    exit_code = 3
