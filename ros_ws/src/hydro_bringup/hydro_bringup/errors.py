"""Errors the hydro command line reports as one line with exit code 2."""


class UserError(Exception):
    """A problem with the user's input: printed as one line, exit code 2."""
