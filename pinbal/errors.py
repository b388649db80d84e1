"""pinbal's errors: every error pinbal raises on purpose derives from PinbalError, and the CLI
prints each as one ``pinbal: error: ...`` line (the solvers' own, ``pinbal.solvers.errors``, too).
``Terminated`` is SIGTERM, no error."""


class PinbalError(Exception):
    """An error of pinbal's, with a message that says what went wrong."""


class InputError(PinbalError, ValueError):
    """Bad input (a body, a push, a result file): the message says what is wrong and how to fix it."""


class FileSystemError(PinbalError):
    """The operating system refused a file pinbal writes (a full disk, an unwritable folder, a
    read-only cache): the message names the path and the cause."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread by ``pinbal.cli``'s handler so that clean-ups run as on
    Ctrl-C; like KeyboardInterrupt it is no Exception, so no ``except Exception`` swallows it."""
