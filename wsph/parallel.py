"""Split per-particle Warp launches over worker threads on the CPU device.

Warp runs one CPU launch on one host thread and releases the GIL while it runs,
so launching the same kernel from K Python threads over disjoint index ranges
uses K cores.  Every wsph per-particle kernel takes ``offset: int`` as its first
argument and computes ``i = wp.tid() + offset``; each particle's result depends
only on the inputs, so the output is bit-identical for any number of threads.
On CUDA devices the launch is a single ordinary launch.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait

import warp as wp

__all__ = ["set_num_threads", "get_num_threads", "launch"]

PAIR_CHUNK = 256  # neighbour-loop kernels: fewer particles per thread than this are not worth a thread
LIGHT_CHUNK = 32768  # per-particle kernels with no neighbour loop

_lock = threading.Lock()
_state = {"threads": max(1, os.cpu_count() or 1), "pool": None, "loaded": set()}


def set_num_threads(threads: int) -> None:
    """Use ``threads`` host threads (>= 1) for CPU launches; default: the machine's cores."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    with _lock:
        if threads != _state["threads"] and _state["pool"] is not None:
            _state["pool"].shutdown(wait=True)
            _state["pool"] = None
        _state["threads"] = threads


def get_num_threads() -> int:
    """The number of host threads used for CPU launches."""
    return _state["threads"]


def _pool() -> ThreadPoolExecutor:
    with _lock:
        if _state["pool"] is None:
            _state["pool"] = ThreadPoolExecutor(_state["threads"], thread_name_prefix="wsph")
        return _state["pool"]


def launch(kernel, n: int, inputs: list, device, start: int = 0, light: bool = False) -> None:
    """Launch ``kernel`` over particles ``start..start+n-1``, split over the worker threads on the CPU.

    Args:
        kernel: a Warp kernel whose first argument is ``offset: int``.
        n: number of particles.
        inputs: the kernel's remaining arguments.
        device: Warp device.
        start: index of the first particle.
        light: a cheap per-particle kernel (no neighbour loop): split only over many particles.
    """
    device = wp.get_device(device)
    chunk = LIGHT_CHUNK if light else PAIR_CHUNK
    threads = min(_state["threads"], max(1, n // chunk)) if device.is_cpu else 1
    if threads == 1:
        wp.launch(kernel, n, inputs=[start, *inputs], device=device)
        return
    key = (kernel.module.name, str(device))
    if key not in _state["loaded"]:
        # load (and compile) before any worker thread touches the module
        wp.load_module(kernel.module, device=device)
        _state["loaded"].add(key)
    bounds = [start + n * t // threads for t in range(threads + 1)]
    futures = [
        _pool().submit(wp.launch, kernel, bounds[t + 1] - bounds[t], inputs=[bounds[t], *inputs], device=device)
        for t in range(threads)
    ]
    try:
        for future in futures:
            future.result()
    finally:
        # on an interrupt (Ctrl-C) too: no launch may outlive this call, or the interpreter could exit
        # while a worker is still inside Warp
        wait(futures)
