"""Calling wsph's smoothing-kernel funcs and neighbour grid from your own Warp kernel.

A free-surface detector: the SPH "colour" sum c_a = sum_b V_b W_ab is ~1 inside a fluid and drops at its
surface.  The kernel below is the user's; ``W`` is wsph's Wendland C4 ``@wp.func`` for 2D, and the loop is
the neighbour pattern that ``wsph.neighbours`` documents.

    python examples/user_kernel_funcs.py --n 40
"""

import argparse

import numpy as np
import warp as wp

from wsph import kernels
from wsph.neighbours import NeighbourGrid, pad_positions

W = kernels.get("wendland_c4").w(2)  # @wp.func W(r: float, h: float) -> float, support radius h


@wp.kernel
def colour(grid: wp.uint64, h: float, volume: float, x: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    query = wp.hash_grid_query(grid, x[i], h)
    j = int(0)
    c = float(0.0)
    while wp.hash_grid_query_next(query, j):
        r = wp.length(x[i] - x[j])
        if r <= h:
            c += volume * W(r, h)
    out[i] = c


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40, help="particles per side of a square blob")
    parser.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    args = parser.parse_args(argv)
    device = args.device
    dx = 1.0 / args.n
    axis = (np.arange(args.n) + 0.5) * dx
    pts = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    x = wp.array(pad_positions(pts), dtype=wp.vec3, device=device)
    h = 3.0 * dx
    grid = NeighbourGrid(len(pts), h, dim=2, device=device)
    grid.build(x)
    c = wp.empty(len(pts), dtype=float, device=device)
    wp.launch(colour, len(pts), inputs=[grid.id, h, dx * dx, x, c], device=device)
    c = c.numpy()
    surface = c < 0.9
    inner = np.all((pts > 3 * dx) & (pts < 1 - 3 * dx), axis=1)
    print(f"{surface.sum()} of {len(pts)} particles flagged at the surface; interior colour "
          f"{c[inner].min():.3f}..{c[inner].max():.3f}")
    assert not surface[inner].any() and surface[~inner].any()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
