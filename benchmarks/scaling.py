"""Scaling: time per particle-step of the 3D dam break from 10k to 1M fluid particles, and its memory.

Each size runs ``wsph bench --json`` in its own process (so each peak memory is its own), and the
results go to ``assets/scaling.csv`` and ``assets/scaling.png``. Memory is split into the process's base
(Python, Warp, its compiled kernels, USD: the peak of a run of the smallest 3D dam break, 64 fluid particles)
and the memory per particle: the slope of a least-squares line of peak memory against all particles (fluid and
wall) over the sizes from 100k fluid particles, where the arrays dominate; both printed and in
``assets/scaling_memory.json``.

Usage:  python benchmarks/scaling.py [--sizes 10000,25000,...] [--steps 5] [--out-dir assets]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys

import numpy as np

DEFAULT_SIZES = (10_000, 25_000, 50_000, 100_000, 200_000, 400_000, 1_000_000)


def bench(n: int, steps: int, threads: int | None) -> dict:
    cmd = [sys.executable, "-m", "wsph.cli", "bench", "--scene", "dam-break", "--dim", "3",
           "--particles", str(n), "--steps", str(steps), "--json"]
    if threads:
        cmd += ["--threads", str(threads)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(str(s) for s in DEFAULT_SIZES))
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--out-dir", default="assets")
    args = parser.parse_args(argv)
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        r = bench(n, args.steps, args.threads)
        total = r["particles"] + r["fixed_particles"]
        row = {"particles": r["particles"], "wall_particles": r["fixed_particles"], "neighbours": r["neighbours"],
               "ms_per_step": r["ms_per_step"],
               "us_per_particle_step": 1e3 * r["ms_per_step"] / r["particles"],
               "us_per_total_particle_step": 1e3 * r["ms_per_step"] / total,
               "peak_memory_mb": r["peak_memory_mb"],
               "bytes_per_particle": r["peak_memory_mb"] * 2**20 / total,
               "threads": r["threads"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
    base = bench(64, 2, args.threads)
    large = [r for r in rows if r["particles"] >= 100_000] or rows
    total = [r["particles"] + r["wall_particles"] for r in large]
    slope, _ = np.polyfit(total, [r["peak_memory_mb"] * 2**20 for r in large], 1) if len(large) > 1 else (0.0, 0.0)
    memory = {"base_mb": base["peak_memory_mb"], "bytes_per_particle": round(float(slope), 1),
              "bytes_per_fluid_particle": {r["particles"]: round((r["peak_memory_mb"] - base["peak_memory_mb"])
                                                                 * 2**20 / r["particles"], 1) for r in rows},
              "fit_sizes": [r["particles"] for r in large]}
    print(json.dumps(memory), flush=True)
    with open(os.path.join(args.out_dir, "scaling_memory.json"), "w") as f:
        json.dump(memory, f, indent=1)
    with open(os.path.join(args.out_dir, "scaling.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=120)
    n = [r["particles"] for r in rows]
    ax.plot(n, [r["us_per_particle_step"] for r in rows], "o-", label="per fluid particle-step")
    ax.plot(n, [r["us_per_total_particle_step"] for r in rows], "s--", label="per particle-step, walls included")
    ax.set_xscale("log")
    ax.set_xlabel("fluid particles (3D dam break)")
    ax.set_ylabel("time per particle-step [us]")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(frameon=False)
    ax.set_title(f"wsph scaling, {rows[0]['threads']} threads, Wendland C4, ~{rows[-1]['neighbours']:.0f} neighbours")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out_dir, "scaling.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
