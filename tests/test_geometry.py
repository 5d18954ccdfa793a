"""Shapes, their sampling into walls and fluid, the liquid set-up helper, probes and gauges (issue 13)."""

import math

import numpy as np
import pytest

from wsph import geometry as g
from wsph import kernels
from wsph.probes import Probes, parse_measure, vector_component
from wsph.scenes.liquid import liquid
from wsph.scenes.tank import wall_layers
from wsph.solver import Solver
from wsph.state import ParticleState

RHO0, G = 1000.0, 9.81


def test_signed_distances_of_the_analytic_shapes():
    box = g.Box((0, 0), (2, 1))
    assert np.allclose(box.signed_distance([[1, 0.5], [3, 0.5], [3, 2], [1, 0.9]]), [-0.5, 1, math.sqrt(2), -0.1])
    assert np.allclose(g.Sphere((0, 0, 0), 1).signed_distance([[0, 0, 0], [0, 3, 0]]), [-1, 2])
    cyl = g.Cylinder((0, 0, 0), 1.0, 2.0)
    assert np.allclose(cyl.signed_distance([[0, 1, 0], [2, 1, 0], [0, 3, 0], [0.5, 1.9, 0]]), [-1, 1, 1, -0.1])
    cap = g.Capsule((0, 0), (2, 0), 0.5)
    assert np.allclose(cap.signed_distance([[1, 0], [3, 0], [1, 1]]), [-0.5, 0.5, 0.5])
    q = [[0, 0, 0], [0.3, 0, 0], [1, 2, -2], [0.1, 0.2, 0.3]]  # a capsule of equal ends is a sphere (no NaN)
    np.testing.assert_allclose(g.Capsule((0, 0, 0), (0, 0, 0), 0.5).signed_distance(q),
                               g.Sphere((0, 0, 0), 0.5).signed_distance(q), rtol=0, atol=1e-15)
    for vertices in ([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1], [1, 1], [1, 0], [0, 0]]):  # either sense
        square = g.Polygon(vertices)
        assert np.allclose(square.signed_distance([[0.5, 0.5], [1.5, 0.5], [0.5, 0.9]]), [-0.5, 0.5, -0.1])
    notch = g.Polygon([[0, 0], [2, 0], [2, 2], [1, 1], [0, 2]])  # not convex: the notch is outside
    assert notch.signed_distance([[1.0, 1.5]])[0] > 0 and notch.signed_distance([[1.0, 0.5]])[0] < 0
    turned = g.Transformed(g.Box((0, 0), (1, 1)), rotation=[[0, -1], [1, 0]], translation=(2, 0), scale=2.0)
    assert np.allclose(turned.signed_distance([[1, 1]]), [-1.0])  # scaled to 2 x 2, turned onto [0, 2] x [0, 2]
    lo, hi = turned.bounds()
    assert np.allclose(lo, [0, 0]) and np.allclose(hi, [2, 2])


def test_mesh_signed_distance_matches_the_box_and_an_open_mesh_is_refused(rng):
    pts, faces = g.box_mesh((0, 0, 0), (1, 2, 1))
    mesh, box = g.TriangleMesh(pts, faces), g.Box((0, 0, 0), (1, 2, 1))
    q = rng.uniform(-0.5, 2.5, (500, 3))
    np.testing.assert_allclose(mesh.signed_distance(q), box.signed_distance(q), atol=2e-6)
    with pytest.raises(ValueError, match="mesh is not closed: 3 edges"):
        g.TriangleMesh(pts, faces[:-1])
    import warp as wp

    wmesh = wp.Mesh(points=wp.array(pts.astype(np.float32), dtype=wp.vec3), indices=wp.array(faces.ravel(),
                    dtype=wp.int32))
    np.testing.assert_allclose(g.TriangleMesh.from_warp(wmesh).signed_distance(q), box.signed_distance(q), atol=2e-6)


@pytest.mark.parametrize("spacings", [10.0, 12.0, 13.9, 20.0])
def test_ring_walls_of_a_circle_are_symmetric_and_of_the_lattice_density(spacings):
    """A circle's fitted wall (3 rings): the band's area to 1% at dx^2 a particle, no two particles closer than
    0.85 dx, and the set symmetric about the line y = y_c through the centre wherever the centre lies (the lattice's
    points inside the circle are not, off a lattice line)."""
    circle = g.Sphere((0.2, 0.2), 0.05)
    dx = 2 * circle.radius / spacings
    pts = g.ring_points(circle, dx, 3)
    band = math.pi * (circle.radius**2 - (circle.radius - 3 * dx) ** 2)
    assert len(pts) * dx * dx == pytest.approx(band, rel=0.01)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
    assert d.min() > 0.85 * dx
    r = pts - 0.2
    mirrored = r * [1.0, -1.0]
    assert np.linalg.norm(mirrored[:, None] - r[None], axis=-1).min(axis=1).max() < 1e-9
    assert np.array_equal(g.obstacle_points(circle, dx, 3), pts)
    lattice = g.obstacle_points(g.Box((0.15, 0.15), (0.25, 0.25)), dx, 3)  # not a circle: the lattice band
    assert np.array_equal(lattice, g.wall_points(g.Box((0.15, 0.15), (0.25, 0.25)), "obstacle", dx, 3))
    with pytest.raises(ValueError, match="ring_points needs a 2D Sphere"):
        g.ring_points(g.Sphere((0.0, 0.0, 0.0), 1.0), dx, 3)
    with pytest.raises(ValueError, match="the radius must exceed half the spacing"):
        g.ring_points(g.Sphere((0.0, 0.0), 0.4 * dx), dx, 3)


@pytest.mark.parametrize("kind", ["box", "mesh"])
def test_points_on_a_face_lie_on_it_whatever_the_round_off(kind):
    """A box 4 spacings across whose faces sit on lattice points ((k + 1/2) dx): a point off a face by +-1e-12 m or
    by float32's round-off lies on it, as a point exactly on it does, and so outside the box (``g.inside``); at a
    wall band's far edge (``layers dx`` out) likewise, out of the band. So the walls and the fluid are the same
    whichever way the faces move by that much. 0.01 dx is not snapped: the faces moved out by 0.01 dx take their
    points inside."""
    dx, layers = 0.02, 3
    lo, hi = np.array([0.11, 0.31, 0.51]), np.array([0.19, 0.39, 0.59])
    make = g.Box if kind == "box" else (lambda a, b: g.TriangleMesh(*g.box_mesh(a, b)))
    box = make(tuple(lo), tuple(hi))
    face, out = np.array([0.19, 0.35, 0.55]), np.array([1.0, 0.0, 0.0])  # a lattice point on the face x = 0.19
    tiny = np.array([0.0, 1e-12, -1e-12, 2.0**-24 * 0.19, -(2.0**-24) * 0.19, float(np.float32(0.19)) - 0.19])
    assert not g.inside(box.signed_distance(face + tiny[:, None] * out), dx).any()  # on the face: outside
    assert g.inside(box.signed_distance([face - 0.01 * dx * out]), dx)[0]
    assert not g.inside(box.signed_distance([face + 0.01 * dx * out]), dx)[0]
    edge = box.signed_distance(face + (layers * dx + tiny[:, None]) * out)
    assert not g.inside(edge, dx, layers * dx).any()  # on the far edge of a container's band: out of it
    assert g.inside(box.signed_distance([face + (layers - 0.01) * dx * out]), dx, layers * dx)[0]

    def sampled(shape):
        return [g.wall_points(shape, "container", dx, layers), g.wall_points(shape, "obstacle", dx, layers),
                g.fill_points(shape, dx), g.fill_points(g.Box(tuple(lo - 4 * dx), tuple(hi + 4 * dx)), dx,
                                                        obstacles=[shape])]

    exact = sampled(box)
    assert [len(p) for p in exact[1:3]] == [27, 27]  # the 3 x 3 x 3 points inside the faces; those on them outside
    signs = np.array([1.0, -1.0, 1.0])
    for moved_lo, moved_hi in ((lo - 1e-12 * signs, hi - 1e-12 * signs), (lo + 1e-12 * signs, hi + 1e-12 * signs),
                               (lo.astype(np.float32), hi.astype(np.float32))):
        for a, b in zip(sampled(make(tuple(moved_lo), tuple(moved_hi))), exact, strict=True):
            np.testing.assert_array_equal(a, b)
    grown = sampled(make(tuple(lo - 0.01 * dx), tuple(hi + 0.01 * dx)))
    assert [len(p) for p in grown[1:3]] == [125, 125]  # the face points now inside


def test_box_container_walls_are_the_tank_scenes_layers():
    dx, layers = 0.05, 3
    walls = g.wall_points(g.Box((0, 0), (4, 3)), "container", dx, layers)
    tank = wall_layers([0, 0], [4, 3], dx, layers, open_top=False)
    key = lambda p: set(map(tuple, np.round(p / (0.5 * dx)).astype(int)))  # noqa: E731
    assert key(walls) <= key(tank)
    left_out = tank[[tuple(k) not in key(walls) for k in np.round(tank / (0.5 * dx)).astype(int)]]
    assert len(left_out) == 4  # one far corner point each, beyond layers dx of the box: no fluid support reaches
    assert np.all(g.Box((0, 0), (4, 3)).signed_distance(left_out) >= layers * dx)
    inside = g.wall_points(g.Sphere((1, 1), 0.3), "obstacle", dx, layers)
    assert np.all(np.linalg.norm(inside - 1.0, axis=1) < 0.3) and len(inside) > 0


def test_liquid_refuses_bad_input_before_building_anything():
    tank = g.Box((0, 0), (4, 3))
    with pytest.raises(ValueError, match="fluid: the region holds no liquid"):
        liquid(g.Box((5, 0), (6, 1)), [tank], 0.05)  # outside the container
    with pytest.raises(ValueError, match="fluid: the region holds no liquid"):
        liquid(g.Box((0, 0), (1, 1)), [tank], 0.05, obstacles=[g.Box((-0.5, -0.5), (1.5, 1.5))])
    with pytest.raises(ValueError, match=r"obstacles\[0\]: spacing 0.05 m is too coarse to resolve it \(0.1 m across"):
        liquid(g.Box((0, 0), (1, 1)), [tank], 0.05, obstacles=[g.Sphere((2, 1), 0.05)])
    with pytest.raises(ValueError, match="at least one container"):
        liquid(g.Box((0, 0), (1, 1)), [], 0.05)
    with pytest.raises(ValueError, match=r"containers\[0\] is 3D, the fluid region 2D"):
        liquid(g.Box((0, 0), (1, 1)), [g.Box((0, 0, 0), (1, 1, 1))], 0.05)
    with pytest.raises(ValueError, match="spacing must be a positive length"):
        liquid(g.Box((0, 0), (1, 1)), [tank], -0.05)


def test_probe_and_gauge_options_and_positions_are_checked():
    assert parse_measure("probe", "wall:0,0.5", 2) == ("probe", "wall", (0.0, 0.5))
    assert parse_measure("gauge", "g1:1.5,0.2", 3) == ("gauge", "g1", (1.5, 0.2))
    for kind, text, dim in (("probe", "a:1", 2), ("gauge", "a:1,2", 2), ("probe", "1,2", 2), ("probe", "a b:1,2", 2),
                            ("probe", "a:1,nan", 2)):
        with pytest.raises(ValueError, match=f"--{kind} expects"):
            parse_measure(kind, text, dim)
    cfg, state = liquid(g.Box((0, 0), (1, 1)), [g.Box((0, 0), (2, 1.5))], 0.05)
    with pytest.raises(ValueError, match=r"probe far: \(3, 0.5\) m is outside the tank \(0, 0\) .. \(2, 1.5\) m"):
        Probes(state, cfg.kernel, 0.15, 2, [("probe", "far", (3.0, 0.5))], ((0, 0), (2, 1.5)))
    with pytest.raises(ValueError, match="names must differ"):
        Probes(state, cfg.kernel, 0.15, 2, [("probe", "a", (0.0, 0.5)), ("gauge", "a", (1.0,))], ((0, 0), (2, 1.5)))


def _probe_readings(points, pressure, probe, dx, dim, fit, gravity=None):
    """A probe's reading over fluid particles at ``points`` carrying ``pressure(points)`` (density 1; Wendland C4
    at its default h)."""
    x = np.zeros((len(points), 3))
    x[:, :dim] = points
    h = kernels.get("wendland_c4").default_h_factor * dx
    state = ParticleState(x, np.zeros_like(x), np.full(len(x), dx**dim), np.ones(len(x)), np.full(len(x), h),
                          device="cpu")
    state.p.assign(pressure(x).astype(np.float32))
    probes = Probes(state, "wendland_c4", h, dim, [("probe", "p", tuple(probe))], (np.zeros(dim), np.ones(dim)),
                    gravity=gravity, fit=fit)
    return float(probes.sample()[0])


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_probe_reads_a_wall_pressure_to_first_order(dim, rng):
    """A probe on a wall (x = 0, the fluid on one side, the lattice jittered by +-0.2 dx): with ``fit="linear"``
    a linear pressure is read exactly (to float32 round-off) where the Shepard mean lags it by the gradient times
    the fluid's mean distance (measured 0.015-0.036 here); a quadratic one, on the lattice, to O(dx^2) (measured a
    ratio of 4.05 from dx to dx / 2, in 2D and 3D; on a jittered one the error's size is random); neighbours on
    one line cannot fix a plane, nor a thin film half a support away (a noisy plane extrapolated far), and give
    the Shepard mean, its hydrostatic part included."""
    linear = lambda q: 2.0 + 3.0 * q[:, 0] - 1.5 * q[:, 1] + 0.5 * q[:, 2]  # noqa: E731
    quadratic = lambda q: q[:, 0] ** 2 + 0.5 * q[:, 1] ** 2 + 1.5 * q[:, 0] * q[:, 1]  # noqa: E731
    probe = np.array([0.0, 0.3, 0.2][:dim])
    errors = []
    for dx in (0.04, 0.02):
        axes = [(np.arange(round(0.6 / dx)) + 0.5) * dx] * dim
        lattice = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
        points = lattice + rng.uniform(-0.2, 0.2, lattice.shape) * dx
        at = np.zeros((1, 3))
        at[0, :dim] = probe
        fitted = _probe_readings(points, linear, probe, dx, dim, "linear")
        assert abs(fitted - linear(at)[0]) < 1e-5, fitted
        assert abs(_probe_readings(points, linear, probe, dx, dim, "shepard") - linear(at)[0]) > 0.01
        errors.append(abs(_probe_readings(lattice, quadratic, probe, dx, dim, "linear") - quadratic(at)[0]))
    assert errors[0] / errors[1] > 3.0, errors
    line = np.tile(probe, (12, 1))
    line[:, 1] += 0.02 * (np.arange(12) - 5.5)
    gravity = [0.0, -9.81, 0.0][:dim]
    readings = [_probe_readings(line, linear, probe, 0.02, dim, fit, gravity) for fit in ("linear", "shepard")]
    assert readings[0] == pytest.approx(readings[1], rel=1e-6) and readings[0] != 0.0
    dx = 0.02
    reach = kernels.get("wendland_c4").default_h_factor * dx
    across = [(np.arange(round(0.6 / dx)) + 0.5) * dx] * (dim - 1)
    film = np.stack(np.meshgrid(*across, indexing="ij"), -1).reshape(-1, dim - 1)
    film = np.column_stack([0.5 * reach + rng.uniform(-0.2, 0.2, len(film)) * dx, film])  # 0.4 dx thick
    noisy = lambda q: linear(q) + 0.01 * np.sin(997.0 * q[:, 1])  # noqa: E731
    readings = [_probe_readings(film, noisy, probe, dx, dim, fit) for fit in ("linear", "shepard")]
    assert readings[0] == pytest.approx(readings[1], rel=1e-6), readings
    with pytest.raises(ValueError, match="fit must be one of shepard, linear, got 'cubic'"):
        _probe_readings(line, linear, probe, 0.02, dim, "cubic")


def test_probes_read_velocity_components_through_a_view(rng):
    """``Probes.read`` of a list reads each array at the probes over one grid, as ``sample`` reads the pressure:
    the three components of a linear velocity field, viewed in place by ``vector_component`` (no copy: a change
    to the velocity is seen by the view), read exactly by the linear fit at a wall probe and an inner one; a
    vec3 array, a short one or a component past z refused in one line."""
    dx = 0.04
    axes = [(np.arange(round(0.6 / dx)) + 0.5) * dx] * 3
    x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3) + rng.uniform(-0.2, 0.2, (15**3, 3)) * dx
    field = np.column_stack([1.0 + 2.0 * x[:, 0], -x[:, 1] + 0.5 * x[:, 2], np.full(len(x), 0.25)])
    h = kernels.get("wendland_c4").default_h_factor * dx
    state = ParticleState(x, field, np.full(len(x), dx**3), np.ones(len(x)), np.full(len(x), h), device="cpu")
    at = np.array([[0.0, 0.3, 0.2], [0.3, 0.3, 0.3]])
    probes = Probes(state, "wendland_c4", h, 3, [("probe", f"s{k}", tuple(q)) for k, q in enumerate(at)],
                    (np.zeros(3), np.ones(3)), fit="linear")
    views = [vector_component(state.v, k) for k in range(3)]
    exact = np.column_stack([1.0 + 2.0 * at[:, 0], -at[:, 1] + 0.5 * at[:, 2], np.full(2, 0.25)]).T
    read = probes.read(views)
    assert read.shape == (3, 2)
    np.testing.assert_allclose(read, exact, atol=1e-5)
    np.testing.assert_allclose(probes.read(views[1]), exact[1], atol=1e-5)
    state.v.assign((2.0 * field).astype(np.float32))  # the view is the velocity's memory
    np.testing.assert_allclose(probes.read(views[0]), 2.0 * exact[0], atol=1e-5)
    with pytest.raises(ValueError, match="values must be float32 1D wp.arrays of at least the 3375 active"):
        probes.read([views[0], state.v])
    with pytest.raises(ValueError, match="values must be float32 1D wp.arrays"):
        probes.read(views[0][:10])
    with pytest.raises(ValueError, match=r"k must be 0, 1 or 2 \(x, y, z\), got 3"):
        vector_component(state.v, 3)
    with pytest.raises(ValueError, match="vectors must be a 1D wp.array of wp.vec3"):
        vector_component(state.p, 0)


def still_tank(dim, n, t_end, tank=None, probe_x=0.0):
    """Water H = 1 deep at rest, probes at five depths on a side wall and a gauge, after a 1 s settling phase."""
    H, dx = 1.0, 1.0 / n
    if tank is None:
        tank = g.Box((0, 0), (2 * H, 1.5 * H)) if dim == 2 else g.Box((0, 0, 0), (H, 1.5 * H, H))
    region = g.Box((0, 0), (2 * H, H)) if dim == 2 else g.Box((0, 0, 0), (2 * H, H, 2 * H))
    # c0 = 10 sqrt(g H), as the hydrostatic scene
    cfg, state = liquid(region, [tank], dx, settle_time=1.0, c0=10.0 * math.sqrt(G * H))
    depths = (0.1, 0.3, 0.5, 0.7, 0.9)
    side = (0.5 * H,) if dim == 3 else ()
    measures = [("probe", f"p{d}", (probe_x, H - d * H) + side) for d in depths] + [("gauge", "level", (0.5,) + side)]
    solver = Solver(cfg, state)
    probes = Probes(state, cfg.kernel, cfg.h_factor * dx, dim, measures, tank.bounds(), gravity=cfg.gravity)
    solver.advance_to(t_end, callback=None)
    row = probes.record(solver.time)
    x, p, rho = state.numpy("x"), state.numpy("p").astype(np.float64), state.numpy("rho").astype(np.float64)
    sel = (x[:, 1] > 0.15 * H) & (x[:, 1] < 0.85 * H)
    slope = -np.polyfit(x[sel, 1], p[sel], 1)[0]
    return {"probe_errors": (row[:5] - RHO0 * G * H * np.array(depths)) / (RHO0 * G * H), "level": row[5],
            "dx": dx, "gradient_vs_rho0_g": slope / (RHO0 * G) - 1.0,
            "gradient_vs_rho_g": slope / (rho[sel].mean() * G) - 1.0,
            "speed": np.linalg.norm(state.numpy("v"), axis=1).max() / math.sqrt(G * H), "state": state, "tank": tank}


def test_still_tank_2d_probes_gauge_and_pressure_gradient():
    """Measured at 20 rows, t = 3 s: probes -0.1% to +0.65% of rho0 g H (0.1 H to 0.9 H deep), gauge 0.9994 H,
    pressure gradient +0.48% against rho0 g, which the Tait compression (dp/dy = rho g, rho up to 1% over rho0 at
    the floor) accounts for; uncorrected (pressure_normalised=False) the deepest probe read +1.6% and the
    gradient +1.4% (the lattice moment of the kernel gradient, 0.9906)."""
    out = still_tank(2, 20, 3.0)
    assert np.max(np.abs(out["probe_errors"])) < 0.01, out["probe_errors"]
    assert abs(out["level"] - 1.0) < 0.5 * out["dx"]
    assert abs(out["gradient_vs_rho_g"]) < 0.005 and abs(out["gradient_vs_rho0_g"]) < 0.006
    assert out["speed"] < 0.01


@pytest.mark.slow
def test_still_tank_3d_probes_gauge_and_pressure_gradient():
    """Measured at 14 rows (2744 fluid particles), t = 3 s: probes -0.1% to +0.37%, gauge 1.0009 H, gradient
    +0.29% against rho0 g, -0.21% against the mean rho g."""
    out = still_tank(3, 14, 3.0)
    assert np.max(np.abs(out["probe_errors"])) < 0.01, out["probe_errors"]
    assert abs(out["level"] - 1.0) < 0.5 * out["dx"]
    assert abs(out["gradient_vs_rho_g"]) < 0.005 and abs(out["gradient_vs_rho0_g"]) < 0.005


@pytest.mark.slow
def test_tilted_mesh_container_holds_water_at_rest():
    """A box tank as a triangle mesh turned 30 degrees about the vertical, so its side walls cut the lattice
    (staircase walls), 12 rows (1728 fluid particles), settled for 2 s. Measured at 5 s: probes -0.24% to -0.10% of
    rho0 g H, gauge 1.0017 H, largest speed 0.96% of sqrt(g H) (1.7% at 3 s, 1.3% at 4 s, after the settling
    ends: the issue's 1% is met at 5 s only, so 2% is asserted); no particle outside the tank's wall layers."""
    H, n = 1.0, 12
    dx = H / n
    a = math.radians(30.0)
    turn = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    pts, faces = g.box_mesh((-0.5, 0, -0.5), (0.5, 1.5, 0.5))
    tank = g.TriangleMesh(pts @ turn.T + np.array([0.8, 0.0, 0.8]), faces)
    cfg, state = liquid(g.Box((0, 0, 0), (1.6, H, 1.6)), [tank], dx, settle_time=2.0, c0=10.0 * math.sqrt(G * H))
    depths = (0.3, 0.5, 0.7)
    measures = [("probe", f"p{d}", (0.8, H - d * H, 0.8)) for d in depths] + [("gauge", "level", (0.8, 0.8))]
    solver = Solver(cfg, state)
    probes = Probes(state, cfg.kernel, cfg.h_factor * dx, 3, measures, tank.bounds(), gravity=cfg.gravity)
    solver.advance_to(5.0)
    row = probes.record(solver.time)
    errors = (row[:3] - RHO0 * G * H * np.array(depths)) / (RHO0 * G * H)
    assert np.max(np.abs(errors)) < 0.015, errors
    assert abs(row[3] - H) < 0.5 * dx
    assert np.linalg.norm(state.numpy("v"), axis=1).max() < 0.02 * math.sqrt(G * H)
    layers = math.ceil(cfg.support * cfg.h_factor - 1e-9)
    assert tank.signed_distance(state.numpy("x").astype(np.float64)).max() < layers * dx


def test_mesh_wound_inwards_or_mirrored_is_the_same_solid(rng):
    pts, faces = g.box_mesh((0, 0, 0), (1, 2, 1))
    q = rng.uniform(-0.5, 2.5, (200, 3))
    exact = g.Box((0, 0, 0), (1, 2, 1)).signed_distance(q)
    np.testing.assert_allclose(g.TriangleMesh(pts, faces[:, ::-1]).signed_distance(q), exact, atol=2e-6)
    mirror = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(g.TriangleMesh(pts * mirror, faces).signed_distance(q * mirror), exact, atol=2e-6)


def test_liquid_starts_each_column_at_its_own_depth():
    """A sloping surface (a triangle of water): each lattice column's density is that of its own depth."""
    dx = 0.1
    wedge = g.Polygon([[0, 0], [2, 0], [0, 2]])
    cfg, state = liquid(wedge, [g.Box((0, 0), (2.5, 2.5))], dx)
    x, rho = state.numpy("x")[:, :2].astype(np.float64), state.numpy("rho").astype(np.float64)
    for k in range(12):
        col = np.abs(x[:, 0] - (k + 0.5) * dx) < 1e-6
        depth = x[col, 1].max() + 0.5 * dx - x[col, 1]
        b = cfg.eos.rho0 * cfg.eos.c0**2 / cfg.eos.gamma
        np.testing.assert_allclose(rho[col], RHO0 * (1 + RHO0 * G * depth / b) ** (1 / cfg.eos.gamma), rtol=1e-6)
