"""Errors that are the user's to fix: reported as one line, never as a traceback.

And :class:`Interrupted`, a command or node script ended by a signal (the ``piaug`` command
line and the nodes' console scripts turn it into one line and exit 128 + the signal).
"""

import signal


def one_line(exc: BaseException) -> str:
    """Return an exception's message as one line (its type name if it has none).

    The first line, except for a TorchScript interpreter error, whose first line only says
    that one happened and whose last names it (``builtins.RuntimeError: ...``).
    """
    text = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    if not text:
        return type(exc).__name__
    if len(text) > 1 and 'TorchScript interpreter' in text[0]:
        return f'TorchScript: {text[-1]}'
    return text[0]


class UserError(Exception):
    """Bad input from the user (argument, file, configuration); the message says which."""


class ConfigError(UserError):
    """A parameter file or parameter value that does not fit its config dataclass."""


class Interrupted(KeyboardInterrupt):
    """A command ended by a signal (Ctrl-C's cleanup path); ``signum`` is the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def raise_interrupted(signum, _frame) -> None:
    """Signal handler: raise :class:`Interrupted`, so that finally blocks run."""
    raise Interrupted(signum)
