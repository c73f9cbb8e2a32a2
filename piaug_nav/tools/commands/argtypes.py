"""argparse ``type=`` functions that refuse what no command can use (NaN, inf, negatives).

A value they refuse is argparse's one-line usage error with exit code 2 ("argument --rate:
must be a finite number > 0, got 'inf'"), before any work starts: ``float('nan')`` and
``int('-1')`` parse, and without these a NaN duration or a negative seed failed minutes later
with a traceback, or not at all.
"""

import argparse
import math
import pathlib
from typing import Callable, Optional

from piaug_nav.core.control.config import MAX_SAMPLES

SEED_LIMIT = 2 ** 63  # numpy and torch seeds: 0 <= seed < 2^63
COUNT_LIMIT = 2 ** 31  # sizes, epochs, steps: beyond it nothing finishes (or allocates)


def _number(text: str, kind: type):
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{"an integer" if kind is int else "a number"} '
                                         f'is needed, got {text!r}') from None


def real(low: Optional[float] = None, high: Optional[float] = None,
         low_open: bool = False) -> Callable[[str], float]:
    """Return a type: a finite float within [low, high] (or (low, high] with ``low_open``)."""
    def parse(text: str) -> float:
        value = _number(text, float)
        ok = math.isfinite(value) and (low is None or value > low or (
            value == low and not low_open)) and (high is None or value <= high)
        if not ok:
            bound = ('' if low is None else f' {">" if low_open else ">="} {low:g}') + (
                '' if high is None else f'{" and" if low is not None else ""} <= {high:g}')
            raise argparse.ArgumentTypeError(f'must be a finite number{bound}, got {text!r}')
        return value
    parse.__name__ = 'number'  # argparse's "invalid number value" if ever shown
    return parse


def integer(low: int = 0, high: int = COUNT_LIMIT) -> Callable[[str], int]:
    """Return a type: an int within [low, high]."""
    def parse(text: str) -> int:
        value = _number(text, int)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'must be an integer from {low} to {high}, '
                                             f'got {text!r}')
        return value
    parse.__name__ = 'integer'
    return parse


finite = real()
positive = real(0.0, low_open=True)
nonnegative = real(0.0)
count = integer(1)
natural = integer(0)
seed = integer(0, SEED_LIMIT - 1)
samples = integer(0, MAX_SAMPLES)  # MPPI samples, 0 = the params file's


def name(text: str) -> str:
    """Return a non-empty path or name as given (an empty one would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('must not be empty')
    return text


def path(text: str) -> pathlib.Path:
    """Return the text as a ``pathlib.Path``, refusing the empty text (the current folder)."""
    return pathlib.Path(name(text))
