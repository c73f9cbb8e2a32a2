"""Atomic file writing: a killed job leaves the old file or the new one, never half of one.

And the checks made before long work, so that its result is not lost at the end: can a file
be written into a folder (``probe_write``, ``make_output_dir``), is another run writing the
same file (``exclusive``), and a file's digest.
"""

import contextlib
import fcntl
import hashlib
import os
import pathlib
import tempfile
from typing import Iterator, Optional, Union

from piaug_nav.core.errors import UserError

PathLike = Union[str, os.PathLike]


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    os.close(fd)
    tmp = pathlib.Path(tmp)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
    try:
        yield tmp
        with open(tmp, 'rb') as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def probe_write(folder: PathLike) -> None:
    """Raise OSError unless a file can be created in ``folder`` (one is written and removed).

    The mode bits do not say it: root passes them, but cannot write into /proc.
    """
    with tempfile.TemporaryFile(dir=folder):
        pass


def same_file(a: PathLike, b: PathLike) -> bool:
    """Tell whether two paths name one file or folder, however spelt (./x, x/, absolute)."""
    return pathlib.Path(a).expanduser().resolve() == pathlib.Path(b).expanduser().resolve()


def make_output_dir(path: PathLike, flag: str = '--out') -> None:
    """Create the output directory ``path`` and check that a file can be written in it.

    Raise UserError when it cannot be (a file there, /proc, no permission): called before
    any work, so that no result is lost at the end.
    """
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f'{flag} {path} exists and is not a directory')
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f'cannot create {flag} {path}: {exc.strerror or exc}') from None
    try:
        probe_write(path)
    except OSError as exc:
        raise UserError(f'cannot write into {flag} {path}: {exc.strerror or exc}') from None


def file_digest(path: PathLike) -> str:
    """Return the SHA-256 (hex) of a file's bytes; OSError if it cannot be read."""
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


@contextlib.contextmanager
def exclusive(path: PathLike, what: str, best_effort: bool = False) -> Iterator[None]:
    """Hold ``<path>.lock`` for the block; UserError at once if another process holds it.

    Two runs writing one file would interleave their writes (each atomic, together neither
    run's result). An advisory ``flock``: the kernel releases it when the holder dies, so a
    killed run leaves no lock behind; the file holds the holder's pid for the message and is
    removed on release (the inode check below makes that safe against a run that opened
    the file just before).
    :param what: how the message names ``path`` (``--out models/piaug.pt``)
    :param best_effort: create the folders above ``path`` that are missing for the lock and
        remove those still empty afterwards (a command that failed leaves no folder); a lock
        file that cannot be created (a folder not writable, /proc) holds nothing: the block
        runs, and the command's own checks say what is wrong
    """
    path = pathlib.Path(path).expanduser().resolve()  # x, ./x and x/ are one file
    lock = path.with_name(f'{path.name}.lock')
    created = []  # deepest first
    if best_effort:
        missing = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            created = missing
    try:
        fd = _lock(lock, what, best_effort)
        try:
            yield
        finally:
            if fd is not None:
                lock.unlink(missing_ok=True)
                os.close(fd)
    finally:
        for folder in created:
            try:
                folder.rmdir()
            except OSError:  # not empty (the command wrote there), or gone
                break


def _lock(lock: pathlib.Path, what: str, best_effort: bool) -> Optional[int]:
    """Return the descriptor of ``lock``, locked and holding this pid (None: none made)."""
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            if not best_effort:
                raise
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors='replace').strip() or 'unknown'
            os.close(fd)
            raise UserError(f'another run (pid {holder}) is writing {what}: wait for it or '
                            f'give this run its own (lock file {lock})') from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False  # its holder removed it between our open and our lock
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, str(os.getpid()).encode())
            return fd
        os.close(fd)
