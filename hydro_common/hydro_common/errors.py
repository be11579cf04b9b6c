"""The error a refused file or value raises: one line naming the key, exit code 2 in the CLI."""


class ParameterError(ValueError):
    """A parameter file or value that cannot be used; the message names the key."""
