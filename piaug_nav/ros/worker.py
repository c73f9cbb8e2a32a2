"""One job at a time on a thread of its own, beside a single-threaded executor.

mppi_node's solve runs here, not in an executor callback. The executor (inputs, the control
timer, the watchdog) stays single-threaded and sleeps in ``rcl_wait`` between callbacks, so a
slow or stuck solve never delays an input or the watchdog, and nothing spins beside it.

Why not rclpy's ``MultiThreadedExecutor`` with callback groups: in rclpy 7.1 (Jazzy) it
re-yields a task that is queued in its thread pool but not yet started, so while one callback
waits there ``_wait_for_ready_callbacks`` returns at once and the spin thread busy-loops
holding the GIL (ros2/rclpy#1452, fixed upstream by ros2/rclpy#1547, not in the wheels this
project installs). Measured in this project's CI: KBM solves of 128 x 20 took 1.2-3.8 s under
the fuzz tests' 20 Hz feed and the inputs went 4-8 s stale meanwhile; with this worker the
same tests pass (``make test``).
"""

import threading
from typing import Callable, Optional, Tuple


class Worker:
    """Run ``job(*args)`` for each submitted ``args`` on one daemon thread, one at a time.

    ``submit`` never blocks: it returns False while a job runs or after ``close``, except from
    the running job itself, which may queue the next one (it runs when this one returns). The
    job contains its own errors (an escaping exception is passed to ``on_error`` and the
    thread goes on).
    """

    def __init__(self, job: Callable[..., None], name: str,
                 on_error: Optional[Callable[[BaseException], None]] = None) -> None:
        self._job, self._on_error = job, on_error
        self._cv = threading.Condition()
        self._pending: Optional[Tuple] = None
        self._busy = self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        """Whether a job is queued or running."""
        with self._cv:
            return self._busy or self._pending is not None

    def submit(self, *args) -> bool:
        """Queue one job; False (and nothing queued) while one is queued or running, or closed.

        The running job may queue one more from its own thread.
        """
        with self._cv:
            own = threading.current_thread() is self._thread
            if self._closed or (self._busy and not own) or self._pending is not None:
                return False
            self._pending = args
            self._cv.notify()
            return True

    def close(self, timeout: float) -> bool:
        """Take no more jobs; wait up to ``timeout`` s for the running one; True if it ended."""
        with self._cv:
            self._closed = True
            self._pending = None
            self._cv.notify()
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                args, self._pending, self._busy = self._pending, None, True
            try:
                self._job(*args)
            except Exception as exc:  # noqa: B902 - the thread outlives any one job
                if self._on_error is not None:
                    self._on_error(exc)
            finally:
                with self._cv:
                    self._busy = False
