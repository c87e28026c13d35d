"""Errors of a command that are not bad input (exit code 1, one line)."""


class RunFailure(RuntimeError):
    """A run that failed for a reason other than bad input (a task failed on the cluster): exit 1."""
