"""The toolkit's error families: each carries a readable message naming the file, field and fix.

The CLI prints these without a traceback and exits with `exit_code`.
"""


class CcgpError(Exception):
    """Base of every error the toolkit raises on purpose.

    Attributes:
        field: the config field at fault, when there is one (the CLI then names the flag that
            set it, if a flag did); reason: what is wrong with it, without the file and field.
    """

    exit_code = 1

    def __init__(self, message: str, field: str | None = None, reason: str | None = None):
        super().__init__(message)
        self.field, self.reason = field, reason or message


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
    """The planner found no solution within its budget."""

    exit_code = 3


class VerificationError(PlanningError):
    """No path passed verification by execution within its rounds (`verify.required`)."""

    exit_code = 4
