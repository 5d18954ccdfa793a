"""Split per-particle Warp launches over worker threads on the CPU device.

Warp runs one CPU launch on one host thread and releases the GIL while it runs,
so launching the same kernel from K Python threads over disjoint index ranges
uses K cores.  Every wsph per-particle kernel takes ``offset: int`` as its first
argument and computes ``i = wp.tid() + offset``; each particle's result depends
only on the inputs, so the output is bit-identical for any number of threads.
By default each launch takes as many threads as its work repays (:func:`threads_for`), of this process's share of
the cores (all of them, or under an MPI launch the node's cores divided among its ranks there); a forced count
(:func:`set_num_threads`) applies to every launch. On CUDA devices the launch is a single ordinary launch.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait

import warp as wp

__all__ = ["set_num_threads", "get_num_threads", "threads_for", "launch", "launch_plain", "launch_count"]

# A launch is split only where each thread gets at least this much work, counted in neighbour visits (a pair
# kernel's particles times their neighbours, a per-particle kernel's particles): handing a launch to a second
# thread costs about 100 us on this project's 2-core machine (the worker's wake-up and its share of the GIL for
# Warp's launch; a 1000-particle tube's force pass: 170 us on one thread, 241 us in two halves of 100 us), the
# time of some 10^4 visits. benchmarks/threads.py measures the choice against 1 and 2 threads on every scene.
WORK_PER_THREAD = 16384

# the processes an MPI launcher started on this node (MPICH's and Open MPI's variables): they share its cores
_LOCAL_RANKS = ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE")


def _cores() -> int:
    """This process's share of the node's cores: all of them, or under an MPI launch their share per local rank."""
    ranks = next((int(os.environ[v]) for v in _LOCAL_RANKS if os.environ.get(v, "").isdigit()), 1)
    return max(1, (os.cpu_count() or 1) // max(1, ranks))


_lock = threading.Lock()
_state = {"cores": _cores(), "forced": None, "pool": None, "loaded": set(), "launches": 0}


def set_num_threads(threads: int | None) -> None:
    """Force ``threads`` host threads (>= 1) for every CPU launch of more than one particle, or ``None`` (the
    default): each launch runs on as many of the machine's cores as its work repays (:data:`WORK_PER_THREAD`).
    Results are bit-identical for any choice."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be an integer >= 1 or None (automatic), got {threads!r}")
    with _lock:
        if threads != _state["forced"] and _state["pool"] is not None:  # sized for the old count
            _state["pool"].shutdown(wait=True)
            _state["pool"] = None
        _state["forced"] = threads


def get_num_threads() -> int | None:
    """The forced number of host threads for CPU launches, or None when each launch chooses its own."""
    return _state["forced"]


def launch_count() -> int:
    """Launches made through :func:`launch` and :func:`launch_plain` since the import (a split launch counts
    once), for per-step counts."""
    return _state["launches"]


def launch_plain(kernel, dim: int, inputs: list, device) -> None:
    """An ordinary ``wp.launch`` of ``dim`` threads (a reduction, one thread a body), counted."""
    _state["launches"] += 1
    wp.launch(kernel, dim, inputs=inputs, device=device)


def threads_for(n: int, work: float = 1.0) -> int:
    """The threads a CPU launch over ``n`` particles of ``work`` neighbour visits each runs on."""
    if _state["forced"] is not None:
        return max(1, min(_state["forced"], n))
    return max(1, min(_state["cores"], int(n * work) // WORK_PER_THREAD))


def _pool() -> ThreadPoolExecutor:
    with _lock:
        if _state["pool"] is None:
            _state["pool"] = ThreadPoolExecutor(max(1, (_state["forced"] or _state["cores"]) - 1),
                                                thread_name_prefix="wsph")
        return _state["pool"]


def launch(kernel, n: int, inputs: list, device, start: int = 0, work: float = 1.0) -> None:
    """Launch ``kernel`` over particles ``start..start+n-1``, split over host threads on the CPU.

    Args:
        kernel: a Warp kernel whose first argument is ``offset: int``.
        n: number of particles.
        inputs: the kernel's remaining arguments.
        device: Warp device.
        start: index of the first particle.
        work: the neighbour visits of one particle (about the neighbour count of a pair loop; 1 for a kernel
            without one): how many threads the launch repays (:func:`threads_for`), unless a count is forced.
    """
    _state["launches"] += 1
    device = wp.get_device(device)
    threads = threads_for(n, work) if device.is_cpu else 1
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
        for t in range(1, threads)
    ]
    try:  # the first share on this thread: one wake-up fewer
        wp.launch(kernel, bounds[1] - bounds[0], inputs=[bounds[0], *inputs], device=device)
        for future in futures:
            future.result()
    finally:
        # on an interrupt (Ctrl-C) too: no launch may outlive this call, or the interpreter could exit
        # while a worker is still inside Warp
        wait(futures)
