"""Errors of the command line: bad input (exit code 2, one line naming the option) and a command that
failed for another reason (exit code 1, one line)."""


class UsageError(ValueError):
    """A bad command-line value: ``param`` is the option's name as typed (``--psi-samples``)."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param = param


class RunFailure(RuntimeError):
    """A run that failed for a reason other than bad input (a task failed on the cluster): exit 1."""
