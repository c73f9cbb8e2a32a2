"""Atomic writes: old or new file, never half; the usual file mode."""

import os
import stat

import pytest

from piaug_nav.core.fileio import atomic_path, write_text_atomic


def test_write_replaces_atomically_and_uses_the_umask_mode(tmp_path):
    path = tmp_path / 'out.txt'
    write_text_atomic(path, 'old')
    write_text_atomic(path, 'new')
    assert path.read_text() == 'new'
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in tmp_path.iterdir()] == ['out.txt']


def test_a_failing_writer_leaves_the_old_file(tmp_path):
    path = tmp_path / 'out.txt'
    write_text_atomic(path, 'old')
    with pytest.raises(RuntimeError):
        with atomic_path(path) as tmp:
            tmp.write_text('half')
            raise RuntimeError('killed')
    assert path.read_text() == 'old'
    assert [p.name for p in tmp_path.iterdir()] == ['out.txt']
