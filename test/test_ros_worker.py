"""The solver thread of mppi_node (piaug_nav.ros.worker): one job at a time, never blocking."""

import threading
import time

from piaug_nav.ros.worker import Worker

WAIT = 10.0  # s; a bound for a thread hand-over, never reached when the code is right


def test_a_job_runs_on_the_worker_thread_with_its_arguments():
    seen, done = [], threading.Event()

    def job(a, b):
        seen.append((a, b, threading.current_thread().name))
        done.set()

    w = Worker(job, 'solver')
    assert w.submit(1, 'x')
    assert done.wait(WAIT)
    assert seen == [(1, 'x', 'solver')]
    assert w.close(WAIT)


def test_submit_is_refused_while_a_job_runs_and_accepted_after():
    release, started, ran = threading.Event(), threading.Event(), []

    def job(n):
        started.set()
        ran.append(n)
        release.wait(WAIT)

    w = Worker(job, 'solver')
    assert w.submit(1)
    assert started.wait(WAIT)
    assert w.busy
    assert not w.submit(2)  # never queued: the caller keeps the decision
    release.set()
    assert _until(lambda: not w.busy)
    assert w.submit(3)
    assert _until(lambda: ran == [1, 3])
    assert w.close(WAIT)


def test_the_running_job_may_queue_the_next_one_and_nobody_else_may():
    """mppi_node answers a tick that came during a solve by queueing it from the solve."""
    ran, release, started = [], threading.Event(), threading.Event()
    w = None

    def job(n):
        ran.append(n)
        if n == 1:
            started.set()
            release.wait(WAIT)
            assert w.submit(2)  # from the job's own thread: queued, runs next
            assert not w.submit(3), 'one queued job at most'
    errors = []  # the job's own assertions fail here, not on the worker thread unseen
    w = Worker(job, 'solver', on_error=errors.append)
    assert w.submit(1)
    assert started.wait(WAIT)
    assert not w.submit(9), 'another thread is refused while the job runs'
    release.set()
    assert _until(lambda: ran == [1, 2] and not w.busy)
    assert errors == [] and w.close(WAIT)


def test_an_escaping_error_goes_to_on_error_and_the_thread_goes_on():
    errors, ran = [], []

    def job(n):
        if n == 1:
            raise RuntimeError('boom')
        ran.append(n)

    w = Worker(job, 'solver', on_error=errors.append)
    assert w.submit(1)
    assert _until(lambda: errors and not w.busy)
    assert [str(e) for e in errors] == ['boom']
    assert w.submit(2)
    assert _until(lambda: ran == [2])
    assert w.close(WAIT)


def test_close_waits_for_the_running_job_then_refuses_more():
    release, started, ended = threading.Event(), threading.Event(), threading.Event()

    def job():
        started.set()
        release.wait(WAIT)
        ended.set()

    w = Worker(job, 'solver')
    assert w.submit()
    assert started.wait(WAIT)
    assert not w.close(0.05)  # still running: close says so instead of hanging
    release.set()
    assert w.close(WAIT) and ended.is_set()
    assert not w.submit()


def _until(condition, timeout: float = WAIT) -> bool:
    """Wait for ``condition`` (a thread hand-over), at most ``timeout`` s; return it."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True
