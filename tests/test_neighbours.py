"""Neighbour search against a brute-force NumPy search, open and periodic, 1D/2D/3D."""

import numpy as np
import pytest
import warp as wp

from wsph.neighbours import NeighbourGrid, Periodicity, minimum_image, pad_positions

MAX_NEIGHBOURS = 256


def make_list_kernel(periodic):
    @wp.kernel
    def neighbour_list(
        grid: wp.uint64,
        radius: float,
        per: Periodicity,
        x: wp.array(dtype=wp.vec3),
        count: wp.array(dtype=int),
        nbrs: wp.array2d(dtype=int),
    ):
        # the loop pattern documented in wsph.neighbours
        i = wp.tid()
        query = wp.hash_grid_query(grid, x[i], radius)
        j = int(0)
        c = int(0)
        while wp.hash_grid_query_next(query, j):
            dx = x[i] - x[j]
            if wp.static(periodic):
                dx = minimum_image(dx, per)
            if wp.length(dx) <= radius:
                if c < MAX_NEIGHBOURS:
                    nbrs[i, c] = j
                c += 1
        count[i] = c

    return neighbour_list


KERNELS = {p: make_list_kernel(p) for p in (False, True)}


def gpu_neighbours(points, radius, dim, lo, hi, periodic, device):
    n = len(points)
    x = wp.array(pad_positions(points), dtype=wp.vec3, device=device)
    grid = NeighbourGrid(n, radius, dim, box_lo=lo, box_hi=hi, periodic=periodic, device=device)
    grid.build(x)
    count = wp.zeros(n, dtype=int, device=device)
    nbrs = wp.full((n, MAX_NEIGHBOURS), -1, dtype=int, device=device)
    wp.launch(KERNELS[grid.is_periodic], n, inputs=[grid.id, radius, grid.periodicity, x, count, nbrs], device=device)
    count, nbrs = count.numpy(), nbrs.numpy()
    assert count.max() <= MAX_NEIGHBOURS
    return [set(nbrs[i, : count[i]].tolist()) for i in range(n)], count


def brute_force_distances(points, lo, hi, periodic):
    p = np.asarray(points, dtype=np.float64)
    d = p[:, None, :] - p[None, :, :]
    if periodic is not None:
        length = np.asarray(hi) - np.asarray(lo)
        for a, flag in enumerate(periodic):
            if flag:
                d[..., a] -= length[a] * np.round(d[..., a] / length[a])
    return np.linalg.norm(d, axis=-1)


def check_against_brute_force(points, radius, dim, lo=None, hi=None, periodic=None, device="cpu"):
    found, count = gpu_neighbours(points, radius, dim, lo, hi, periodic, device)
    dist = brute_force_distances(points, lo, hi, periodic)
    band = 1e-5 * radius  # float32 vs float64 distances: pairs this close to the radius may go either way
    for i, f in enumerate(found):
        must = set(np.nonzero(dist[i] < radius - band)[0].tolist())
        may = set(np.nonzero(dist[i] <= radius + band)[0].tolist())
        assert must <= f, f"particle {i}: missing {sorted(must - f)}"
        assert f <= may, f"particle {i}: spurious {sorted(f - may)}"
        assert len(f) == count[i], f"particle {i}: a neighbour was visited twice"
    return count


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_random_points_match_brute_force(dim, periodic, device, rng):
    n = {1: 400, 2: 900, 3: 1500}[dim]
    lo, hi = np.full(dim, -0.5), np.full(dim, 0.5)
    pts = rng.uniform(lo, hi, size=(n, dim))
    radius = {1: 0.02, 2: 0.07, 3: 0.13}[dim]
    count = check_against_brute_force(pts, radius, dim, lo, hi, [periodic] * dim, device)
    assert count.min() >= 1  # self is always a neighbour


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cell_and_box_boundaries_and_duplicates(dim, device, rng):
    """Points exactly on cell faces and on the box faces, and duplicated points."""
    lo, hi = np.zeros(dim), np.full(dim, 1.0)
    radius = 0.1  # 10 cells per axis: cell faces at multiples of 0.1
    faces = np.arange(0.0, 1.0, 0.1)
    k = {1: 10, 2: 10, 3: 6}[dim]
    on_faces = np.stack(np.meshgrid(*[faces[:k]] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    near = on_faces + rng.choice([0.0, 0.05, 0.0999], size=on_faces.shape)
    pts = np.concatenate([on_faces, near, on_faces[:20], np.full((3, dim), 1.0 - 1e-7)])
    for periodic in (False, True):
        check_against_brute_force(pts, radius * 1.0001, dim, lo, hi, [periodic] * dim, device)


def test_periodic_wrap_finds_neighbours_across_faces():
    pts = np.array([[0.01, 0.5], [0.99, 0.5], [0.5, 0.995], [0.5, 0.002]])
    found, _ = gpu_neighbours(pts, 0.05, 2, [0, 0], [1, 1], [True, True], "cpu")
    assert found[0] == {0, 1} and found[2] == {2, 3}


def test_mixed_periodic_axes_and_unequal_box(rng):
    """Periodic in x only, and a 2:1 box periodic on both axes."""
    pts = rng.uniform([0, 0], [2, 1], size=(800, 2))
    check_against_brute_force(pts, 0.09, 2, [0, 0], [2, 1], [True, False])
    check_against_brute_force(pts, 0.09, 2, [0, 0], [2, 1], [True, True])


def test_bad_arguments():
    with pytest.raises(ValueError, match="radius"):
        NeighbourGrid(10, 0.0, 2)
    with pytest.raises(ValueError, match="dim"):
        NeighbourGrid(10, 0.1, 4)
    with pytest.raises(ValueError, match="box_lo and box_hi are required"):
        NeighbourGrid(10, 0.1, 2, periodic=[True, False])
    with pytest.raises(ValueError, match="at least 3 query radii"):
        NeighbourGrid(10, 0.5, 1, box_lo=[0], box_hi=[1], periodic=[True])
    with pytest.raises(ValueError, match="capacity"):
        NeighbourGrid(0, 0.1, 2)


@pytest.mark.parametrize("scene_name,steps", [("taylor-green", 200), ("dam-break", 1000)])
def test_verlet_list_matches_the_grid_and_is_rerecorded(scene_name, steps):
    """Fixed h on the CPU: the force pass loops over a Verlet list (pairs within (1 + skin) H), re-recorded
    once a particle has moved skin H / 2, and wall particles with no fluid that near skip their query. In a
    periodic Taylor-Green flow (particles cross the box faces) and a dam break (walls), the forces and wall
    pressures from a list recorded steps earlier equal those of a fresh grid query at the same state (to the
    round-off of another summation order), and the list is both reused and re-recorded as the particles move.
    (Whole trajectories cannot be compared: the particle dynamics amplify round-off.)"""
    import dataclasses

    from wsph import scenes
    from wsph.solver import Solver

    scene = scenes.get(scene_name)(particles=900)
    cfg, state = scene.build("cpu")
    assert not Solver(dataclasses.replace(cfg, neighbour_skin=0.0), state).key.neighbour_list
    solver = Solver(dataclasses.replace(cfg, sort_every=0), state)
    assert solver.key.neighbour_list
    dt = 0.5 * solver.stable_dt()  # well inside the stable step: no amplified round-off between the passes
    modes, compared = [], 0
    for step in range(steps):
        solver.step(dt)
        modes.append(solver.list_mode)
        if step % (steps // 10) == 19 and modes[-1] == 2:
            listed = [state.numpy(name, active_only=False) for name in ("a", "drho", "p")]
            solver._list_valid = False  # the same state again, its neighbours from the grid
            solver._rates()  # the same passes at the same predicted fields, from the grid
            fresh = [state.numpy(name, active_only=False) for name in ("a", "drho", "p")]
            for a, b in zip(listed, fresh, strict=True):
                assert np.abs(a - b).max() <= 1e-4 * np.abs(b).max()
            compared += 1
    assert compared >= 3
    assert 3 <= modes.count(1) <= steps // 2, modes.count(1)  # re-recorded as the particles moved, reused in between
    lists = solver.lists  # compressed rows: each particle's row inside the rows' array, one after another
    count, start = lists.nbr_count.numpy(), lists.nbr_start.numpy()
    assert np.array_equal(start[1:], start[:-1] + count[:-1]) and start[-1] + count[-1] <= lists.nbr.shape[0]


def test_max_query_radius_bounds_periodic_queries():
    open_grid = NeighbourGrid(10, 0.3, 2)
    assert open_grid.max_query_radius == float("inf")
    grid = NeighbourGrid(10, 0.3, 2, box_lo=(0.0, 0.0), box_hi=(1.0, 2.0), periodic=(True, False))
    assert grid.max_query_radius == pytest.approx((3 - 1) * (1.0 / 3.0) / 2.0)  # 3 cells of 1/3 on x
    assert grid.radius <= grid.max_query_radius < 0.5  # under half the periodic length
