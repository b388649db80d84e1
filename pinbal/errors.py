"""Errors a user can fix: the CLI prints them as one line and exits with status 2."""


class InputError(ValueError):
    """Bad input (a body, a push, a result file): the message says what is wrong and how to fix it."""
