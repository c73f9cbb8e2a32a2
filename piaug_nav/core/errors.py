"""Errors that are the user's to fix: reported as one line, never as a traceback."""


class UserError(Exception):
    """Bad input from the user (argument, file, configuration); the message says which."""


class ConfigError(UserError):
    """A parameter file or parameter value that does not fit its config dataclass."""
