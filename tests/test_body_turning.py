"""Torques and turning bodies (wsph.bodies): the hydrostatic moment on a gate against its analytic value, angular
momentum of fluid plus a spinning body to round-off, turned kinematic walls against ``X + R(q) r`` and
``V + W x r`` (2D angle, 3D quaternion), and the 3D Euler step against the torque-free precession of a symmetric
top."""

import dataclasses
import math

import numpy as np
import pytest
from test_bodies import water_around

from wsph import geometry
from wsph.bodies import Body, angle_of, quat_of_angle
from wsph.scenes.liquid import liquid
from wsph.solver import Solver


def rotate(q, r):
    """Rotate vectors r (k, 3) by the unit quaternion q (x, y, z, w), in float64."""
    q = np.asarray(q, dtype=np.float64)
    v, w = q[:3], q[3]
    r = np.asarray(r, dtype=np.float64)
    return r + 2.0 * np.cross(v, np.cross(v, r) + w * r)


def matrix(q):
    return rotate(q, np.eye(3)).T  # columns: the turned axes


def gate_load(dx, depth=0.4, rho0=1000.0, g=9.81):
    """A fixed block (0.6..0.8 m, 0.6 m tall) forms the right-hand end wall of a tank of still water ``depth``
    deep: the mean fluid force [N/m] and torque [N] on it over 0.1..0.3 s, and its centre."""
    cfg, state = liquid(geometry.Box((0.0, 0.0), (0.6, depth)), [geometry.Box((0.0, 0.0), (1.0, 0.8))], dx,
                        bodies=[Body("gate", geometry.Box((0.6, 0.0), (0.8, 0.6)), "fixed")], rho0=rho0, g=g)
    solver = Solver(cfg, state)
    b = solver.bodies
    forces, torques = [], []
    while solver.time < 0.3:
        solver.step(solver.stable_dt())
        if solver.time > 0.1:
            forces.append(b.force.numpy()[0].astype(np.float64))
            torques.append(b.torque.numpy()[0].astype(np.float64))
    return np.mean(forces, axis=0), np.mean(torques, axis=0), b.position.numpy()[0].astype(np.float64)


def test_gate_carries_the_hydrostatic_load_at_its_centre_of_pressure():
    """The water pushes the gate along +x with rho g H^2 / 2 [N/m], whose centre of pressure lies H/3 above the
    floor: below the block's centre (0.3 m up), so about that centre the moment r x F is counter-clockwise,
    ``T_z = -(H/3 - y_c) F_x > 0``. Measured at 8 and 16 rows: the load -5.2% and -2.6% (first order in the
    spacing), the centre of pressure 0.17 and 0.15 spacings above H/3."""
    depth, load = 0.4, 0.5 * 1000.0 * 9.81 * 0.4**2
    errors = []
    for dx in (0.05, 0.025):
        f, t, centre = gate_load(dx)
        assert centre[:2] == pytest.approx((0.7, 0.3), abs=1e-6)
        errors.append(f[0] / load - 1.0)
        assert abs(f[1]) < 0.01 * load  # the floor carries the water's weight; the gate has no vertical load
        assert t[2] > 0.0
        y_cp = centre[1] - t[2] / f[0]  # T_z = -(y_cp - y_c) F_x
        assert y_cp == pytest.approx(depth / 3.0, abs=0.25 * dx), (dx, y_cp, depth / 3.0)
    assert -0.035 < errors[1] < 0.0, errors
    assert 1.6 < errors[0] / errors[1] < 2.4, errors  # first order: half the spacing, half the error


def spinning_block(angular_velocity=3.0, dx=0.05):
    """A square block (0.3 m, as dense as the water) spinning at the centre of a 1.2 m square of water at rest, in
    free space: no gravity, no container, pressure and artificial viscosity only (central pair forces)."""
    body = Body("block", geometry.Box((0.45, 0.45), (0.75, 0.75)), "dynamic", density=1000.0,
                angular_velocity=angular_velocity)
    return water_around(body, geometry.Box((0.0, 0.0), (1.2, 1.2)), dx)


def angular_momentum(solver):
    """(fluid, body) angular momentum about the origin [kg m^2/s per unit depth], in float64."""
    s, b = solver.state, solver.bodies
    n = s.n_active
    x, v = s.x.numpy()[:n].astype(np.float64), s.v.numpy()[:n].astype(np.float64)
    m = s.m.numpy()[:n].astype(np.float64)
    fluid = float(np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
    X, V = b.position.numpy()[0].astype(np.float64), b.velocity.numpy()[0].astype(np.float64)
    M, izz = float(b.mass.numpy()[0]), float(b.inertia.numpy()[0][2, 2])
    body = izz * float(b.angular_velocity.numpy()[0][2]) + M * (X[0] * V[1] - X[1] * V[0])
    return fluid, body


def test_angular_momentum_of_fluid_plus_spinning_body_is_conserved_to_round_off():
    """The pair forces are central and the body's torque is the moment of their exact reactions about its centre,
    so the leapfrog keeps the total angular momentum to round-off while the block spins the water up. Measured over
    0.1 s (179 steps): the water takes 23% of it, the total holds to 9e-7 of it."""
    cfg, state = spinning_block()
    solver = Solver(cfg, state)
    fluid0, body0 = angular_momentum(solver)
    assert fluid0 == 0.0
    solver.advance_to(0.1)
    fluid1, body1 = angular_momentum(solver)
    assert fluid1 > 0.1 * body0 and body1 < body0  # the block spun the water up, the same way round
    assert abs(fluid1 + body1 - body0) < 1e-5 * body0, (fluid1, body1, body0)


def test_turned_kinematic_walls_2d_follow_the_pose_and_the_spin():
    """A kinematic paddle set to an angle and a spin: every wall particle at ``X + R(angle) r``, moving at
    ``V + W x R r``."""
    shape = geometry.Box((0.4, 0.2), (0.6, 0.5))
    cfg, state = liquid(geometry.Box((0.0, 0.0), (1.2, 0.6)), [geometry.Box((0.0, 0.0), (1.2, 1.0))], 0.025,
                        bodies=[Body("paddle", shape, "kinematic")])
    solver = Solver(cfg, state)
    b = solver.bodies
    X, V, angle, spin = np.array([0.52, 0.36, 0.0]), np.array([0.1, -0.05, 0.0]), 0.3, 0.8
    b.set_state("paddle", position=X[:2], velocity=V[:2], orientation=angle, angular_velocity=spin)
    solver.step(1e-4)
    walls = state.body.numpy() == 0
    r = rotate(quat_of_angle(angle), state.x_body.numpy()[walls])
    c, s = math.cos(angle), math.sin(angle)
    r_by_matrix = state.x_body.numpy()[walls] @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    assert r == pytest.approx(r_by_matrix, abs=1e-12)  # the quaternion of the angle turns counter-clockwise
    assert np.max(np.abs(state.x.numpy()[walls] - (X + r))) < 2e-6
    w = np.array([0.0, 0.0, spin])
    assert np.max(np.abs(state.v.numpy()[walls] - (V + np.cross(w, r)))) < 2e-6
    assert float(angle_of(b.orientation.numpy()[0])) == pytest.approx(angle, abs=1e-6)


def test_turned_kinematic_walls_3d_follow_the_quaternion_and_the_spin():
    shape = geometry.Box((0.3, 0.2, 0.25), (0.5, 0.4, 0.45))
    tank = geometry.Box((0.0, 0.0, 0.0), (0.8, 0.6, 0.7))
    cfg, state = liquid(geometry.Box((0.0, 0.0, 0.0), (0.8, 0.3, 0.7)), [tank], 0.05,
                        bodies=[Body("paddle", shape, "kinematic")])
    solver = Solver(cfg, state)
    b = solver.bodies
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    q = np.concatenate([math.sin(0.35) * axis, [math.cos(0.35)]])  # 0.7 rad about a skew axis
    X, V, W = np.array([0.41, 0.3, 0.36]), np.array([0.1, 0.0, -0.2]), np.array([0.5, -1.0, 2.0])
    b.set_state("paddle", position=X, velocity=V, orientation=q, angular_velocity=W)
    solver.step(1e-4)
    walls = state.body.numpy() == 0
    r = state.x_body.numpy()[walls] @ matrix(q).T
    assert np.max(np.abs(state.x.numpy()[walls] - (X + r))) < 2e-6
    assert np.max(np.abs(state.v.numpy()[walls] - (V + np.cross(W, r)))) < 4e-6
    assert b.orientation.numpy()[0] == pytest.approx(q, abs=1e-6)


def free_top(omega):
    """A flat square plate (0.3 x 0.3 x 0.1 m, I_1 = I_2 = M (0.09 + 0.01) / 12, I_3 = M 0.18 / 12) alone in free
    space (no gravity; a little water far beyond its support), spinning at ``omega`` [rad/s]."""
    body = Body("top", geometry.Box((0.0, 0.0, 0.0), (0.3, 0.3, 0.1)), "dynamic", density=500.0,
                angular_velocity=omega)
    return water_around(body, geometry.Box((2.0, 2.0, 2.0), (2.2, 2.2, 2.2)), 0.05)


def test_euler_step_follows_the_torque_free_precession_of_a_symmetric_top():
    """Euler's equations for I_1 = I_2: in the body frame W_3 stays, (W_1, W_2) turns at
    ``Omega = (I_3 - I_1) / I_1 W_3`` (0.8 W_3 for this plate); in the world the angular momentum ``R I R^T W``
    stays. Over a second (1.6 rad of the precession, 1778 steps) the leapfrog's body-frame W within 6e-6 rad/s of
    that (bound 1e-4) and its angular momentum within 3e-6 (bound 2e-5) of the start."""
    w0 = np.array([0.5, 0.0, 2.0])
    cfg, state = free_top(w0)
    solver = Solver(cfg, state)
    b = solver.bodies
    inertia = b.inertia.numpy()[0].astype(np.float64)
    assert inertia[0, 0] == pytest.approx(inertia[1, 1], rel=1e-6)
    rate = (inertia[2, 2] - inertia[0, 0]) / inertia[0, 0] * w0[2]
    assert rate == pytest.approx(0.8 * w0[2], rel=1e-3)
    momentum0 = inertia @ w0
    worst_w, worst_l = 0.0, 0.0
    while solver.time < 1.0:
        solver.step(min(2e-3, solver.stable_dt()))
        q = b.orientation.numpy()[0].astype(np.float64)
        w = b.angular_velocity.numpy()[0].astype(np.float64)
        turn = matrix(q)
        w_body = turn.T @ w
        t = solver.time
        expected = np.array([w0[0] * math.cos(rate * t), w0[0] * math.sin(rate * t), w0[2]])
        worst_w = max(worst_w, float(np.max(np.abs(w_body - expected))))
        worst_l = max(worst_l, float(np.max(np.abs(turn @ inertia @ turn.T @ w - momentum0))))
    assert rate * solver.time > 1.5
    assert worst_w < 1e-4, worst_w
    assert worst_l < 2e-5 * np.linalg.norm(momentum0), (worst_l, momentum0)
    assert np.all(b.force.numpy()[0] == 0.0)  # alone: no fluid within reach


def three_bodies():
    """Still water in a 2D tank with a fixed post, a kinematic paddle that turns on a trajectory and a dynamic
    block released tilted, re-sorted every 10 steps."""

    def swing(t):
        return (0.3, 0.45), (0.0, 0.0), 0.4 * math.sin(5.0 * t), 2.0 * math.cos(5.0 * t)

    bodies = [Body("post", geometry.Box((0.9, 0.0), (1.0, 0.25)), "fixed"),
              Body("paddle", geometry.Box((0.25, 0.35), (0.35, 0.55)), "kinematic", trajectory=swing),
              Body("block", geometry.Box((0.55, 0.4), (0.75, 0.55)), "dynamic", density=600.0,
                   angular_velocity=1.5)]
    cfg, state = liquid(geometry.Box((0.0, 0.0), (1.2, 0.5)), [geometry.Box((0.0, 0.0), (1.2, 0.8))], 0.025,
                        bodies=bodies)
    return dataclasses.replace(cfg, sort_every=10), state


def test_bodies_are_bit_identical_for_any_thread_count():
    """Fixed, kinematic (turning) and dynamic (spinning) bodies: 1, 2, 3 threads and the automatic choice give the
    same particles and the same bodies' poses, velocities, forces and torques, bit for bit, through a sort."""
    from wsph import parallel

    results = []
    try:
        for threads in (1, 2, 3, None):
            parallel.set_num_threads(threads)
            cfg, state = three_bodies()
            solver = Solver(cfg, state)
            for _ in range(25):
                solver.step(solver.stable_dt())
            b = solver.bodies
            results.append([state.numpy(name) for name in ("x", "v", "rho")]
                           + [getattr(b, name).numpy() for name in ("position", "orientation", "velocity",
                                                                    "angular_velocity", "force", "torque")])
    finally:
        parallel.set_num_threads(None)
    assert np.all(results[0][-1][:, 2] != 0.0) and abs(float(angle_of(results[0][4][1]))) > 0.01  # all loaded
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("density, stable", [(0.5, math.pi / 4.0), (0.9, 0.0)])
def test_square_log_turns_to_its_stable_angle(density, stable):
    """A square log (0.2 m) floats upright only where its metacentre lies above its centre of gravity,
    ``GM = W^2 / (12 s H) - (1 - s) H / 2 > 0``: at relative density s = 0.9 (GM = +0.0085 m) a spin of 0.5 rad/s
    dies out and it rights itself; at s = 0.5 (GM = -H/12) it turns on until a diagonal stands vertical
    (Archimedes, *On Floating Bodies*). The fluid's velocities damped for the first 2 s (the scene's settling),
    600 particles. Measured over 1.5..2 s: mean 0.774 rad (pi/4 = 0.785), range 0.08 rad; and 0.005 rad, range
    0.003 rad."""
    from wsph.scenes import FloatingBody

    scene = FloatingBody(particles=600, tank=(0.8, 0.6), water_depth=0.3, body_size=(0.2, 0.2), body_density=density,
                         release_height=-density * 0.2, settle_time=2.0, t_end=2.0)
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    solver.bodies.set_state("body", angular_velocity=0.5)
    angles = []
    while solver.time < 2.0:
        solver.advance_to(solver.time + 0.05)
        angles.append((solver.time, float(angle_of(solver.bodies.orientation.numpy()[0]))))
    angles = np.array(angles)
    late = angles[angles[:, 0] >= 1.5, 1]
    assert np.mean(late) == pytest.approx(stable, abs=0.06), angles
    assert np.ptp(late) < 0.15, angles


def test_usd_body_xform_places_its_points_where_the_walls_are(tmp_path):
    """The stage's ``/World/bodies/NAME`` Xform (translate, then the ``orient`` quaternion) carries its body-frame
    points to the wall particles' positions, for a body turned about a skew axis in 3D (a wrong component order or
    a conjugate quaternion moves them by up to a body's size)."""
    from pxr import Gf, Usd, UsdGeom

    from wsph.frames import StageWriter

    shape = geometry.Box((0.3, 0.2, 0.25), (0.5, 0.4, 0.45))
    tank = geometry.Box((0.0, 0.0, 0.0), (0.8, 0.6, 0.7))
    cfg, state = liquid(geometry.Box((0.0, 0.0, 0.0), (0.8, 0.3, 0.7)), [tank], 0.05,
                        bodies=[Body("paddle", shape, "kinematic")])
    solver = Solver(cfg, state)
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    q = np.concatenate([math.sin(0.35) * axis, [math.cos(0.35)]])
    solver.bodies.set_state("paddle", position=(0.41, 0.3, 0.36), orientation=q, angular_velocity=(0.5, -1.0, 2.0))
    solver.step(1e-4)
    out = tmp_path / "turned.usdc"
    with StageWriter(solver, str(out), fps=50.0) as writer:
        writer.write(0.0)
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/bodies/paddle")
    turn = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(0.0))
    local = UsdGeom.Points(stage.GetPrimAtPath("/World/bodies/paddle/geometry")).GetPointsAttr().Get()
    placed = np.array([turn.Transform(Gf.Vec3d(*p)) for p in local])
    walls = np.flatnonzero(state.body.numpy() == 0)
    expected = state.x.numpy()[walls[np.argsort(state.ids.numpy()[walls])]]  # the prim's points in id order
    assert np.max(np.abs(placed - expected)) < 2e-6
    assert np.max(np.abs(np.array(local) - expected)) > 0.05  # the body frame is not the world's
