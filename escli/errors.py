"""The one exception family the CLI catches and prints as a single line.

Every error a user can cause (a bad spec, a missing file, a run directory that is not a run)
is an `EsError` with an exit status; anything else is a bug and keeps its traceback.
"""


class EsError(Exception):
    """Base class: a message for the user and the process exit status."""

    exit_code = 1


class SpecError(EsError):
    """The job spec or a `--set` override is invalid (exit status 2)."""

    exit_code = 2


class UsageError(EsError):
    """A command-line argument or path is unusable (exit status 2)."""

    exit_code = 2


class CheckpointError(EsError):
    """A checkpoint is missing, corrupt or does not match its spec (exit status 1)."""


class DiskError(EsError):
    """A run's or a report's file could not be written (exit status 1); the old one is whole."""


class WorkerError(EsError):
    """Rollout workers failed in a way the run cannot recover from (exit status 1)."""


class VideoError(EsError):
    """Rendering or writing a video failed part-way (exit status 1)."""


class Interrupted(EsError):
    """Training stopped by SIGINT (130) or SIGTERM (143) after writing a checkpoint."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class NumericsMismatch(EsError):
    """The job's numerics mode is not this process's: a native job in a process that pinned
    the portable kernels at `import escli` (exit status 2 from the API; the `es` command runs
    itself again in a native interpreter instead, `cli._handled`)."""

    exit_code = 2
