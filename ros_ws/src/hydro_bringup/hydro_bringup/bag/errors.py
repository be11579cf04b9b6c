"""The error of a bag that cannot be written or read."""


class BagError(Exception):
    """A bag that cannot be written or read; the message says which and why."""
