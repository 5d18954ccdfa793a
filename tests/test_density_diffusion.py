"""delta-SPH's density diffusion and the density gradient it leaves alone (wsph.terms, issue 15).

The Molteni-Colagrossi term ``2 delta (H/2) c0 sum_b V_b (rho_a - rho_b - linear_ab) F_ab / r_ab`` is a Laplacian
where the support is full and the particles ordered; where the support is truncated (a body, a wall: the sum is
over the fluid alone) it is of order ``delta c0 |grad rho|`` whatever the resolution. With ``linear_ab`` from the
hydrostatic gradient (Fourtakas et al. 2019) it leaves a still liquid alone and nothing else; with the particles'
renormalised gradients (Antuono et al. 2010) it leaves every linear field alone, on any arrangement.
"""

import numpy as np
import pytest
import warp as wp

from wsph import eos
from wsph.scenes.tank import lattice, pad3
from wsph.solver import Solver, SolverConfig
from wsph.state import ParticleState
from wsph.terms import smallest_eigenvalue

RHO0, C0 = 1000.0, 20.0
GRADIENT = np.array([30.0, -20.0])  # [kg/m^3/m]: 0.5% of rho0 across the block


def _block(dx: float, delta_gradient: str, *, density=None, gravity=None, skin=0.1, half=True, jitter=0.2):
    """A still, jittered block [0, 0.4] x [0, 0.3] of linear-EOS liquid (no walls: its support truncated at every
    edge), at the density ``density(positions)`` (default ``RHO0 + GRADIENT . x``); the solver after its first
    evaluation, and the positions."""
    pts = lattice([0.0, 0.0], [0.4, 0.3], dx)
    pts = pts + np.random.default_rng(5).uniform(-jitter, jitter, pts.shape) * dx
    rho = RHO0 + pts @ GRADIENT if density is None else density(pts)
    cfg = SolverConfig(dim=2, eos=eos.linear(RHO0, C0), adaptive_h=False, density="continuity", delta=0.1,
                       delta_gradient=delta_gradient, viscosity="none", gravity=gravity, neighbour_skin=skin,
                       half_list=half, sort_every=0)
    state = ParticleState.for_config(cfg, pad3(pts), np.zeros((len(pts), 3)), RHO0 * dx * dx * np.ones(len(pts)),
                                     rho, smoothing_lengths=np.full(len(pts), cfg.h_factor * dx), device="cpu")
    return Solver(cfg, state), pts


def _round_off(dx: float) -> float:
    """What float32 densities near rho0 allow a gradient [kg/m^3/m]: their spacing over the particle spacing, x20
    (a support's sum of ~30 such differences, each weighted ~1/dx)."""
    return 20.0 * float(np.spacing(np.float32(RHO0))) / dx


@pytest.mark.parametrize("lists", ["grid", "full", "half"])
def test_renormalised_gradient_is_exact_for_a_linear_density_on_a_disordered_set(lists):
    """Every particle's renormalised gradient is the field's to round-off, at the block's edges and corners too
    (a truncated support), whether the pass queries the grid, loops over the full lists or over the half lists
    (a near pair evaluated once), before and after the lists serve a step."""
    skin, half = {"grid": (0.0, False), "full": (0.1, False), "half": (0.1, True)}[lists]
    dx = 0.01
    solver, _ = _block(dx, "renormalised", skin=skin, half=half)
    assert solver.key.half_list == half
    for _ in range(2):
        err = np.abs(solver.state.numpy("grad_rho")[:, :2] - GRADIENT).max()
        assert err < _round_off(dx), (lists, solver.list_mode, err)
        solver.step(1e-6)
    assert solver.list_mode == (0 if lists == "grid" else 2)  # the second pass looped over the lists


def _bump(p):
    """A Gaussian bump of 0.1% of rho0 in the block's middle [kg/m^3]."""
    return RHO0 * (1.0 + 1e-3 * np.exp(-((p[:, 0] - 0.2) ** 2 + (p[:, 1] - 0.15) ** 2) / 0.05**2))


def test_lists_give_the_grid_gradient_and_diffusion_on_a_curved_field():
    """On a curved density field (where a subset of a particle's pairs would still give a linear field's gradient,
    renormalised, but not this one's), the full and half lists' gradients and rates are the grid pass's to the
    round-off of the sums' order (1e-4 of the largest; the gradient is 1.2e4 kg/m^4 at most here)."""
    grid, _ = _block(0.01, "renormalised", density=_bump, skin=0.0, half=False)
    for half in (False, True):
        listed, _ = _block(0.01, "renormalised", density=_bump, half=half)
        listed.evaluate()
        assert listed.list_mode == 2
        for name in ("grad_rho", "drho"):
            a, b = grid.state.numpy(name), listed.state.numpy(name)
            assert np.abs(a - b).max() < 1e-4 * np.abs(a).max(), (half, name, np.abs(a - b).max())
    for solver in (grid, listed):  # V_a V_b (rho_a - rho_b - linear_ab) F_ab / r_ab is antisymmetric in a, b
        st = solver.state
        volume_rate = (st.numpy("m") / st.numpy("rho_pred")).astype(np.float64) * st.numpy("drho")
        assert abs(volume_rate.sum()) < 1e-6 * np.abs(volume_rate).sum(), volume_rate.sum()


def test_hydrostatic_diffusion_of_a_linear_density_does_not_fall_with_the_resolution():
    """The mechanism of the cylinder's drag bias, measured: with the hydrostatic part removed (no gravity: none),
    delta-SPH's rate at the block's edge particles is of order delta c0 |grad rho| at either resolution (its
    truncated sum); the renormalised term's is round-off at both, under 1e-3 of it."""
    edge_rate = {}
    for dx in (0.01, 0.005):
        for mode in ("hydrostatic", "renormalised"):
            solver, pts = _block(dx, mode)
            rate = np.abs(solver.state.numpy("drho"))  # still: continuity gives 0, the rate is the diffusion's
            radius = solver.config.support * solver.config.h_factor * dx
            edge = (pts[:, 0] < 0.5 * radius) & (pts[:, 1] > 0.1) & (pts[:, 1] < 0.2)
            edge_rate[dx, mode] = float(np.median(rate[edge]))
    scale = 0.1 * C0 * np.linalg.norm(GRADIENT)  # delta c0 |grad rho|
    for dx in (0.01, 0.005):
        assert 0.05 * scale < edge_rate[dx, "hydrostatic"] < 5.0 * scale, (dx, edge_rate)
        assert edge_rate[dx, "renormalised"] < 1e-3 * edge_rate[dx, "hydrostatic"], (dx, edge_rate)
    ratio = edge_rate[0.005, "hydrostatic"] / edge_rate[0.01, "hydrostatic"]
    assert 0.7 < ratio < 1.4, ratio  # halving dx leaves it: O(1)


def test_both_leave_a_still_liquid_alone_and_the_renormalised_one_falls_faster_on_a_curved_field():
    """Under gravity, the hydrostatic density (linear in y) gets no diffusion from either form away from the
    edges; a curved field (a Gaussian bump of 0.1% of rho0, no gravity) gets the Laplacian from the
    hydrostatic form, ``delta c0 H lap(rho)``, O(H) (1.9x less when dx halves), and from the renormalised one
    a rate that falls at least as H^2: on a lattice the bracket's leading error, ``grad^3 rho : r r r / 6``, is
    odd and sums to zero, which leaves O(H^3) (6.8x measured), in the interior (full support)."""
    g = (0.0, -9.81)

    def hydrostatic(p):
        return RHO0 * (1.0 + 9.81 * (0.3 - p[:, 1]) / C0**2)

    rates = {}
    for dx in (0.01, 0.005):
        for mode in ("hydrostatic", "renormalised"):
            solver, pts = _block(dx, mode, density=hydrostatic, gravity=g, jitter=0.0)
            radius = solver.config.support * solver.config.h_factor * dx
            inner = np.all((pts > radius) & (pts < np.array([0.4, 0.3]) - radius), axis=1)
            still = np.abs(solver.state.numpy("drho")[inner]).max()
            assert still < 1e-3 * 0.1 * C0 * RHO0 * 9.81 / C0**2, (mode, dx, still)  # of delta c0 |grad rho|
            solver, pts = _block(dx, mode, density=_bump, jitter=0.0)
            rates[dx, mode] = float(np.abs(solver.state.numpy("drho")[inner]).max())
    for mode, lo, hi in (("hydrostatic", 1.5, 2.6), ("renormalised", 5.5, 10.0)):
        ratio = rates[0.01, mode] / rates[0.005, mode]
        assert lo < ratio < hi, (mode, ratio, rates)
    assert rates[0.005, "renormalised"] < 0.2 * rates[0.005, "hydrostatic"], rates


def test_a_particle_with_too_few_neighbours_takes_the_hydrostatic_gradient():
    """Two particles alone (a splash): the renormalisation matrix is singular across their line (its smallest
    eigenvalue 0), so the gradient is the hydrostatic one, rho0 g / c^2, and the diffusion the hydrostatic form's."""
    dx = 0.01
    pts, rho = np.array([[0.0, 0.0], [dx, 0.0]]), np.array([RHO0, RHO0 + 0.5])
    states = {}
    for mode in ("renormalised", "hydrostatic"):
        cfg = SolverConfig(dim=2, eos=eos.linear(RHO0, C0), adaptive_h=False, density="continuity", delta=0.1,
                           delta_gradient=mode, viscosity="none", gravity=(0.0, -9.81), sort_every=0)
        states[mode] = ParticleState.for_config(cfg, pad3(pts), np.zeros((2, 3)), RHO0 * dx * dx * np.ones(2), rho,
                                                smoothing_lengths=np.full(2, cfg.h_factor * dx), device="cpu")
        Solver(cfg, states[mode])
    state = states["renormalised"]
    expected = np.stack([np.zeros(2), -9.81 * RHO0 / state.numpy("c") ** 2], axis=1)
    assert np.allclose(state.numpy("grad_rho")[:, :2], expected, rtol=1e-5, atol=0.0)
    assert np.abs(state.numpy("drho")).min() > 0.0
    assert np.allclose(state.numpy("drho"), states["hydrostatic"].numpy("drho"), rtol=1e-5)


def test_renormalised_gradient_is_exact_in_3d_and_falls_back_only_at_corners():
    """A jittered 3D block of linear density (grid queries): the gradient is the field's to round-off wherever the
    renormalisation matrix is solved; the particles that take the fallback (the hydrostatic gradient: 0 here,
    no gravity) sit within a support of three faces at once (the block's corners), and are few."""
    dx = 0.02
    pts = lattice([0.0, 0.0, 0.0], [0.24, 0.2, 0.16], dx)
    pts = pts + np.random.default_rng(6).uniform(-0.2, 0.2, pts.shape) * dx
    gradient = np.array([30.0, -20.0, 10.0])
    cfg = SolverConfig(dim=3, eos=eos.linear(RHO0, C0), adaptive_h=False, density="continuity", delta=0.1,
                       delta_gradient="renormalised", viscosity="none", neighbour_skin=0.0, sort_every=0)
    state = ParticleState.for_config(cfg, pts, np.zeros_like(pts), RHO0 * dx**3 * np.ones(len(pts)),
                                     RHO0 + pts @ gradient, smoothing_lengths=np.full(len(pts), cfg.h_factor * dx),
                                     device="cpu")
    Solver(cfg, state)
    err = np.abs(state.numpy("grad_rho") - gradient).max(axis=1)
    fallback = np.all(np.abs(state.numpy("grad_rho")) == 0.0, axis=1)
    assert err[~fallback].max() < _round_off(dx), err[~fallback].max()
    radius = cfg.support * cfg.h_factor * dx
    near_faces = ((pts < radius) | (pts > np.array([0.24, 0.2, 0.16]) - radius)).sum(axis=1)
    assert np.all(near_faces[fallback] == 3) and fallback.sum() <= 0.02 * len(pts), fallback.sum()


@pytest.mark.parametrize("kwargs,message", [
    ({"delta": 0.0, "density": "continuity"}, "delta_gradient='renormalised' needs delta > 0 .*: it is delta-SPH's"),
    ({"delta": 0.1, "density": "summation"}, "delta > 0 needs density='continuity'"),  # delta-SPH itself refused
])
def test_renormalised_delta_sph_refused_without_delta_sph(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SolverConfig(dim=2, eos=eos.linear(RHO0, C0), adaptive_h=False, delta_gradient="renormalised", **kwargs)


def test_delta_gradient_refused_outside_its_names():
    with pytest.raises(ValueError, match="delta_gradient must be one of hydrostatic, renormalised, got 'antuono'"):
        SolverConfig(dim=2, eos=eos.linear(RHO0, C0), adaptive_h=False, density="continuity", delta=0.1,
                     delta_gradient="antuono")


@wp.kernel
def _smallest_eigenvalues(m: wp.array(dtype=wp.mat33), dim: int, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = smallest_eigenvalue(m[i], dim)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_smallest_eigenvalue_is_numpys(dim):
    """The closed form the fallback tests, against numpy's symmetric solver on the first ``dim`` axes: sums of
    ``r (x) r`` over a few to many random vectors (ill- to well-conditioned, as renormalisation matrices are) to
    1e-5 of the largest eigenvalue; multiples of the identity exactly; where the smallest eigenvalue is a double
    root (rank-one matrices in 3D, ``diag(3, 1, 1)``) the float32 cubic loses half its digits, to 1e-3 (against
    the fallback's threshold of 0.1 of a continuum's 1)."""
    rng = np.random.default_rng(dim)
    mats = []
    for count in (1, 2, 3, 5, 20, 200):
        for _ in range(20):
            r = rng.normal(size=(count, 3)) * rng.uniform(0.1, 2.0)
            mats.append(r.T @ r / count)
    mats += [np.outer([1.0, 2.0, 2.0], [1.0, 2.0, 2.0]), np.diag([3.0, 1.0, 1.0]), 2.5 * np.eye(3), np.eye(3)]
    mats = np.array(mats, dtype=np.float32)
    out = wp.zeros(len(mats), dtype=float, device="cpu")
    wp.launch(_smallest_eigenvalues, len(mats), inputs=[wp.array(mats, dtype=wp.mat33, device="cpu"), dim, out],
              device="cpu")
    expected = np.linalg.eigvalsh(mats[:, :dim, :dim].astype(np.float64))
    error = np.abs(out.numpy() - expected[:, 0]) / np.abs(expected).max(axis=1)
    double_root = np.zeros(len(mats), dtype=bool)
    if dim == 3:
        double_root[:20] = double_root[-4:-2] = True
    assert error[~double_root].max() < 1e-5, error[~double_root].max()
    assert error[double_root].max(initial=0.0) < 1e-3, error[double_root].max()
    assert np.all(out.numpy()[-2:] == expected[-2:, 0])
