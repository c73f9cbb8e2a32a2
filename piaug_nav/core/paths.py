"""Where the package's data (params/, models/, config/) lives, from source or installed."""

import os
import pathlib

from piaug_nav.core.errors import UserError

PACKAGE = 'piaug_nav'
_SOURCE_ROOT = pathlib.Path(__file__).resolve().parents[2]  # piaug_nav/core/paths.py


def share_dir() -> pathlib.Path:
    """Return the directory that holds params/, models/ and config/.

    From a source checkout (editable install, ``colcon build --symlink-install``) that is the
    repository root; from an installed package it is ``<prefix>/share/piaug_nav``.
    """
    if (_SOURCE_ROOT / 'package.xml').is_file() and (_SOURCE_ROOT / 'params').is_dir():
        return _SOURCE_ROOT
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = pathlib.Path(prefix) / 'share' / PACKAGE
        if (candidate / 'package.xml').is_file():
            return candidate
    return _SOURCE_ROOT


def params_file(name: str) -> pathlib.Path:
    """Return the path of ``params/<name>``."""
    return share_dir() / 'params' / name


def models_dir() -> pathlib.Path:
    """Return the directory of the shipped models."""
    return share_dir() / 'models'


def fastdds_profile() -> pathlib.Path:
    """Return the loopback-only Fast DDS profile shipped with the package."""
    return share_dir() / 'config' / 'fastdds_loopback.xml'


def resolve(path: str) -> pathlib.Path:
    """Return ``path`` as is when absolute or existing, else relative to the share dir."""
    p = pathlib.Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p
    return share_dir() / p


def find(path: str, what: str) -> pathlib.Path:
    """Return :func:`resolve`'s path; raise UserError naming ``path`` as given if it is nowhere.

    The message names the path the user typed and where it was looked for, not the share
    dir's path that :func:`resolve` falls back to.
    """
    p = resolve(path)
    if not p.exists():
        where = '' if pathlib.Path(path).expanduser().is_absolute() else (
            ' (looked in the working directory and the package share dir)')
        raise UserError(f'{what} {path} does not exist{where}')
    return p


def absolute(path: str) -> str:
    """Return :func:`resolve`'s path made absolute, as a string.

    For a node: its working directory is the share dir, not the user's, and a path relative
    to the user's must not change meaning there.
    """
    return str(resolve(path).resolve())


def not_a_file(path) -> str:
    """Return why ``path`` is not a file, for a message: a directory, or it does not exist."""
    path = pathlib.Path(path)
    if path.is_dir():
        return 'is a directory, not a file'
    return 'is not a regular file' if path.exists() else 'does not exist'
