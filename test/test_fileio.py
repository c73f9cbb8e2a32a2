"""Atomic writes: old or new file, never half; the usual file mode; one writer per file."""

import os
import stat
import subprocess
import sys

import pytest

from piaug_nav.core import fileio
from piaug_nav.core.errors import UserError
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


def test_exclusive_refuses_a_second_holder_and_removes_its_lock(tmp_path):
    out = tmp_path / 'm.pt'
    with fileio.exclusive(out, '--out m.pt'):
        lock = tmp_path / 'm.pt.lock'
        assert lock.read_text() == str(os.getpid())
        with pytest.raises(UserError, match=rf'another run \(pid {os.getpid()}\) is writing '
                           r'--out m.pt: wait for it or give this run its own'):
            with fileio.exclusive(out, '--out m.pt'):  # a second open file: flock refuses
                pass
        assert lock.exists()  # the refused one did not remove the holder's lock
    assert not lock.exists()
    with fileio.exclusive(out, '--out m.pt'):  # free again
        pass


def test_a_killed_holder_leaves_no_lock_behind(tmp_path):
    out = tmp_path / 'm.pt'
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time; from piaug_nav.core import fileio\n'
         'with fileio.exclusive(sys.argv[1], "x"):\n print("held", flush=True); time.sleep(60)',
         str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(UserError, match=rf'pid {holder.pid}'):
            with fileio.exclusive(out, 'x'):
                pass
    finally:
        holder.kill()
        holder.wait()
    assert (tmp_path / 'm.pt.lock').exists()  # SIGKILL: no clean-up ran, the file stays
    with fileio.exclusive(out, 'x'):  # but the kernel released its lock
        pass


def test_one_lock_however_the_path_is_spelt_and_best_effort_where_none_can_be_made(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with fileio.exclusive('reports/a/run/', '--out reports/a/run/', best_effort=True):
        assert (tmp_path / 'reports' / 'a' / 'run.lock').is_file()  # beside the folder
        assert not (tmp_path / 'reports' / 'a' / 'run').exists()  # the command makes that
        with pytest.raises(UserError, match='is writing --out ./reports/a/run'):
            with fileio.exclusive('./reports/a/run', '--out ./reports/a/run'):
                pass
    assert not (tmp_path / 'reports').exists()  # made for the lock, left empty: removed
    with fileio.exclusive('reports/a/run', '--out', best_effort=True):
        (tmp_path / 'reports' / 'a' / 'run').mkdir()  # the command wrote its folder
    assert (tmp_path / 'reports' / 'a' / 'run').is_dir()
    assert not (tmp_path / 'reports' / 'a' / 'run.lock').exists()
    with fileio.exclusive('/proc/x/y', '--out /proc/x/y', best_effort=True):
        pass  # no lock file can be made there: the command's own check will say so
    with pytest.raises(OSError):
        with fileio.exclusive('/proc/x/y', '--out /proc/x/y'):
            pass
