"""Checks shared by several tests: the user-facing error contract (README), JSON strings."""

from typing import Callable, List


def assert_one_error_line(code: int, output: str, match: str) -> str:
    """Assert exit code 2 and exactly one non-empty line of output that contains ``match``.

    The README's promise for a user mistake (CLI) or a missing or invalid file named by a node
    parameter: one line, no traceback, exit code 2. Return that line.
    """
    lines = [line for line in output.splitlines() if line.strip()]
    assert code == 2, f'exit code {code}, not 2:\n{output}'
    assert len(lines) == 1, f'{len(lines)} lines, not one:\n{output}'
    assert match in lines[0], f'{match!r} not in the line:\n{output}'
    return lines[0]


def strings_where(value, keep: Callable[[str], bool]) -> List[str]:
    """Return the strings of JSON-like ``value`` (nested dicts and lists) for which ``keep``."""
    if isinstance(value, str):
        return [value] if keep(value) else []
    if isinstance(value, dict):
        return [s for v in value.values() for s in strings_where(v, keep)]
    if isinstance(value, list):
        return [s for v in value for s in strings_where(v, keep)]
    return []
