"""Errors a user can fix (the CLI prints them as one line and exits with status 2), and SIGTERM."""


class InputError(ValueError):
    """Bad input (a body, a push, a result file): the message says what is wrong and how to fix it."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread by ``pinbal.cli``'s handler so that clean-ups run as on
    Ctrl-C; like KeyboardInterrupt it is no Exception, so no ``except Exception`` swallows it."""
