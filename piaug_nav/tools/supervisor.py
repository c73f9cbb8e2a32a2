"""A small process supervisor: node executables as child processes, without a launch system.

``Supervisor`` starts each child in its own session with its output in ``<log_dir>/<name>.log``,
gives every child the loopback-only DDS environment (``child_environment``), waits for
conditions while watching for deaths, and stops children cleanly (SIGINT, then SIGTERM, then
SIGKILL). It never imports rclpy: "the graph is up" is read from the JSON file that
``monitor_node`` keeps (``GraphFile``). Example::

    with Supervisor(run_dir / 'logs') as sup:
        sup.start('monitor_node', node_command('monitor_node', params={'graph_file': g}))
        sup.start('mppi_node', node_command('mppi_node', ['params/mppi.yaml']))
        sup.wait_until(lambda: GraphFile(g).has_nodes(['mppi_node']), timeout=60)
        sup.wait_exit('sim_node', timeout=600)   # raises ProcessDied if another child dies
"""

import ctypes
import fcntl
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, IO, Iterable, List, Mapping, Optional, Sequence

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError

DOMAIN_LOCK = '/tmp/piaug_nav_ros_domain_{}.lock'  # the tests claim theirs here too
_domain_locks: List[IO] = []


class ProcessDied(RuntimeError):
    """A supervised child exited while it was expected to run."""

    def __init__(self, name: str, returncode: int, tail: str) -> None:
        super().__init__(f'{name} exited with code {returncode}; last output:\n{tail}')
        self.name, self.returncode, self.tail = name, returncode, tail


def claim_domain_id() -> int:
    """Hold a machine-wide lock on a free ROS_DOMAIN_ID (1..100) for this process's life."""
    start = os.getpid() % 100
    for i in range(100):
        domain = 1 + (start + i) % 100
        f = open(DOMAIN_LOCK.format(domain), 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _domain_locks.append(f)
        return domain
    raise UserError('no free ROS_DOMAIN_ID in 1..100 on this machine')


def child_environment(domain_id: Optional[int] = None,
                      base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """Return the environment of a child: DDS on loopback unless the user set their own.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (LOCALHOST) and ``FASTRTPS_DEFAULT_PROFILES_FILE`` (the
    shipped loopback profile) are set when absent; ``ROS_DOMAIN_ID`` is ``domain_id`` when
    given, else the user's, else a free one claimed for this process; ``OMP_NUM_THREADS``
    is 1 when absent.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(paths.fastdds_profile()))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    elif not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(claim_domain_id())
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    # Several node processes share the cores: one intra-op thread each unless the user says
    # otherwise (measured on 2 busy cores: a PIAug K=512 solve 2.8 s with torch's default
    # threads, 0.09 s with one).
    env.setdefault('OMP_NUM_THREADS', '1')
    return env


def find_executable(name: str) -> str:
    """Return the path of a node executable: beside this Python first, then on PATH."""
    for search in (str(pathlib.Path(sys.executable).parent), None):
        found = shutil.which(name, path=search)
        if found:
            return found
    raise UserError(f'executable {name!r} is not installed (run make setup)')


def _param_text(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_param_text(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):  # rcl parses the value as YAML: quote, so '1' stays a string
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def node_command(exe: str, params_files: Sequence = (), params: Optional[Mapping] = None,
                 remap: Optional[Mapping[str, str]] = None, name: str = '') -> List[str]:
    """Return ``exe --ros-args --params-file F ... -p k:=v ... -r from:=to ...``.

    Later params files and ``params`` override earlier ones (ROS 2 semantics).
    """
    cmd = [find_executable(exe), '--ros-args']
    for f in params_files:
        cmd += ['--params-file', str(paths.resolve(str(f)).resolve())]
    for key, value in (params or {}).items():
        cmd += ['-p', f'{key}:={_param_text(value)}']
    for src, dst in (remap or {}).items():
        cmd += ['-r', f'{src}:={dst}']
    if name:
        cmd += ['-r', f'__node:={name}']
    return cmd


def _default_signals() -> None:
    """In the child: default SIGINT/SIGTERM (even under nohup &); SIGTERM when we die."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:  # Linux PR_SET_PDEATHSIG: a supervisor that is killed leaves no orphans
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))
    except (OSError, AttributeError):
        pass


def _terminate(signum, frame) -> None:
    raise SystemExit(128 + signum)


class Child:
    """One supervised process and its log file."""

    def __init__(self, name: str, cmd: Sequence[str], log_path: pathlib.Path,
                 env: Mapping[str, str], cwd: Optional[pathlib.Path]) -> None:
        self.name, self.cmd, self.log_path = name, list(cmd), log_path
        self.log = open(log_path, 'a')
        self.log.write(f'# {" ".join(self.cmd)}\n')
        self.log.flush()
        self.popen = subprocess.Popen(self.cmd, stdout=self.log, stderr=subprocess.STDOUT,
                                      env=dict(env), cwd=cwd, start_new_session=True,
                                      preexec_fn=_default_signals)
        self.started = time.monotonic()
        self.stopping = False
        self.stop_last = False  # Supervisor.stop_all stops it after the others
        self.last_cpu = float('nan')  # CPU seconds when it was stopped

    @property
    def returncode(self) -> Optional[int]:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, chars: int = 2000) -> str:
        self.log.flush()
        text = self.log_path.read_text(errors='replace')
        return text[-chars:]

    def cpu_seconds(self) -> float:
        """Return the CPU time (user + system, s) the process used so far (NaN once gone)."""
        try:
            fields = pathlib.Path(f'/proc/{self.popen.pid}/stat').read_text().rsplit(')', 1)[1]
        except OSError:
            return float('nan')
        utime, stime = (int(v) for v in fields.split()[11:13])
        return (utime + stime) / os.sysconf('SC_CLK_TCK')

    def signal(self, sig: int) -> None:
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float) -> Optional[int]:
        """SIGINT (Ctrl-C), then SIGTERM, then SIGKILL, ``timeout`` s apart; return the code."""
        self.stopping = True
        if self.alive():
            self.last_cpu = self.cpu_seconds()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.alive():
                break
            self.signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        self.log.close()
        return self.popen.returncode


class Supervisor:
    """Start, watch and stop node processes; see the module docstring."""

    def __init__(self, log_dir, domain_id: Optional[int] = None,
                 env: Optional[Mapping[str, str]] = None,
                 cwd: Optional[pathlib.Path] = None, stop_timeout: float = 10.0) -> None:
        self.log_dir = pathlib.Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = child_environment(domain_id, env)
        self.cwd = cwd or paths.share_dir()
        self.stop_timeout = stop_timeout
        self.children: Dict[str, Child] = {}

    def __enter__(self) -> 'Supervisor':
        """Make SIGTERM unwind (so the children are stopped) while the block runs.

        A handler of the program's own is left in place (the ``piaug`` command line's raises
        ``Interrupted``, which unwinds the block as well and says so in one line).
        """
        self._old_term = None
        if threading.current_thread() is threading.main_thread() \
                and not callable(signal.getsignal(signal.SIGTERM)):
            self._old_term = signal.signal(signal.SIGTERM, _terminate)
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop_all()
        finally:
            if self._old_term is not None:
                signal.signal(signal.SIGTERM, self._old_term)

    @property
    def domain_id(self) -> int:
        return int(self.env['ROS_DOMAIN_ID'])

    def start(self, name: str, cmd: Sequence[str],
              env: Optional[Mapping[str, str]] = None, stop_last: bool = False) -> Child:
        """Start ``cmd`` as child ``name`` (a name in use must have exited first).

        ``stop_last``: ``stop_all`` stops it after every other child (a recorder, which
        should hear the others' last messages).
        """
        old = self.children.get(name)
        if old is not None and old.alive():
            raise RuntimeError(f'{name} is already running')
        if old is not None:
            old.log.close()
        child = Child(name, cmd, self.log_dir / f'{name}.log', {**self.env, **(env or {})},
                      self.cwd)
        child.stop_last = stop_last
        self.children[name] = child
        return child

    def alive(self, name: str) -> bool:
        return name in self.children and self.children[name].alive()

    def deaths(self, names: Optional[Iterable[str]] = None) -> List[Child]:
        """Return the children (of ``names``, default all) that exited without being stopped."""
        watch = self.children if names is None else {n: self.children[n] for n in names}
        return [c for c in watch.values() if not c.alive() and not c.stopping]

    def check(self, names: Optional[Iterable[str]] = None) -> None:
        """Raise ProcessDied for the first watched child that exited on its own."""
        for child in self.deaths(names):
            raise ProcessDied(child.name, child.returncode, child.tail())

    def wait_until(self, predicate: Callable[[], bool], timeout: float,
                   watch: Optional[Iterable[str]] = None, poll: float = 0.2) -> bool:
        """Poll ``predicate`` until it holds (True) or ``timeout`` s pass (False).

        Raises ProcessDied as soon as a watched child (default: all) exits on its own.
        """
        watch = list(self.children) if watch is None else list(watch)
        end = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            self.check(watch)
            if time.monotonic() > end:
                return False
            time.sleep(poll)

    def wait_exit(self, name: str, timeout: float, watch: Optional[Iterable[str]] = None,
                  progress: Optional[Callable[[], None]] = None) -> Optional[int]:
        """Wait for child ``name`` to exit by itself; return its code (None on timeout)."""
        others = [n for n in (self.children if watch is None else watch) if n != name]

        def done() -> bool:
            if progress is not None:
                progress()
            return not self.children[name].alive()
        if not self.wait_until(done, timeout, others):
            return None
        self.children[name].stopping = True
        return self.children[name].returncode

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to a child (fault injection); it then counts as stopped, not dead."""
        child = self.children[name]
        child.stopping = True
        child.signal(sig)
        child.popen.wait(self.stop_timeout)

    def stop(self, name: str) -> Optional[int]:
        """Stop one child cleanly; return its exit code."""
        return self.children[name].stop(self.stop_timeout)

    def stop_all(self) -> Dict[str, Optional[int]]:
        """Stop every child, the last started first, ``stop_last`` ones after the rest.

        :return: the exit code of each child, in the order they were stopped
        """
        names = list(self.children)[::-1]
        order = [n for n in names if not self.children[n].stop_last] + \
            [n for n in names if self.children[n].stop_last]
        return {name: self.children[name].stop(self.stop_timeout) for name in order}


class GraphFile:
    """The graph status that ``monitor_node`` writes (JSON, atomically, every ~0.5 s)."""

    def __init__(self, path) -> None:
        self.path = pathlib.Path(path)

    def read(self) -> dict:
        """Return the last status ({} before the first write)."""
        try:
            return json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}

    def has_nodes(self, names: Iterable[str]) -> bool:
        """Tell whether every node (name without namespace, e.g. mppi_node) is in the graph."""
        present = {n.rsplit('/', 1)[-1] for n in self.read().get('nodes', [])}
        return set(names) <= present
