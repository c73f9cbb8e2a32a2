"""Real-process test harness: node executables as subprocesses, a real rclpy client.

Every DDS participant that a test creates, in this process or in a child, runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, the loopback-only Fast DDS profile shipped in
config/ and a ROS_DOMAIN_ID that no other test session on this machine holds.
"""

import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
from typing import Callable, List, Optional, Sequence

from helpers.dds_env import configure_environment  # noqa: F401 (re-exported)
import rclpy
from rclpy.executors import SingleThreadedExecutor

REPO = pathlib.Path(__file__).resolve().parent.parent
BIN = pathlib.Path(sys.executable).parent


class RosClient:
    """A real rclpy node in its own context, spun by the test on demand."""

    def __init__(self, name: str = 'test_client') -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Process callbacks until ``predicate()`` holds or ``timeout`` s pass; return it."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def subscribe(self, msg_type, topic: str, qos=10) -> List:
        """Subscribe to ``topic``; return the list that received messages are appended to."""
        received: List = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def wait_for_messages(self, msg_type, topic: str, count: int = 1, timeout: float = 15.0,
                          qos=10) -> List:
        """Subscribe and spin until ``count`` messages arrived or the timeout; return them."""
        received = self.subscribe(msg_type, topic, qos)
        self.spin_until(lambda: len(received) >= count, timeout)
        return received

    def node_names(self) -> set:
        """Return the fully qualified names of the nodes in the graph."""
        return {(ns.rstrip('/') + '/' + name) for name, ns in
                self.node.get_node_names_and_namespaces()}

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class NodeProcess:
    """A node executable running as a subprocess, its output in a log file."""

    def __init__(self, cmd: Sequence[str], log_path: pathlib.Path,
                 env: Optional[dict] = None, cwd: Optional[pathlib.Path] = None) -> None:
        self.cmd = list(cmd)
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.popen = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                      env=env, start_new_session=True,
                                      cwd=cwd or REPO)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def wait(self, timeout: float) -> int:
        """Return the exit code; fail with where it hangs and its output after ``timeout`` s."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.cmd[0]} still running {timeout} s later; '
                                 f'its threads:\n{stacks(self.popen.pid)}\n'
                                 f'its output:\n{self.output()[-3000:]}') from None

    def stop(self, timeout: float = 10.0) -> Optional[int]:
        """Send SIGINT (like Ctrl-C), then SIGKILL after ``timeout`` s; return the exit code."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, signal.SIGINT)
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(timeout)
            except ProcessLookupError:
                pass
        self._log.close()
        return self.popen.returncode


def stacks(pid: int) -> str:
    """Return the Python and native stacks of every thread of ``pid`` (py-spy), for a report."""
    spy = shutil.which('py-spy', path=str(BIN)) or shutil.which('py-spy')
    if spy is None:
        return '(py-spy not installed)'
    try:
        done = subprocess.run([spy, 'dump', '--native', '--pid', str(pid)], capture_output=True,
                              text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f'(py-spy failed: {exc})'
    return (done.stdout + done.stderr)[-6000:]


def executable(name: str) -> List[str]:
    """Return the command for a node executable of the venv, or a python script path."""
    if name.endswith('.py'):
        return [sys.executable, str(REPO / name)]
    path = shutil.which(name, path=str(BIN))
    if path is None:
        raise FileNotFoundError(f'executable {name!r} is not installed in {BIN} (make setup)')
    return [path]


def start_node(client: RosClient, log_dir: pathlib.Path, exe: str, node_name: str,
               params: Optional[str] = None, ros_args: Sequence[str] = (),
               wait: bool = True, timeout: float = 30.0,
               cmd: Optional[List[str]] = None) -> NodeProcess:
    """Start a node process with ``--ros-args --params-file``; wait until it is in the graph."""
    args = ['--ros-args']
    if params:
        args += ['--params-file', str(REPO / params)]
    full = (cmd or executable(exe)) + args + list(ros_args)
    proc = NodeProcess(full, log_dir / f'{node_name.strip("/").replace("/", "_")}.log')
    if wait:
        fq = node_name if node_name.startswith('/') else '/' + node_name
        ok = client.spin_until(lambda: fq in client.node_names() or not proc.alive(), timeout)
        if not (ok and proc.alive()):
            proc.stop()
            raise RuntimeError(f'{exe} did not come up as {fq} within {timeout} s; '
                               f'output:\n{proc.log_path.read_text(errors="replace")[-3000:]}')
    return proc
