"""Helpers shared by the benchmarks: median timing, peak memory, Markdown tables, atomic JSON.

torch is imported inside the functions so that ``piaug bench --help`` stays fast.
"""

import contextlib
import json
import os
import platform
import statistics
import time
from typing import Any, Callable, Dict, Iterator, List, Mapping, NamedTuple, Sequence

from piaug_nav.core.fileio import write_text_atomic

Fn = Callable[[], Any]


class Timing(NamedTuple):
    """Wall-clock seconds of the timed calls (after warm-up) and their median."""

    median_s: float
    samples_s: List[float]


def synchronizer(device: str) -> Callable[[], None]:
    """Return a function that waits for ``device`` to finish queued work (no-op on cpu)."""
    import torch
    if str(device).startswith('cuda'):
        return torch.cuda.synchronize
    return lambda: None


def median_time(fn: Fn, *, repeats: int = 5, warmup: int = 2, device: str = 'cpu') -> Timing:
    """Call ``fn`` ``warmup`` times untimed, then ``repeats`` times timed; return the median."""
    sync = synchronizer(device)
    for _ in range(warmup):
        fn()
    sync()
    samples = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        fn()
        sync()
        samples.append(time.perf_counter() - start)
    return Timing(statistics.median(samples), samples)


def median_times(fns: Mapping[str, Fn], *, repeats: int = 5, warmup: int = 2,
                 device: str = 'cpu') -> Dict[str, Timing]:
    """
    Time several functions round-robin (one call of each per round) and return their medians.

    Interleaving spreads load from other processes evenly over the functions, so ratios
    between them are fairer on a shared machine than back-to-back timings of each.
    """
    sync = synchronizer(device)
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    samples: Dict[str, List[float]] = {name: [] for name in fns}
    for _ in range(max(1, repeats)):
        for name, fn in fns.items():
            sync()
            start = time.perf_counter()
            fn()
            sync()
            samples[name].append(time.perf_counter() - start)
    return {name: Timing(statistics.median(s), s) for name, s in samples.items()}


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence file descriptor 2 (the profiler's C++ start/stop log lines) inside the block."""
    saved = os.dup(2)
    try:
        with open(os.devnull, 'w') as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def peak_memory(fn: Fn, device: str = 'cpu') -> int:
    """
    Return the peak bytes allocated by PyTorch during one call of ``fn``, above the start.

    cuda: ``torch.cuda.max_memory_allocated`` after a reset, minus the bytes allocated before
    the call (the caching allocator's tensor bytes, not reserved blocks).
    cpu: the same quantity for PyTorch's CPU allocator, from the profiler's allocation and
    free events (``profile_memory=True``) replayed in time order; it counts every tensor and
    oneDNN/MKL buffer allocated through that allocator, including the returned output, and
    not the Python interpreter or memory that libraries allocate themselves.
    """
    import torch
    if str(device).startswith('cuda'):
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
        base = torch.cuda.memory_allocated()
        fn()
        torch.cuda.synchronize()
        return int(torch.cuda.max_memory_allocated() - base)
    from torch.profiler import profile, ProfilerActivity
    with _quiet_stderr():
        with profile(activities=[ProfilerActivity.CPU], profile_memory=True) as prof:
            fn()
    events = sorted((e.start_ns(), e.nbytes()) for e in prof.profiler.kineto_results.events()
                    if e.name() == '[memory]' and e.device_type().name == 'CPU')
    live = peak = 0
    for _, nbytes in events:
        live += nbytes
        peak = max(peak, live)
    return int(peak)


def stage_times(fn: Fn, calls: int, prefix: str, device: str = 'cpu') -> Dict[str, float]:
    """
    Return the mean wall ms per call of each ``record_function`` label starting with ``prefix``.

    Profiles ``calls`` calls of ``fn`` (after one warm-up call); a label's time includes the
    operators under it and the profiler's own overhead, so the stages sum to a little more
    than an unprofiled call.
    """
    from torch.profiler import profile, ProfilerActivity
    fn()
    with _quiet_stderr():
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(calls):
                fn()
            synchronizer(device)()
    return {e.key: e.cpu_time_total / 1e3 / calls for e in prof.key_averages()
            if e.key.startswith(prefix)}


def environment(device: str = 'cpu') -> Dict[str, Any]:
    """Return the facts a timing depends on: torch, threads, CPU/GPU model, load average."""
    import torch
    info = {'torch': torch.__version__, 'python': platform.python_version(),
            'threads': torch.get_num_threads(), 'cpu': _cpu_model(),
            'load_average_1min': round(os.getloadavg()[0], 2)}
    if str(device).startswith('cuda') and torch.cuda.is_available():
        info['gpu'] = torch.cuda.get_device_name()
    return info


def _cpu_model() -> str:
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Return a Markdown table; floats keep their given formatting (format them first)."""
    lines = ['| ' + ' | '.join(str(h) for h in headers) + ' |',
             '|' + '|'.join('---' for _ in headers) + '|']
    lines += ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows]
    return '\n'.join(lines)


def write_json(path: str, payload: Mapping[str, Any]) -> None:
    """Write ``payload`` as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True) + '\n')
