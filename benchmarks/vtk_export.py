"""What the ParaView export costs per frame: a 2D dam break's stage written by ``run_scene``, then
:func:`wsph.vtk.export_vtk` timed on it (the median of ``--rounds``), in ms per frame, with the files' size.

Each frame is the fluid's .vtu and the walls' .vtu (binary: base64 of zlib-compressed arrays). The stage and the
files go to a scratch folder that is removed at the end.

``--memory N,F``: the export's memory on a long stage instead: F frames of N random points in chunk layers of 10
frames (``wsph.usd.UsdWriter``), exported while the process's resident anonymous memory (Linux's ``RssAnon``: not
the chunk files' pages, which the kernel maps and may drop) is read after each file; flat when frames are not held.

Usage:  python benchmarks/vtk_export.py [--particles 3200,20000] [--frames 6] [--rounds 3] [--json]
        python benchmarks/vtk_export.py --memory 50000,100
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

import warp as wp


def measure(particles: int, frames: int, rounds: int, folder: str) -> dict:
    """Write a dam break of ``particles`` with ``frames`` frames at 100 per second and time its export."""
    from pxr import Usd, UsdGeom

    from wsph.scenes import DamBreak
    from wsph.simulation import run_scene
    from wsph.vtk import export_vtk

    fps = 100.0
    usd = os.path.join(folder, f"dam{particles}.usdc")
    run_scene(DamBreak(particles=particles, t_end=(frames - 1) / fps), "dam-break", out=usd, fps=fps, progress=False)
    stage = Usd.Stage.Open(usd)
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    codes = fluid.GetPointsAttr().GetTimeSamples()
    walls = len(UsdGeom.Points(stage.GetPrimAtPath("/World/boundary")).GetPointsAttr().Get(codes[0]))
    out = os.path.join(folder, f"vtk{particles}")
    seconds = []
    for _ in range(rounds):
        start = time.perf_counter()
        written = export_vtk(usd, out)
        seconds.append(time.perf_counter() - start)
    size = sum(os.path.getsize(p) for p in written if p.endswith(".vtu"))
    return {"particles": len(fluid.GetPointsAttr().Get(codes[0])), "walls": walls, "frames": len(codes),
            "ms_per_frame": 1e3 * statistics.median(seconds) / len(codes),
            "ms_per_frame_rounds": [1e3 * s / len(codes) for s in seconds],
            "mb_per_frame": size / len(codes) / 1e6}


def resident_mb() -> float:
    """The process's resident anonymous memory [MB] (Linux)."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("RssAnon")) / 1024


def memory(particles: int, frames: int, folder: str) -> dict:
    """Export a stage of ``frames`` frames of ``particles`` random points in 10-frame chunks, reading the resident
    anonymous memory after each frame's file."""
    import numpy as np

    from wsph import vtk
    from wsph.usd import UsdWriter

    usd = os.path.join(folder, "long.usdc")
    writer = UsdWriter(usd, 10.0, np.ones(particles), fields=["density", "pressure"], frames_per_chunk=10)
    rng = np.random.default_rng(0)
    for k in range(frames):
        x = rng.random((particles, 3), dtype=np.float32)
        writer.write_frame(k / 10.0, x, x, np.full(particles, 0.01), {"density": x[:, 0], "pressure": x[:, 1]})
    writer.close()
    del writer
    seen = []
    write = vtk._write_vtu

    def watched(*args):
        write(*args)
        seen.append(resident_mb())

    vtk._write_vtu = watched
    try:
        before = resident_mb()
        vtk.export_vtk(usd, os.path.join(folder, "long"))
    finally:
        vtk._write_vtu = write
    chunk_dir = os.path.join(folder, "long.frames")
    chunks = sum(os.path.getsize(os.path.join(chunk_dir, f)) for f in os.listdir(chunk_dir))
    return {"particles": particles, "frames": frames, "chunk_mb": chunks / 1e6, "before_mb": before,
            "first_frame_mb": seen[0], "tenth_frame_mb": seen[min(9, frames - 1)], "last_frame_mb": seen[-1]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", default="3200,20000", help="the dam breaks' fluid particles, comma-separated")
    parser.add_argument("--frames", type=int, default=6, help="frames of each stage (>= 2)")
    parser.add_argument("--rounds", type=int, default=3, help="exports timed per stage; the median is reported")
    parser.add_argument("--memory", metavar="N,F", help="the memory of exporting F frames of N points instead")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.frames < 2 or args.rounds < 1:
        parser.error("--frames must be >= 2 and --rounds >= 1")
    wp.config.log_level = wp.LOG_WARNING
    if args.memory:
        with tempfile.TemporaryDirectory() as folder:
            row = memory(*(int(v) for v in args.memory.split(",")), folder)
        print(json.dumps(row) if args.json else
              f"{row['frames']} frames of {row['particles']} points ({row['chunk_mb']:.0f} MB of chunks): resident "
              f"{row['before_mb']:.0f} MB before, {row['first_frame_mb']:.0f} after the first frame, "
              f"{row['tenth_frame_mb']:.0f} after the tenth, {row['last_frame_mb']:.0f} after the last")
        return 0
    with tempfile.TemporaryDirectory() as folder:
        rows = [measure(int(n), args.frames, args.rounds, folder) for n in args.particles.split(",")]
    if args.json:
        print(json.dumps(rows))
    else:
        for r in rows:
            print(f"{r['particles']:>7} fluid + {r['walls']} wall particles, {r['frames']} frames: "
                  f"{r['ms_per_frame']:.1f} ms/frame (median of {len(r['ms_per_frame_rounds'])}), "
                  f"{r['mb_per_frame']:.2f} MB/frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
