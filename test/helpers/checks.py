"""Assertions shared by the tests of the user-facing error contract (README)."""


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
