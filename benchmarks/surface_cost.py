"""The cost of ``--surface`` per frame, against one frame's solver steps, on the 3D dam break.

For each size: the scene is built (and advanced to ``--at`` seconds), then timed, each the median of ``--rounds``:
the reconstruction of the fluid's surface (:class:`wsph.surface.SurfaceReconstruction`, its defaults, the radius
as ``wsph run --surface`` takes it), a frame written with the surface and without it (:class:`wsph.StageWriter`,
one layer), and the solver's steps (``wsph bench``'s median step, :func:`wsph.bench.step_times`, after 3 warm-up
steps) times the steps in one frame, ``(1 / fps) / dt`` at the stable time step. One JSON line per size.

    python benchmarks/surface_cost.py --particles 3200,12800,51200
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from wsph import Solver, StageWriter, scenes
from wsph.bench import step_times


def median_time(call, rounds: int) -> float:
    """The median wall time [s] of ``rounds`` calls."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(particles: int, at: float, fps: float, rounds: int, steps: int, folder: Path) -> dict:
    scene = scenes.get("dam-break")(dim=3, particles=particles)
    solver = Solver(*scene.build("cpu"))
    step_times(solver, 3)  # warm-up (compiles)
    if at > 0.0:
        solver.advance_to(at)
    dt = solver.stable_dt()
    step = statistics.median(step_times(solver, steps, dt))
    plain = StageWriter(solver, folder / f"plain{particles}.usdc", fps, frames_per_chunk=None)
    with StageWriter(solver, folder / f"surface{particles}.usdc", fps, frames_per_chunk=None, surface=True) as out:
        fluid = solver.state.x.numpy()[: solver.state.n_active]  # (the order is no matter to the mesh)
        mesh = out.surface(fluid)
        reconstruct = median_time(lambda: out.surface(fluid), rounds)
        codes = iter(range(1, 10 * rounds + 1))
        with_surface = median_time(lambda: out.write(next(codes) / fps), rounds)
        codes = iter(range(1, 10 * rounds + 1))
        without = median_time(lambda: plain.write(next(codes) / fps), rounds)
    plain.close()
    frame_steps = (1.0 / fps) / dt
    solver_frame = step * frame_steps
    return {"particles": particles, "fluid": len(fluid), "t": solver.time, "vertices": len(mesh.vertices),
            "triangles": len(mesh.triangles), "reconstruct_ms": 1e3 * reconstruct,
            "frame_with_surface_ms": 1e3 * with_surface, "frame_without_ms": 1e3 * without,
            "surface_ms": 1e3 * (with_surface - without),
            "step_ms": 1e3 * step, "steps_per_frame": frame_steps, "solver_frame_ms": 1e3 * solver_frame,
            "surface_over_solver_frame": (with_surface - without) / solver_frame}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", default="3200,12800,51200", help="comma-separated sizes (default 3200, "
                        "the 3D dam break's, 12800, 51200)")
    parser.add_argument("--at", type=float, default=0.0, help="advance each run to this time [s] first (default 0: "
                        "the column at rest)")
    parser.add_argument("--fps", type=float, default=50.0, help="frames per second of simulation time (default 50, "
                        "wsph run's)")
    parser.add_argument("--rounds", type=int, default=3, help="median of this many (default 3)")
    parser.add_argument("--steps", type=int, default=10, help="timed solver steps (default 10)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        for n in (int(v) for v in args.particles.split(",")):
            print(json.dumps(measure(n, args.at, args.fps, args.rounds, args.steps, Path(folder))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
