"""Benchmarks: time a scene's steps and report throughput (``wsph bench``).

Times are medians over the timed steps, measured after warm-up steps (which also compile).
``launches_per_step`` and ``host_reads_per_step`` count, per timed step and its stable time step, the Warp
launches (a launch split over threads counts once) and the device-to-host reads.
``pair_interactions_per_s = particles x neighbours x passes / time per step``, where ``neighbours`` is the mean
number of particles inside a fluid particle's kernel support (self included) and ``passes`` the number of
neighbour loops per step over the fluid (the wall pass, which loops over the fluid neighbours of each wall
particle, counts as the ratio of its pairs to the fluid pass's).
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time

import numpy as np
import warp as wp

from . import parallel
from .neighbours import count_neighbours
from .solver import Solver

__all__ = ["benchmark", "step_times", "pair_statistics", "peak_memory_mb"]


def peak_memory_mb() -> float:
    """Peak resident memory of this process [MiB] (Linux ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def step_times(solver: Solver, steps: int, dt: float | None = None) -> list[float]:
    """Wall time [s] of each of ``steps`` steps (device synchronised around each), at ``dt`` or the stable step."""
    out = []
    for _ in range(steps):
        step = solver.stable_dt() if dt is None else dt
        wp.synchronize_device(solver.device)
        t0 = time.perf_counter()
        solver.step(step)
        wp.synchronize_device(solver.device)
        out.append(time.perf_counter() - t0)
    return out


def pair_statistics(solver: Solver) -> tuple[float, float]:
    """(neighbours, passes) of a solver's current state, as defined in the module docstring."""
    state, cfg = solver.state, solver.config
    radius = wp.array(state.h.numpy() * cfg.support, dtype=float, device=solver.device)
    neighbours = float(np.mean(count_neighbours(solver.grid, state.x, radius, state.n_active)))
    passes = 1.0 + (0.0 if solver.key.continuity else 1.0)
    if solver.key.walls:
        wall_pairs = count_neighbours(solver.grid, state.x, radius, state.n_fixed, start=state.n_active, group=0)
        passes += float(np.sum(wall_pairs)) / (state.n_active * neighbours)
    return neighbours, passes


def benchmark(scene, steps: int = 20, warmup: int = 3, device=None, name: str | None = None, built=None) -> dict:
    """Run ``warmup`` then ``steps`` steps of ``scene`` at its stable time step; return the figures.

    ``built``: the scene's ``(config, state)`` where the caller has built it already (the command line does, to
    refuse a geometry that cannot be sampled before any work), else built here."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    cfg, state = scene.build(device) if built is None else built
    solver = Solver(cfg, state)
    step_times(solver, warmup)
    launches, reads = parallel.launch_count(), solver.host_reads
    times = step_times(solver, steps)
    launches, reads = (parallel.launch_count() - launches) / steps, (solver.host_reads - reads) / steps
    solver.check()
    neighbours, passes = pair_statistics(solver)
    ms = statistics.median(times) * 1e3
    return {
        "scene": name or type(scene).__name__,
        "particles": state.n_active,
        "fixed_particles": state.n_fixed,
        "kernel": cfg.kernel,
        "neighbours": round(neighbours, 2),
        "passes": round(passes, 3),
        "ms_per_step": round(ms, 3),
        "particle_steps_per_s": round(state.n_active / (ms * 1e-3), 1),
        "pair_interactions_per_s": round(state.n_active * neighbours * passes / (ms * 1e-3), 1),
        "threads": parallel.get_num_threads() or "auto",
        "launches_per_step": round(launches, 2),
        "host_reads_per_step": round(reads, 2),
        "peak_memory_mb": round(peak_memory_mb(), 1),
        "device": str(solver.device),
        "parameters": {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene) if f.init},
    }
