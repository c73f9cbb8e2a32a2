"""A dataset written by ``piaug extract``, opened memory-mapped, cut into sequences.

A sequence (paper III-C) starting at grid step k of a bag is
``{X_k, U_k = [U_k .. U_k+T-1], Y_k = [X_k+1 .. X_k+T], O_k}``; it exists when the grid
steps k .. k + T are all valid. Splits are by time within every bag: a sequence is ``train``
if it ends before the bag's last ``val_fraction`` of steps begin, ``val`` if it starts after,
otherwise it is in neither (no overlap between the two). ``all`` is every sequence. Validation
on held-out worlds (issue 14) uses a second dataset's ``all`` instead of the time split.
``windows(..., minutes=M)`` keeps the sequences inside the first M / (number of bags) minutes
of every bag: M minutes of driving spread over all of the dataset's worlds (scaling study).

``Dataset.batch`` returns float32 tensors in physical units (docs/conventions.md), positions
relative to X_k's (the dynamics are translation invariant; it keeps float32 exact far from
the origin): state (B, 16), actions (B, T, 2), targets (B, T, 16), image (B, 3, 128, 128) in
[0, 1], maps (B, 7, 64, 64) = RGB [0, 1] + height min, max, mean, std.
"""

import json
import math
import pathlib
import sys
from typing import Dict, List, NamedTuple, Sequence, Tuple, Union

import numpy as np

from piaug_nav.core.data.groups import window_groups, window_stats
from piaug_nav.core.dynamics.contract import IMAGE_SHAPE, MAPS_SHAPE
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import same_file

FORMAT = 'piaug_nav dataset'
VERSION = 1
SPLITS = ('train', 'val', 'all')
TRAIN, VAL, NEITHER = 0, 1, -1
SEQUENCE_DTYPE = np.dtype([('start', 'i4'), ('split', 'i1'), ('speed', 'f4'),
                           ('pitch', 'f4'), ('yaw_rate', 'f4'), ('V', 'i1'), ('Theta', 'i1'),
                           ('Psi', 'i1')])
ARRAYS = ('states', 'actions', 'valid', 'image', 'maps_rgb', 'maps_height')


def window_starts(valid: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
    """Return the steps k (multiples of ``stride``) with valid[k : k + horizon + 1] all true."""
    n = len(valid) - horizon
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    bad = np.concatenate([[0], np.cumsum(~np.asarray(valid, bool))])
    k = np.arange(0, n, stride)
    return k[bad[k + horizon + 1] - bad[k] == 0]


def split_codes(starts: np.ndarray, horizon: int, frames: int,
                val_fraction: float) -> np.ndarray:
    """Return TRAIN, VAL or NEITHER for sequences of ``horizon`` starting at ``starts``."""
    cut = int(round((1.0 - val_fraction) * frames))
    codes = np.full(len(starts), NEITHER, dtype=np.int8)
    codes[starts + horizon < cut] = TRAIN
    codes[starts >= cut] = VAL
    return codes


def sequence_table(states: np.ndarray, valid: np.ndarray, horizon: int, stride: int,
                   val_fraction: float, dt: float) -> np.ndarray:
    """Return the SEQUENCE_DTYPE table (start, split, Table I stats and levels) of one bag."""
    starts = window_starts(valid, horizon, stride)
    table = np.zeros(len(starts), dtype=SEQUENCE_DTYPE)
    table['start'] = starts
    table['split'] = split_codes(starts, horizon, len(valid), val_fraction)
    if len(starts):
        stats = window_stats(states[starts[:, None] + np.arange(horizon + 1)], dt)
        for name, values in {**stats, **window_groups(stats)}.items():
            table[name] = values
    return table


class Windows(NamedTuple):
    """Sequences of one horizon: (W,) bag index and start step, their stats and groups."""

    bag: np.ndarray
    start: np.ndarray
    horizon: int
    stats: Dict[str, np.ndarray]  # speed, pitch, yaw_rate (W,)
    groups: Dict[str, np.ndarray]  # V, Theta, Psi levels (W,) int8

    def __len__(self) -> int:
        return len(self.start)

    def select(self, index: Union[np.ndarray, Sequence[int]]) -> 'Windows':
        """Return the windows at a boolean mask or an index array."""
        return Windows(self.bag[index], self.start[index], self.horizon,
                       {k: v[index] for k, v in self.stats.items()},
                       {k: v[index] for k, v in self.groups.items()})


class Batch(NamedTuple):
    """Float32 tensors of B sequences (see the module docstring)."""

    state: 'object'  # (B, 16)
    actions: 'object'  # (B, T, 2)
    targets: 'object'  # (B, T, 16)
    image: 'object'  # (B, 3, 128, 128)
    maps: 'object'  # (B, 7, 64, 64)


def relative(path: Union[str, pathlib.Path]) -> str:
    """Return ``path`` relative to the working directory when it lies below it, else as given.

    Cards and reports hold no absolute path of the build machine.
    """
    path = pathlib.Path(path)
    try:
        return path.resolve().relative_to(pathlib.Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def _number(value: object) -> bool:
    """Return whether a JSON value is a finite number (not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _check_index(index: Dict, index_path: pathlib.Path) -> Tuple[float, float]:
    """Return (dt, val_fraction) of a dataset index; raise UserError saying what is wrong.

    ``index`` is a dict with the dataset format and some bags (checked by the caller).
    """
    def damaged(what: str) -> UserError:
        return UserError(f'{index_path} is damaged: {what}')
    params = index.get('params')
    extract = params.get('extract') if isinstance(params, dict) else None
    if not isinstance(extract, dict):
        raise damaged('it has no "params": {"extract": {...}} object')
    dt, val_fraction = extract.get('dt'), extract.get('val_fraction')
    if not _number(dt) or dt <= 0:
        raise damaged(f'params.extract.dt must be a positive number of seconds, got {dt!r}')
    if not _number(val_fraction) or not 0 <= val_fraction < 1:
        raise damaged(f'params.extract.val_fraction must be a number in [0, 1), got '
                      f'{val_fraction!r}')
    bags = index['bags']
    if not isinstance(bags, list):
        raise damaged(f'"bags" must be a list, got {type(bags).__name__}')
    ids = set()
    for i, bag in enumerate(bags):
        if not isinstance(bag, dict):
            raise damaged(f'bag {i} must be an object, got {type(bag).__name__}')
        bid = bag.get('id')
        if not isinstance(bid, str) or not bid or bid in ('.', '..') or '/' in bid \
                or '\\' in bid or bid in ids:
            raise damaged(f'bag {i} needs a unique "id" that is a folder name, got {bid!r}')
        ids.add(bid)
        frames, duration = bag.get('frames'), bag.get('duration_s')
        if not _number(frames) or frames < 0 or frames != int(frames):
            raise damaged(f'bag {bid}: "frames" must be a count, got {frames!r}')
        if not _number(duration) or duration < 0:
            raise damaged(f'bag {bid}: "duration_s" must be a number >= 0, got {duration!r}')
    return float(dt), float(val_fraction)


NPY_MAGIC = b'\x93NUMPY'


def _load_array(folder: pathlib.Path, name: str) -> np.ndarray:
    """Memory-map ``folder / name.npy``; raise UserError if it is missing or no array file."""
    path = folder / f'{name}.npy'
    try:
        return np.load(path, mmap_mode='r', allow_pickle=False)
    except FileNotFoundError:
        raise UserError(f'dataset bag {folder} is incomplete: {name}.npy is missing') from None
    except IsADirectoryError:
        raise UserError(f'dataset bag {folder} is damaged: {name}.npy is a directory') from None
    except OSError as exc:
        raise UserError(f'dataset bag {folder}: cannot read {name}.npy: '
                        f'{exc.strerror or exc}') from None
    except (ValueError, EOFError, TypeError, SyntaxError):  # numpy's header parsing errors
        try:
            with open(path, 'rb') as f:
                npy = f.read(len(NPY_MAGIC)) == NPY_MAGIC
        except OSError:
            npy = False
        what = 'is truncated or damaged' if npy else 'is not a .npy array file'
        raise UserError(f'dataset bag {folder} is damaged: {name}.npy {what}') from None


def check_dt(data: 'Dataset', dt: float, what: str) -> None:
    """Raise UserError unless ``data``'s grid step (its dataset.json) is ``what``'s ``dt``.

    A model stepping 0.1 s, fitted, trained or scored on sequences 0.2 s apart, would be
    wrong without a word (outside audit, 2026-12-24).
    """
    if abs(data.dt - dt) > 1e-9 * max(1.0, abs(dt)):
        raise UserError(f'{relative(data.path)} is on a {data.dt:g} s grid (its dataset.json) '
                        f'but {what} steps {dt:g} s: extract with dt {dt:g}')


def check_held_out(val_data: str, data: str, optional: bool = True) -> None:
    """Raise UserError when ``--val-data`` names the training dataset ``--data`` itself.

    It would validate on the training sequences and call them held-out worlds; however
    spelt (./x, x/, absolute). ``optional``: the command falls back to the last
    val_fraction of every bag without ``--val-data`` (train, fit-kbm; study needs one).
    One check and one message for train, fit-kbm and study.
    """
    if val_data and same_file(val_data, data):
        raise UserError(f'--val-data {val_data} is the training dataset --data: give '
                        'held-out worlds'
                        + (', or leave it out (the last 15 % of every bag then)'
                           if optional else ''))


class Dataset:
    """An extracted dataset; bag arrays are memory-mapped (read-only)."""

    def __init__(self, path: Union[str, pathlib.Path], warn: bool = True) -> None:
        """Open the dataset at ``path``; raise UserError if it is not one or is damaged.

        :param warn: print the line on steps dropped for a non-finite state or action
            (False where the same dataset is opened again later, as a check before work)
        """
        self.path = pathlib.Path(path)
        index_path = self.path / 'dataset.json'
        if not index_path.is_file():
            raise UserError(f'{self.path} is not a dataset (no dataset.json): run piaug '
                            'extract first')
        try:
            self.index = json.loads(index_path.read_text())
        except (OSError, ValueError, RecursionError):
            raise UserError(f'{index_path} is not readable JSON') from None
        if not isinstance(self.index, dict):
            kind = {list: 'a list', str: 'a string'}.get(type(self.index), 'a single value')
            raise UserError(f'{index_path} is not a piaug dataset index: it holds {kind}, '
                            'not a JSON object')
        if self.index.get('format') != FORMAT or not self.index.get('bags'):
            raise UserError(f'{self.path} is not a piaug dataset or holds no bag')
        self.dt, self.val_fraction = _check_index(self.index, index_path)
        self.label = str(self.index.get('label') or '')
        self.ids = [bag['id'] for bag in self.index['bags']]
        self.non_finite = 0  # valid steps dropped for a non-finite state or action
        self.arrays: List[Dict[str, np.ndarray]] = [self._open(i) for i in self.ids]
        if self.non_finite and warn:
            print(f'{relative(self.path)}: {self.non_finite} step(s) marked valid have a '
                  'non-finite state or action; they and the sequences through them are not '
                  'used', file=sys.stderr)

    def _open(self, bag: str) -> Dict[str, np.ndarray]:
        """Open one bag's arrays; a bag whose arrays disagree in length or width is refused.

        A step whose state or action is not finite is not valid (the extractor never marks
        one valid; a dataset edited or damaged since would otherwise feed NaN to training).
        """
        folder = self.path / 'bags' / bag
        arrays = {name: _load_array(folder, name) for name in ARRAYS}
        bad = [f'{name}.npy ({a.dtype})' for name, a in arrays.items()
               if a.dtype.kind not in 'biuf']
        if bad:
            raise UserError(f'dataset bag {folder} is damaged: {", ".join(bad)} hold no numbers')
        lengths = {name: a.shape[0] if a.ndim else 0 for name, a in arrays.items()}
        if len(set(lengths.values())) != 1:
            raise UserError(f'dataset bag {folder} is damaged: its arrays have different '
                            f'lengths ({", ".join(f"{k} {v}" for k, v in lengths.items())})')
        maps = MAPS_SHAPE[1:]
        shapes = {'states': (16,), 'actions': (2,), 'valid': (), 'image': IMAGE_SHAPE,
                  'maps_rgb': (3, *maps), 'maps_height': (MAPS_SHAPE[0] - 3, *maps)}
        wrong = [f'{name} {arrays[name].shape[1:]} (expected {shape})'
                 for name, shape in shapes.items() if arrays[name].shape[1:] != shape]
        if wrong:
            raise UserError(f'dataset bag {folder} is damaged: ' + ', '.join(wrong))
        finite = (np.isfinite(arrays['states']).all(axis=1)
                  & np.isfinite(arrays['actions']).all(axis=1))
        valid = np.asarray(arrays['valid'], dtype=bool)
        arrays['valid'] = valid & finite
        self.non_finite += int((valid & ~finite).sum())
        return arrays

    def windows(self, horizon: int, split: str = 'all', stride: int = 1,
                minutes: float = 0.0) -> Windows:
        """Return every sequence of ``horizon`` steps in ``split``, starts every ``stride``.

        :param minutes: > 0: only sequences that end within the first ``minutes / len(bags)``
            minutes of their bag (0 = the whole bags)
        """
        if split not in SPLITS:
            raise UserError(f'split must be one of {", ".join(SPLITS)}, got {split!r}')
        if not math.isfinite(minutes) or minutes < 0:
            raise UserError(f'minutes must be a finite number >= 0, got {minutes}')
        # steps of every bag to keep: at least one for a positive ``minutes`` (0 = no limit)
        steps = min(minutes * 60.0 / len(self.arrays) / self.dt, 2.0 ** 62)
        limit = max(1, int(round(steps))) if minutes > 0 else 0
        bags, starts, stats = [], [], []
        for b, arrays in enumerate(self.arrays):
            valid = np.asarray(arrays['valid'])
            k = window_starts(valid, horizon, stride)
            if split != 'all':
                k = k[split_codes(k, horizon, len(valid), self.val_fraction)
                      == (TRAIN if split == 'train' else VAL)]
            if limit:
                k = k[k + horizon < limit]
            states = np.asarray(arrays['states'])
            stats.append(window_stats(states[k[:, None] + np.arange(horizon + 1)], self.dt))
            bags.append(np.full(len(k), b, dtype=np.int64))
            starts.append(k)
        if limit and not sum(len(k) for k in starts):
            raise UserError(f'{self.path}: the first {minutes:g} min of driving ({limit} '
                            f'step(s) of every bag) hold no {split} sequence of {horizon} '
                            'steps; give more minutes')
        merged = {name: np.concatenate([s[name] for s in stats]) for name in stats[0]}
        return Windows(np.concatenate(bags), np.concatenate(starts), horizon, merged,
                       window_groups(merged))

    def states(self, windows: Windows) -> np.ndarray:
        """Return the (W, T + 1, 16) float64 states [X_k, Y_k] of windows (world positions)."""
        out = np.zeros((len(windows), windows.horizon + 1, 16))
        steps = np.arange(windows.horizon + 1)
        for b in np.unique(windows.bag):
            sel = np.flatnonzero(windows.bag == b)
            out[sel] = self.arrays[b]['states'][windows.start[sel, None] + steps]
        return out

    def batch(self, windows: Windows, index: Sequence[int]):
        """Return the :class:`Batch` of ``windows[index]`` (in that order)."""
        import torch
        w = windows.select(np.asarray(index, dtype=np.int64))
        t, n = w.horizon, len(w)
        states = self.states(w)
        states[..., :3] -= states[:, :1, :3]
        actions = np.zeros((n, t, 2), np.float32)
        image = np.zeros((n, 3, 128, 128), np.uint8)
        maps_rgb = np.zeros((n, 3, 64, 64), np.uint8)
        heights = np.zeros((n, 4, 64, 64), np.float16)
        for b in np.unique(w.bag):
            sel = np.flatnonzero(w.bag == b)
            a, k = self.arrays[b], w.start[sel]
            actions[sel] = a['actions'][k[:, None] + np.arange(t)]
            image[sel], maps_rgb[sel], heights[sel] = a['image'][k], a['maps_rgb'][k], \
                a['maps_height'][k]
            bad = ~np.isfinite(heights[sel]).all(axis=(1, 2, 3))
            if bad.any():  # edited or damaged since extraction (it writes finite heights)
                raise UserError(f'dataset bag {relative(self.path / "bags" / self.ids[b])} is '
                                f'damaged: maps_height.npy holds non-finite heights at step '
                                f'{int(k[np.argmax(bad)])} ({int(bad.sum())} of the '
                                f'{len(sel)} sequence(s) read): extract it again')
        as_t = torch.from_numpy
        rgb = as_t(maps_rgb).float().div_(255.0)
        return Batch(as_t(states[:, 0]).float(), as_t(actions), as_t(states[:, 1:]).float(),
                     as_t(image).float().div_(255.0),
                     torch.cat([rgb, as_t(heights.astype(np.float32))], dim=1))

    def minutes(self) -> float:
        """Return the minutes of driving the dataset holds (every bag's duration)."""
        return sum(b['duration_s'] for b in self.index['bags']) / 60.0

    def describe(self) -> Dict:
        """Return JSON-ready facts: path, label, bags, frames, dt, val_fraction."""
        bags = self.index['bags']
        return {'path': relative(self.path), 'label': self.label, 'bags': [b['id'] for b in bags],
                'frames': sum(b['frames'] for b in bags),
                'hours': round(sum(b['duration_s'] for b in bags) / 3600.0, 4),
                'dt': self.dt, 'val_fraction': self.val_fraction}
