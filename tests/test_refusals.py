"""Bad input to the shapes, the bodies, the solver's body checks, the liquid helper, the wave tank and the USD reader
and writer is refused with the message that names it: each case reaches its own ``raise`` (not an earlier,
unrelated one) and the message's distinctive words are matched literally."""

import dataclasses
import math
import os
import re

import numpy as np
import pytest
import warp as wp
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from wsph import eos
from wsph import geometry as g
from wsph.bodies import Bodies, Body, mass_properties
from wsph.scenes import UsdScene, WaveTank
from wsph.scenes.dam_break import buchner
from wsph.scenes.gresho import Gresho
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.scenes.kelvin_helmholtz import KelvinHelmholtz
from wsph.scenes.liquid import liquid
from wsph.scenes.sedov import Sedov
from wsph.scenes.taylor_green import TaylorGreen
from wsph.solver import Solver, SolverConfig
from wsph.state import ParticleState
from wsph.usd import UsdWriter, check_output_path

NO_CUDA = pytest.mark.skipif(wp.get_cuda_device_count() == 0, reason="needs a CUDA device beside the CPU")
SQUARE = g.Box((0.0, 0.0), (0.2, 0.2))
CUBE = g.Box((0.0, 0.0, 0.0), (0.2, 0.2, 0.2))
GAS = eos.ideal_gas(1.4)


def case(name, make, message, error=ValueError, marks=()):
    """One refusal: ``make()`` (or ``make(tmp_path)``) raises ``error`` whose message holds ``message`` verbatim."""
    return pytest.param(make, error, message, id=name, marks=marks)


def refuses(make, error, message, *args):
    with pytest.raises(error, match=re.escape(message)):
        make(*args)


# --- geometry -------------------------------------------------------------------------------------

CUBE_POINTS, CUBE_FACES = g.box_mesh((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
FLAT_POINTS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])  # coplanar
TETRAHEDRON = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [0, 2, 3]])  # closed: every edge in two faces


@pytest.mark.parametrize("make, error, message", [
    case("box-hi-not-above-lo", lambda: g.Box((0.0, 0.0), (1.0, 0.0)),
         "box: hi must exceed lo on every axis, got lo [0.0, 0.0], hi [1.0, 0.0]"),
    case("box-corners-of-two-dimensions", lambda: g.Box((0.0, 0.0), (1.0, 1.0, 1.0)),
         "hi must have 2 components, got 3"),
    case("box-in-1d", lambda: g.Box((0.0,), (1.0,)), "lo must be 2 or 3 finite numbers, got (0.0,)"),
    case("box-nan-corner", lambda: g.Box((0.0, 0.0), (1.0, math.nan)),
         "hi must be 2 or 3 finite numbers, got (1.0, nan)"),
    case("sphere-zero-radius", lambda: g.Sphere((0.0, 0.0), 0.0), "radius must be positive and finite, got 0.0"),
    case("sphere-infinite-radius", lambda: g.Sphere((0.0, 0.0), math.inf),
         "radius must be positive and finite, got inf"),
    case("sphere-centre-in-4d", lambda: g.Sphere((0.0, 0.0, 0.0, 0.0), 1.0), "centre must be 2 or 3 finite numbers"),
    case("sphere-boolean-radius", lambda: g.Sphere((0.0, 0.0), True), "radius must be positive and finite, got True"),
    case("cylinder-axis-3", lambda: g.Cylinder((0.0, 0.0, 0.0), 1.0, 1.0, axis=3),
         "axis must be 0, 1 or 2 (an integer), got 3"),
    case("cylinder-axis-by-name", lambda: g.Cylinder((0.0, 0.0, 0.0), 1.0, 1.0, axis="y"),
         "axis must be 0, 1 or 2 (an integer), got 'y'"),
    case("cylinder-axis-a-float", lambda: g.Cylinder((0.0, 0.0, 0.0), 1.0, 1.0, axis=1.0),
         "axis must be 0, 1 or 2 (an integer), got 1.0"),
    case("cylinder-axis-a-boolean", lambda: g.Cylinder((0.0, 0.0, 0.0), 1.0, 1.0, axis=True),
         "axis must be 0, 1 or 2 (an integer), got True"),
    case("cylinder-base-in-2d", lambda: g.Cylinder((0.0, 0.0), 1.0, 1.0), "base must have 3 components, got 2"),
    case("cylinder-negative-height", lambda: g.Cylinder((0.0, 0.0, 0.0), 1.0, -1.0),
         "height must be positive and finite, got -1.0"),
    case("capsule-ends-of-two-dimensions", lambda: g.Capsule((0.0, 0.0), (1.0, 1.0, 1.0), 0.1),
         "b must have 2 components, got 3"),
    case("capsule-zero-radius", lambda: g.Capsule((0.0, 0.0), (1.0, 0.0), 0.0),
         "radius must be positive and finite, got 0.0"),
    case("polygon-of-two-vertices", lambda: g.Polygon([(0.0, 0.0), (1.0, 1.0)]),
         "polygon vertices must be an (n >= 3, 2) array of finite numbers, got shape (2, 2)"),
    case("polygon-in-3d", lambda: g.Polygon([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]),
         "polygon vertices must be an (n >= 3, 2) array of finite numbers, got shape (3, 3)"),
    case("polygon-nan-vertex", lambda: g.Polygon([(0.0, 0.0), (1.0, 0.0), (0.0, math.nan)]),
         "polygon vertices must be an (n >= 3, 2) array of finite numbers, got shape (3, 2)"),
    case("polygon-collinear-vertices", lambda: g.Polygon([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)]),
         "polygon vertices enclose no area"),
    case("polygon-repeated-vertex", lambda: g.Polygon([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0)]),
         "polygon vertex 2, (1, 0) m, repeats vertex 1: consecutive vertices must differ (the last joins the first "
         "without repeating it)"),
    case("polygon-first-vertex-repeated-last", lambda: g.Polygon([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, 0.0)]),
         "polygon vertex 0, (0, 0) m, repeats vertex 3: consecutive vertices must differ"),
    case("polygon-asymmetric-bowtie", lambda: g.Polygon([(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 1.0)]),
         "polygon is self-intersecting: its edge from vertex 0 to 1 meets its edge from vertex 2 to 3"),
    case("polygon-symmetric-bowtie", lambda: g.Polygon([(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]),
         "polygon is self-intersecting: its edge from vertex 0 to 1 meets its edge from vertex 2 to 3"),
    case("polygon-touching-itself-at-a-vertex",
         lambda: g.Polygon([(0.0, 0.0), (2.0, 0.0), (1.0, 1.0), (2.0, 2.0), (0.0, 2.0), (1.0, 1.0)]),
         "polygon is self-intersecting: its edge from vertex 1 to 2 meets its edge from vertex 4 to 5"),
    case("mesh-points-in-2d", lambda: g.TriangleMesh(CUBE_POINTS[:, :2], CUBE_FACES),
         "mesh points must be an (n, 3) array of finite numbers, got shape (8, 2)"),
    case("mesh-nan-point", lambda: g.TriangleMesh(np.where(CUBE_POINTS == 1.0, math.nan, CUBE_POINTS), CUBE_FACES),
         "mesh points must be an (n, 3) array of finite numbers, got shape (8, 3)"),
    case("mesh-face-index-past-the-points",
         lambda: g.TriangleMesh(CUBE_POINTS, np.where(CUBE_FACES == 7, 8, CUBE_FACES)),
         "mesh faces must index the 8 points and form a closed surface (>= 4 faces)"),
    case("mesh-negative-face-index", lambda: g.TriangleMesh(CUBE_POINTS, np.where(CUBE_FACES == 7, -1, CUBE_FACES)),
         "mesh faces must index the 8 points and form a closed surface (>= 4 faces)"),
    case("mesh-of-three-faces", lambda: g.TriangleMesh(CUBE_POINTS, CUBE_FACES[:3]),
         "mesh faces must index the 8 points and form a closed surface (>= 4 faces)"),
    case("mesh-closed-but-flat", lambda: g.TriangleMesh(FLAT_POINTS, TETRAHEDRON), "mesh encloses no volume"),
    case("mesh-fractional-face-index", lambda: g.TriangleMesh(CUBE_POINTS, CUBE_FACES + 0.5),
         "mesh faces must be integer vertex indices, got 0.5"),
    case("mesh-flat-faces-not-a-multiple-of-three", lambda: g.TriangleMesh(CUBE_POINTS, CUBE_FACES.ravel()[:-1]),
         "mesh faces must be an (m, 3) array or a flat array of 3m vertex indices, got shape (35,)"),
    case("mesh-faces-of-four-columns", lambda: g.TriangleMesh(CUBE_POINTS, CUBE_FACES.reshape(9, 4)),
         "mesh faces must be an (m, 3) array or a flat array of 3m vertex indices, got shape (9, 4)"),
    case("transform-mirror-in-2d", lambda: g.Transformed(SQUARE, rotation=np.diag([1.0, -1.0])),
         "rotation must be a proper 2 x 2 rotation matrix"),
    case("transform-determinant-minus-one-in-3d", lambda: g.Transformed(CUBE, rotation=-np.eye(3)),
         "rotation must be a proper 3 x 3 rotation matrix"),
    case("transform-non-uniform-scale-in-the-rotation", lambda: g.Transformed(SQUARE, rotation=np.diag([1.0, 2.0])),
         "rotation must be a proper 2 x 2 rotation matrix"),
    case("transform-shear", lambda: g.Transformed(SQUARE, rotation=np.array([[1.0, 0.5], [0.0, 1.0]])),
         "rotation must be a proper 2 x 2 rotation matrix"),
    case("transform-3x3-rotation-of-a-2d-shape", lambda: g.Transformed(SQUARE, rotation=np.eye(3)),
         "rotation must be a proper 2 x 2 rotation matrix"),
    case("transform-zero-scale", lambda: g.Transformed(SQUARE, scale=0.0),
         "scale must be positive and finite, got 0.0"),
    case("transform-negative-scale", lambda: g.Transformed(SQUARE, scale=-1.0),
         "scale must be positive and finite, got -1.0"),
    case("transform-3d-translation-of-a-2d-shape", lambda: g.Transformed(SQUARE, translation=(1.0, 2.0, 3.0)),
         "translation must have 2 components, got 3"),
    case("transform-scale-per-axis", lambda: g.Transformed(SQUARE, scale=(1.0, 2.0)),
         "scale must be one positive number (a Transformed scales uniformly), got (1.0, 2.0)"),
    case("transform-of-a-name", lambda: g.Transformed("box"), "shape must be a wsph.geometry shape, got str",
         TypeError),
    case("signed-distance-of-a-flat-point", lambda: SQUARE.signed_distance([0.5, 0.5]),
         "points must have shape (n, 2), got (2,)"),
    case("signed-distance-of-3d-points-to-a-2d-shape", lambda: SQUARE.signed_distance(np.zeros((4, 3))),
         "points must have shape (n, 2), got (4, 3)"),
    case("wall-points-unknown-role", lambda: g.wall_points(SQUARE, "wall", 0.05, 2),
         "role must be 'container' or 'obstacle', got 'wall'"),
    case("wall-points-zero-spacing", lambda: g.wall_points(SQUARE, "container", 0.0, 2),
         "dx must be positive and finite, got 0.0"),
    case("wall-points-negative-spacing", lambda: g.wall_points(SQUARE, "obstacle", -0.05, 2),
         "dx must be positive and finite, got -0.05"),
    case("wall-points-no-layers", lambda: g.wall_points(SQUARE, "container", 0.05, 0),
         "layers must be an integer >= 1, got 0"),
    case("wall-points-fractional-layers", lambda: g.wall_points(SQUARE, "obstacle", 0.05, 2.5),
         "layers must be an integer >= 1, got 2.5"),
    case("ring-points-zero-spacing", lambda: g.ring_points(g.Sphere((0.0, 0.0), 1.0), 0.0, 2),
         "dx must be positive and finite, got 0.0"),
    case("fill-points-nan-spacing", lambda: g.fill_points(SQUARE, math.nan), "dx must be positive and finite, got nan"),
    case("ring-points-no-layers", lambda: g.ring_points(g.Sphere((0.0, 0.0), 1.0), 0.1, 0),
         "layers must be an integer >= 1, got 0"),
    case("ring-points-boolean-layers", lambda: g.ring_points(g.Sphere((0.0, 0.0), 1.0), 0.1, True),
         "layers must be an integer >= 1, got True"),
    case("obstacle-points-fractional-layers-of-a-circle",
         lambda: g.obstacle_points(g.Sphere((0.0, 0.0), 1.0), 0.1, 1.5),
         "layers must be an integer >= 1, got 1.5"),
])
def test_geometry_refuses(make, error, message):
    refuses(make, error, message)


# --- bodies ---------------------------------------------------------------------------------------

def tank_with_block(trajectory=None):
    """A 0.6 m square tank half full at 0.05 m spacing around a fixed (or, with a trajectory, kinematic) block."""
    motion = "fixed" if trajectory is None else "kinematic"
    block = Body("block", g.Box((0.2, 0.35), (0.4, 0.5)), motion, trajectory=trajectory)
    return liquid(g.Box((0.0, 0.0), (0.6, 0.3)), [g.Box((0.0, 0.0), (0.6, 0.6))], 0.05, bodies=[block])


def block_members(state):
    return np.flatnonzero(state.body.numpy() >= 0)


def attach_to_a_state_without_body_arrays():
    _, state = tank_with_block()
    plain = ParticleState(state.x.numpy(), state.v.numpy(), state.m.numpy(), state.rho.numpy(), state.h.numpy(),
                          n_fixed=state.n_fixed, device="cpu")
    state.bodies.attach(plain, [block_members(state)])


def attach(members_of):
    """Attach the tank's block again, with the members ``members_of(state)``."""
    _, state = tank_with_block()
    state.bodies.attach(state, members_of(state))


def attach_two_bodies_sharing_particles():
    _, state = tank_with_block()
    shape = state.bodies.bodies[0].shape
    members = block_members(state)
    Bodies([Body("a", shape), Body("b", shape)], device="cpu").attach(state, [members, members[:1]])


def set_state(dim, **kwargs):
    Bodies([Body("b", SQUARE if dim == 2 else CUBE)], device="cpu").set_state("b", **kwargs)


def two_values_and_an_angle(t):
    return (0.0, 0.0), (0.0, 0.0), 0.0


@pytest.mark.parametrize("make, error, message", [
    case("shape-not-a-shape", lambda: Body("b", (0.0, 0.0)),
         "body 'b': shape must be a wsph.geometry shape, got tuple", TypeError),
    case("velocity-of-three-in-2d", lambda: Body("b", SQUARE, velocity=(1.0, 2.0, 3.0)),
         "velocity must be 2 finite numbers, got (1.0, 2.0, 3.0)"),
    case("velocity-nan", lambda: Body("b", SQUARE, velocity=(0.0, math.nan)),
         "velocity must be 2 finite numbers, got (0.0, nan)"),
    case("angular-velocity-vector-in-2d", lambda: Body("b", SQUARE, angular_velocity=(0.0, 0.0, 1.0)),
         "angular_velocity must be one finite number in 2D, got (0.0, 0.0, 1.0)"),
    case("angular-velocity-number-in-3d", lambda: Body("b", CUBE, angular_velocity=1.0),
         "angular_velocity must be 3 finite numbers, got 1.0"),
    case("inertia-negative-in-2d", lambda: Body("b", SQUARE, "dynamic", density=1.0, inertia=-1.0).properties(),
         "body 'b': inertia must be a positive number (I_zz) in 2D"),
    case("inertia-tensor-in-2d", lambda: Body("b", SQUARE, "dynamic", density=1.0, inertia=np.eye(2)).properties(),
         "body 'b': inertia must be a positive number (I_zz) in 2D"),
    case("inertia-non-symmetric-in-3d",
         lambda: Body("b", CUBE, "dynamic", density=1.0,
                      inertia=[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).properties(),
         "body 'b': inertia must be a symmetric positive-definite 3x3 tensor"),
    case("inertia-not-positive-definite-in-3d",
         lambda: Body("b", CUBE, "dynamic", density=1.0, inertia=np.diag([1.0, 1.0, -1.0])).properties(),
         "body 'b': inertia must be a symmetric positive-definite 3x3 tensor"),
    case("inertia-vector-in-3d", lambda: Body("b", CUBE, "dynamic", density=1.0, inertia=[1.0, 1.0, 1.0]).properties(),
         "body 'b': inertia must be a symmetric positive-definite 3x3 tensor"),
    case("inertia-infinite-in-3d",
         lambda: Body("b", CUBE, "dynamic", density=1.0, inertia=np.diag([math.inf, 1.0, 1.0])).properties(),
         "body 'b': inertia must be a symmetric positive-definite 3x3 tensor of finite numbers"),
    case("dofs-a-string", lambda: Body("b", SQUARE, "dynamic", density=1.0, dofs="xy"),
         "body 'b': dofs must be a tuple of names among x, y, rz (('y',) for one), got 'xy'", TypeError),
    case("dofs-of-a-fixed-body", lambda: Body("b", SQUARE, dofs=("y",)),
         "body 'b': dofs are for a dynamic body, not a fixed one"),
    case("dofs-of-a-kinematic-body", lambda: Body("b", SQUARE, "kinematic", dofs=("x", "rz")),
         "body 'b': dofs are for a dynamic body, not a kinematic one"),
    case("trajectory-not-callable", lambda: Body("paddle", SQUARE, "kinematic", trajectory=((0.0, 0.0), (0.0, 0.0))),
         "body 'paddle': trajectory must be a function of t, got tuple", TypeError),
    case("density-a-boolean", lambda: Body("b", SQUARE, "dynamic", density=True),
         "body 'b': density must be positive, got True"),
    case("inertia-checked-by-the-bodies", lambda: Bodies([Body("b", SQUARE, "dynamic", density=1.0, inertia=0.0)]),
         "body 'b': inertia must be a positive number (I_zz) in 2D"),
    case("mass-properties-of-a-shape-missing-every-sample",
         lambda: mass_properties(g.Polygon([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]), 1.0, samples=1),
         "the body's shape holds no volume at its sampling: no centre of its cells of 1 m (1 across its smallest "
         "extent 1 m) falls inside it"),
    case("mass-properties-of-a-plate-thinner-than-its-cells",
         lambda: Bodies([Body("plate", g.Box((0.0, 0.0, 0.0), (6.0, 6.0, 0.001)))], device="cpu"),
         "the body's shape holds no volume at its sampling: no centre of its cells of 0.00208 m falls inside it "
         "(coarsened from 1.67e-05 m, 60 across its smallest extent 0.001 m, to keep its bounding box to 4,000,000 "
         "cells): the shape must be thicker than a cell, or smaller across"),
    case("bodies-none", lambda: Bodies([]), "bodies: at least one body is needed"),
    case("bodies-of-a-shape", lambda: Bodies([SQUARE]), "bodies[0] must be a wsph.bodies.Body, got Box", TypeError),
    case("bodies-of-one-name", lambda: Bodies([Body("a", SQUARE), Body("a", g.Box((1.0, 1.0), (1.2, 1.2)))]),
         "bodies: names must be distinct, got ['a', 'a']"),
    case("bodies-of-two-dimensions", lambda: Bodies([Body("a", SQUARE), Body("c", CUBE)]),
         "bodies: every body must have the same dimension"),
    case("index-of-an-unknown-name", lambda: Bodies([Body("a", SQUARE)], device="cpu").index("z"),
         "no body called 'z'; the bodies are a", KeyError),
    case("set-state-of-an-unknown-name",
         lambda: Bodies([Body("a", SQUARE), Body("c", g.Box((1.0, 1.0), (1.2, 1.2)))], device="cpu").set_state(
             "z", position=(0.0, 0.0)),
         "no body called 'z'; the bodies are a, c", KeyError),
    case("set-state-position-of-three-in-2d", lambda: set_state(2, position=(0.0, 0.0, 0.0)),
         "position must be 2 finite numbers, got (0.0, 0.0, 0.0)"),
    case("set-state-nan-velocity", lambda: set_state(2, velocity=(0.0, math.nan)),
         "velocity must be 2 finite numbers, got (0.0, nan)"),
    case("set-state-orientation-of-three-in-3d", lambda: set_state(3, orientation=(0.0, 0.0, 1.0)),
         "orientation must be a quaternion (x, y, z, w), got (0.0, 0.0, 1.0)"),
    case("set-state-zero-quaternion", lambda: set_state(3, orientation=(0.0, 0.0, 0.0, 0.0)),
         "orientation must be a quaternion (x, y, z, w), got (0.0, 0.0, 0.0, 0.0)"),
    case("set-state-nan-quaternion", lambda: set_state(3, orientation=(0.0, 0.0, math.nan, 1.0)),
         "orientation must be a quaternion (x, y, z, w), got (0.0, 0.0, nan, 1.0)"),
    case("set-state-nan-angle-in-2d", lambda: set_state(2, orientation=math.nan),
         "orientation must be one finite number in 2D, got nan"),
    case("set-state-infinite-angular-velocity-in-2d", lambda: set_state(2, angular_velocity=math.inf),
         "angular_velocity must be one finite number in 2D, got inf"),
    case("set-state-angular-velocity-vector-in-2d", lambda: set_state(2, angular_velocity=(1.0, 2.0, 3.0)),
         "angular_velocity must be one finite number in 2D, got (1.0, 2.0, 3.0)"),
    case("set-state-angular-velocity-number-in-3d", lambda: set_state(3, angular_velocity=1.0),
         "angular_velocity must be 3 finite numbers, got 1.0"),
    case("attach-to-a-state-without-body-arrays", attach_to_a_state_without_body_arrays,
         "the state has no body arrays: build it with ParticleState.for_config(config, ...) for a configuration "
         "with bodies=True"),
    case("attach-two-member-arrays-to-one-body", lambda: attach(lambda s: [block_members(s), block_members(s)]),
         "members: one index array per body (1), got 2"),
    case("attach-no-particles", lambda: attach(lambda s: [[]]), "body 'block' has no wall particles"),
    case("attach-a-fluid-particle", lambda: attach(lambda s: [[0]]),
         "body 'block': its particles must be fixed ones (indices 72..259)"),
    case("attach-an-index-past-the-state", lambda: attach(lambda s: [[s.n]]),
         "body 'block': its particles must be fixed ones (indices 72..259)"),
    case("attach-particles-shared-by-two-bodies", attach_two_bodies_sharing_particles,
         "body 'b' shares wall particles with body 'a'"),
    case("trajectory-of-three-values",
         lambda: Bodies([Body("paddle", SQUARE, "kinematic", trajectory=two_values_and_an_angle)],
                        device="cpu").follow_trajectories(0.1),
         "body 'paddle': trajectory(t) must return (position, velocity) or (position, velocity, orientation, "
         "angular_velocity)"),
])
def test_bodies_refuse(make, error, message):
    refuses(make, error, message)


# --- the solver's body checks ---------------------------------------------------------------------

def solve_with_bodies_off():
    cfg, state = tank_with_block()
    Solver(dataclasses.replace(cfg, bodies=False), state)


def solve_without_attaching():
    cfg, state = tank_with_block()
    bare = ParticleState.for_config(cfg, state.x.numpy(), state.v.numpy(), state.m.numpy(), state.rho.numpy(),
                                    n_fixed=state.n_fixed, smoothing_lengths=state.h.numpy(), device="cpu")
    Solver(cfg, bare)


def solve_with_two_smoothing_lengths():
    cfg, state = tank_with_block()
    h = state.h.numpy()
    h[0] *= 1.01
    state.h.assign(h)
    Solver(cfg, state)


def solve_with_the_bodies_on_the_gpu():
    cfg, state = tank_with_block()
    Bodies(state.bodies.bodies, device="cuda:0").attach(state, [block_members(state)])
    Solver(cfg, state)


LIQUID = dict(adaptive_h=False, density="continuity")


@pytest.mark.parametrize("make, error, message", [
    case("bodies-without-walls", lambda: SolverConfig(dim=2, eos=eos.tait(1000.0, 20.0), bodies=True, **LIQUID),
         "bodies=True (walls, fixed h) needs walls=True (the rigid bodies (wsph.bodies) cannot work without the "
         "Adami walls (Adami et al. 2012): a body's particles are walls)"),
    case("bodies-with-adaptive-h", lambda: SolverConfig(dim=2, eos=eos.tait(1000.0, 20.0), walls=True, bodies=True),
         "bodies=True (walls, fixed h) cannot go with adaptive_h=True"),
    case("state-with-bodies-configuration-without", solve_with_bodies_off,
         "the state has bodies: the configuration needs bodies=True"),
    case("configuration-with-bodies-state-without", solve_without_attaching,
         "bodies=True needs the state's bodies: attach them with wsph.bodies.Bodies.attach"),
    case("bodies-with-two-smoothing-lengths", solve_with_two_smoothing_lengths,
         "bodies need one smoothing length for every particle (the walls' reactions are summed at the fluid's h), "
         "got h in [0.15, 0.1515] m"),
    case("bodies-on-another-device-than-the-state", solve_with_the_bodies_on_the_gpu,
         "the bodies are on cuda:0, the state on cpu", marks=NO_CUDA),
    case("liquid-body-not-a-body",
         lambda: liquid(g.Box((0.0, 0.0), (0.6, 0.3)), [g.Box((0.0, 0.0), (0.6, 0.6))], 0.05, bodies=[SQUARE]),
         "bodies[0] must be a wsph.bodies.Body, got Box", TypeError),
])
def test_solver_body_requirements(make, error, message):
    refuses(make, error, message)


# --- the liquid helper ----------------------------------------------------------------------------

class Segment(g.Shape):
    """A user's own 1D shape: the segment [0, 1]."""

    dim = 1

    def signed_distance(self, points):
        return np.abs(np.asarray(points, dtype=np.float64)[:, 0] - 0.5) - 0.5

    def bounds(self):
        return np.array([0.0]), np.array([1.0])


WATER, TANK = g.Box((0.0, 0.0), (0.6, 0.3)), g.Box((0.0, 0.0), (0.6, 0.6))


@pytest.mark.parametrize("make, error, message", [
    case("fluid-not-a-shape", lambda: liquid("water", [TANK], 0.05),
         "fluid must be a wsph.geometry shape or wsph.particle_files.FluidPoints, got str", TypeError),
    case("container-not-a-shape", lambda: liquid(WATER, [(0.0, 0.0)], 0.05),
         "containers[0] must be a wsph.geometry shape, got tuple", TypeError),
    case("obstacle-not-a-shape", lambda: liquid(WATER, [TANK], 0.05, obstacles=["rock"]),
         "obstacles[0] must be a wsph.geometry shape, got str", TypeError),
    case("fluid-region-in-1d", lambda: liquid(Segment(), [Segment()], 0.05),
         "the fluid region must be 2D or 3D, got 1D"),
    case("zero-density", lambda: liquid(WATER, [TANK], 0.05, rho0=0.0), "rho0 must be positive, got 0.0"),
    case("gravity-upwards", lambda: liquid(WATER, [TANK], 0.05, g=-9.81), "g must be positive, got -9.81"),
    case("nan-sound-speed-factor", lambda: liquid(WATER, [TANK], 0.05, c0_factor=math.nan),
         "c0_factor must be positive, got nan"),
])
def test_liquid_refuses(make, error, message):
    refuses(make, error, message)


# --- the solver's other settings ------------------------------------------------------------------

def gas_state(cfg, **kwargs):
    """Ten particles of a 1D tube."""
    x = np.zeros((10, 3))
    x[:, 0] = np.arange(10) * 0.1
    return ParticleState.for_config(cfg, x, np.zeros_like(x), np.full(10, 0.1), np.ones(10), device="cpu", **kwargs)


def gas_solver(**kwargs):
    cfg = SolverConfig(dim=1, eos=GAS)
    return Solver(cfg, gas_state(cfg, internal_energy=np.ones(10)), **kwargs)


def liquid_with_energy():
    cfg = SolverConfig(dim=1, eos=eos.tait(1.0, 10.0), adaptive_h=False)
    Solver(cfg, gas_state(cfg, internal_energy=np.ones(10)))


def restore_into_another_h_range():
    solver = gas_solver()
    values, arrays = solver.snapshot()
    solver.restore(dict(values, h_range=[0.1, 0.2, 0.3]), arrays)


@pytest.mark.parametrize("make, error, message", [
    case("beta-a-string", lambda: SolverConfig(dim=1, eos=GAS, beta="x"),
         "beta must be a number in [0.0, 20.0], got 'x'"),
    case("beta-a-boolean", lambda: SolverConfig(dim=1, eos=GAS, beta=True),
         "beta must be a number in [0.0, 20.0], got True"),
    case("sort-every-negative", lambda: SolverConfig(dim=1, eos=GAS, sort_every=-1),
         "sort_every must be an integer >= 0, got -1"),
    case("sort-every-a-boolean", lambda: SolverConfig(dim=1, eos=GAS, sort_every=True),
         "sort_every must be an integer >= 0, got True"),
    case("sort-every-fractional", lambda: SolverConfig(dim=1, eos=GAS, sort_every=2.5),
         "sort_every must be an integer >= 0, got 2.5"),
    case("absorbing-zone-of-no-length", lambda: SolverConfig(dim=1, eos=GAS, absorb_rate=1.0),
         "absorb_start and absorb_end must be finite and differ, got 0.0, 0.0"),
    case("absorbing-zone-without-end", lambda: SolverConfig(dim=1, eos=GAS, absorb_rate=1.0, absorb_end=math.inf),
         "absorb_start and absorb_end must be finite and differ, got 0.0, inf"),
    case("h-range-out-of-order", lambda: gas_solver(h_range=(0.3, 0.2, 0.4)),
         "h_range must be (smallest, median, largest) h, 0 < ... < inf [m], got (0.3, 0.2, 0.4)"),
    case("h-range-from-zero", lambda: gas_solver(h_range=(0.0, 0.2, 0.4)),
         "h_range must be (smallest, median, largest) h, 0 < ... < inf [m], got (0.0, 0.2, 0.4)"),
    case("ghost-flags-of-another-length", lambda: gas_solver(ghosts=np.zeros(3, dtype=bool)),
         "ghosts must be None or one flag per particle (10), got shape (3,)"),
    case("negative-start-time", lambda: gas_solver(time=-1.0), "time must be a finite time >= 0 [s] or None, got -1.0"),
    case("nan-start-time", lambda: gas_solver(time=math.nan), "time must be a finite time >= 0 [s] or None, got nan"),
    case("energy-with-a-barotropic-eos", liquid_with_energy,
         "the state carries internal energy but the EOS has no energy equation"),
    case("adopt-lists-without-lists", lambda: gas_solver().adopt_lists({}),
         "adopt_lists takes full neighbour lists, for a solver that keeps them (fixed h, CPU, no half lists)"),
    case("restore-into-another-h-range", restore_into_another_h_range,
         "restore: the solver must be built with h_range=[0.1, 0.2, 0.3], got"),
    case("state-on-another-device-than-the-solver", lambda: gas_solver(device="cuda:0"),
         "state is on cpu, solver asked for cuda:0", marks=NO_CUDA),
])
def test_solver_refuses(make, error, message):
    refuses(make, error, message)


# --- wave tank ------------------------------------------------------------------------------------

@pytest.mark.parametrize("make, error, message", [
    case("stroke-as-deep-as-the-water", lambda: WaveTank(stroke=0.3),
         "stroke must be below the water depth 0.3 m, got 0.3"),
    case("tank-shorter-than-two-wavelengths", lambda: WaveTank(tank_length=2.0),
         "tank_length must be at least two wavelengths plus the absorbing zone, 4.12 m (wavelength 1.37 m), got 2.0"),
    case("absorbing-zone-too-long-for-the-tank", lambda: WaveTank(absorb_length=3.0),
         "tank_length must be at least two wavelengths plus the absorbing zone, 5.75 m (wavelength 1.37 m), got 5.0"),
    case("too-few-particles", lambda: WaveTank(particles=100), "particles must be an integer >= 500, got 100"),
    case("fractional-particle-count", lambda: WaveTank(particles=3000.0),
         "particles must be an integer >= 500, got 3000.0"),
    case("zero-end-time", lambda: WaveTank(t_end=0.0), "t_end must be positive and finite, got 0.0"),
    case("negative-water-depth", lambda: WaveTank(water_depth=-0.3),
         "water_depth must be positive and finite, got -0.3"),
    case("water-depth-a-string", lambda: WaveTank(water_depth="0.3"),
         "water_depth must be positive and finite, got '0.3'"),
    case("zero-tank-length", lambda: WaveTank(tank_length=0.0), "tank_length must be positive and finite, got 0.0"),
    case("zero-stroke", lambda: WaveTank(stroke=0.0), "stroke must be positive and finite, got 0.0"),
    case("stroke-a-boolean", lambda: WaveTank(stroke=True), "stroke must be positive and finite, got True"),
    case("period-a-boolean", lambda: WaveTank(period=True), "period must be positive and finite, got True"),
    case("nan-period", lambda: WaveTank(period=math.nan), "period must be positive and finite, got nan"),
    case("zero-absorbing-zone", lambda: WaveTank(absorb_length=0.0),
         "absorb_length must be positive and finite, got 0.0"),
    case("zero-water-density", lambda: WaveTank(rho0=0.0), "rho0 must be positive and finite, got 0.0"),
    case("zero-gravity", lambda: WaveTank(g=0.0), "g must be positive and finite, got 0.0"),
    case("infinite-sound-speed-factor", lambda: WaveTank(c0_factor=math.inf),
         "c0_factor must be positive and finite, got inf"),
])
def test_wave_tank_refuses(make, error, message):
    refuses(make, error, message)


# --- scenes' true-or-false options ---------------------------------------------------------------

@pytest.mark.parametrize("make, error, message", [
    case("hydrostatic-gradient-a-string", lambda: Hydrostatic(pressure_normalised="no"),
         "pressure_normalised must be true or false, got 'no'"),
    case("gresho-balsara-a-number", lambda: Gresho(balsara=1), "balsara must be true or false, got 1"),
    case("kelvin-helmholtz-balsara-none", lambda: KelvinHelmholtz(balsara=None),
         "balsara must be true or false, got None"),
    case("taylor-green-laminar-a-string", lambda: TaylorGreen(laminar_normalised="true"),
         "laminar_normalised must be true or false, got 'true'"),
    case("sedov-deposit-inside-the-nearest-particle", lambda: Sedov(particles=900, deposit_width=0.4).build("cpu"),
         "deposit_width must reach past the particle nearest the centre, 0.5 spacings from it, got 0.4"),
    case("buchner-per-height-fractional", lambda: buchner(40.5), "per_height must be an integer >= 10"),
    case("buchner-time-a-string", lambda: buchner(40, t_star="5"), "t_star must be a positive time t sqrt(g/H)"),
    case("buchner-own-tank", lambda: buchner(40, tank=(4.0, 2.0)), "tank is the experiment's"),
])
def test_scene_flags_refuse(make, error, message):
    refuses(make, error, message)


# --- USD scene reader -----------------------------------------------------------------------------

def role(prim, value):
    prim.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set(value)


def stage(tmp_path, *prims, container=True, up="Y", unit=1.0):
    """A stage of a tank (a container cube) and a water cube (the fluid, wsph:spacing 0.05) under /W, then each of
    ``prims`` (a function of the stage that adds one); its path as a string."""
    path = str(tmp_path / "scene.usda")
    s = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(s, up)
    UsdGeom.SetStageMetersPerUnit(s, unit)
    s.SetDefaultPrim(UsdGeom.Xform.Define(s, "/W").GetPrim())
    if container:
        tank = UsdGeom.Cube.Define(s, "/W/Tank")
        tank.GetSizeAttr().Set(1.0)
        tank.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.5, 0.25))
        tank.AddScaleOp().Set(Gf.Vec3f(2.0, 1.0, 0.5))
        role(tank, "container")
    water = UsdGeom.Cube.Define(s, "/W/Water")
    water.GetSizeAttr().Set(0.5)
    water.AddTranslateOp().Set(Gf.Vec3d(0.25, 0.25, 0.25))
    role(water, "fluid")
    water.GetPrim().CreateAttribute("wsph:spacing", Sdf.ValueTypeNames.Double).Set(0.05)
    for add in prims:
        add(s)
    s.GetRootLayer().Save()
    return path


def scaled(kind, scale=(1.0, 1.0, 1.0), name="Part"):
    """An obstacle prim of ``kind`` (Cube, Sphere, Cylinder or Capsule) 0.2 across near the tank's far end,
    scaled by ``scale``."""
    def add(s):
        prim = getattr(UsdGeom, kind).Define(s, f"/W/{name}")
        if kind == "Cube":
            prim.GetSizeAttr().Set(0.2)
        else:
            prim.GetRadiusAttr().Set(0.1)
        if kind in ("Cylinder", "Capsule"):
            prim.GetHeightAttr().Set(0.2)
        prim.AddTranslateOp().Set(Gf.Vec3d(1.5, 0.2, 0.25))
        prim.AddScaleOp().Set(Gf.Vec3f(*scale))
        role(prim, "obstacle")
    return add


def sheared_cube(s):
    cube = UsdGeom.Cube.Define(s, "/W/Part")
    cube.GetSizeAttr().Set(0.2)
    cube.AddTransformOp().Set(Gf.Matrix4d(1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 1.5, 0.2, 0.25, 1))
    role(cube, "obstacle")


def typeless_prim(s):
    s.DefinePrim("/W/Thing").CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set("obstacle")


def xform_prim(s):
    role(UsdGeom.Xform.Define(s, "/W/Group"), "obstacle")


def mesh(flat=False, index_past_the_points=False):
    """A closed box mesh obstacle, flattened onto a plane or with a face index past its 8 points."""
    def add(s):
        points, faces = g.box_mesh((1.4, 0.1, 0.1), (1.6, 0.3, 0.3))
        if flat:
            points[:, 1] = 0.2
        if index_past_the_points:
            faces = np.where(faces == 7, 9, faces)
        rock = UsdGeom.Mesh.Define(s, "/W/Rock")
        rock.GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points.tolist()]))
        rock.GetFaceVertexCountsAttr().Set([3] * len(faces))
        rock.GetFaceVertexIndicesAttr().Set([int(i) for i in faces.ravel()])
        role(rock, "obstacle")
    return add


def written(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def truncated_crate(tmp_path):
    path = tmp_path / "scene.usdc"
    path.write_bytes(b"PXR-USDC")
    return str(path)


@pytest.mark.parametrize("make, error, message", [
    case("missing-file", lambda p: str(p / "nowhere.usda"), "nowhere.usda' does not exist"),
    case("text-file", lambda p: written(p, "notes.txt", "water in a tank"),
         "notes.txt' is not a valid USD stage: Cannot determine file format"),
    case("empty-usda", lambda p: written(p, "empty.usda", ""), "empty.usda' is not a valid USD stage: "),
    case("truncated-usdc", truncated_crate, "scene.usdc' is not a valid USD stage: "),
    case("no-container", lambda p: stage(p, container=False), ": needs a prim with wsph:role = \"container\""),
    case("sphere-scaled-non-uniformly", lambda p: stage(p, scaled("Sphere", (1.0, 2.0, 1.0))),
         "/W/Part: a Sphere takes uniform scaling only, got scales (1, 2, 1)"),
    case("cylinder-scaled-non-uniformly", lambda p: stage(p, scaled("Cylinder", (2.0, 1.0, 1.0))),
         "/W/Part: a Cylinder takes uniform scaling only, got scales (2, 1, 1)"),
    case("capsule-scaled-non-uniformly", lambda p: stage(p, scaled("Capsule", (1.0, 1.0, 3.0))),
         "/W/Part: a Capsule takes uniform scaling only, got scales (1, 1, 3)"),
    case("sphere-scaled-non-uniformly-in-centimetres-z-up",
         lambda p: stage(p, scaled("Sphere", (3.0, 1.0, 1.0)), up="Z", unit=0.01),
         "/W/Part: a Sphere takes uniform scaling only, got scales (3, 1, 1)"),
    case("sphere-mirrored", lambda p: stage(p, scaled("Sphere", (-1.0, -1.0, -1.0))),
         "/W/Part: its transform shears or mirrors the shape"),
    case("cube-mirrored", lambda p: stage(p, scaled("Cube", (-1.0, 1.0, 1.0))),
         "/W/Part: its transform shears or mirrors the shape"),
    case("cube-sheared", lambda p: stage(p, sheared_cube), "/W/Part: its transform shears or mirrors the shape"),
    case("cube-flattened", lambda p: stage(p, scaled("Cube", (1.0, 1.0, 0.0))), "/W/Part: its transform is singular"),
    case("sphere-flattened", lambda p: stage(p, scaled("Sphere", (1.0, 0.0, 1.0))),
         "/W/Part: its transform is singular"),
    case("typeless-prim", lambda p: stage(p, typeless_prim),
         "/W/Thing: wsph:role on a typeless prim; a shape must be a Cube, Sphere, Cylinder, Capsule or Mesh"),
    case("xform-prim", lambda p: stage(p, xform_prim),
         "/W/Group: wsph:role on an Xform; a shape must be a Cube, Sphere, Cylinder, Capsule or Mesh"),
    case("mesh-flat", lambda p: stage(p, mesh(flat=True)), "/W/Rock: mesh encloses no volume"),
    case("mesh-index-past-the-points", lambda p: stage(p, mesh(index_past_the_points=True)),
         "/W/Rock: mesh faces must index the 8 points and form a closed surface (>= 4 faces)"),
])
def test_usd_scene_refuses(tmp_path, make, error, message):
    path = make(tmp_path)
    refuses(lambda: UsdScene(path=path), error, message)


# --- USD stage writer -----------------------------------------------------------------------------

FRAME = dict(positions=np.zeros((4, 3)), velocities=np.zeros((4, 3)), widths=np.ones(4))


def writer(tmp_path, name="w.usda", **kwargs):
    return UsdWriter(tmp_path / name, fps=10, masses=np.ones(4), **kwargs)


def resume_at_another_rate(tmp_path):
    first = writer(tmp_path, frames_per_chunk=2)
    first.write_frame(0.0, **FRAME)
    first.close()
    UsdWriter(tmp_path / "w.usda", fps=20, masses=np.ones(4), frames_per_chunk=2, resume=(1, 0.0))


def locked_folder(tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    check_output_path(folder / "x.usda")


NOT_AS_ROOT = pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root may write to any folder")


@pytest.mark.parametrize("make, error, message", [
    case("frames-per-chunk-zero", lambda p: writer(p, frames_per_chunk=0),
         "frames_per_chunk must be None or an integer >= 1, got 0"),
    case("frames-per-chunk-a-boolean", lambda p: writer(p, frames_per_chunk=True),
         "frames_per_chunk must be None or an integer >= 1, got True"),
    case("resume-without-chunks", lambda p: writer(p, resume=(1, 0.1)),
         "resume needs frames_per_chunk (a stage of chunk layers)"),
    case("resume-a-missing-stage", lambda p: writer(p, frames_per_chunk=2, resume=(1, 0.1)),
         "w.usda is not there to continue"),
    case("resume-at-another-frame-rate", resume_at_another_rate, "w.usda has 10 frames per second, not 20"),
    case("varying-count-without-ids",
         lambda p: UsdWriter(p / "w.usda", 10, None, varying=True).write_frame(0.0, **FRAME),
         "/World/fluid: its count varies: pass ids= and masses= with every frame"),
    case("varying-count-masses-of-another-length",
         lambda p: UsdWriter(p / "w.usda", 10, None, varying=True).write_frame(0.0, **FRAME, ids=np.arange(4),
                                                                                 masses=np.ones(3)),
         "ids and masses must have shape (4,), got (4,), (3,)"),
    case("fields-other-than-declared",
         lambda p: writer(p, fields=["density"]).write_frame(0.0, **FRAME, fields={"pressure": np.ones(4)}),
         "fields must be exactly ['density'], got ['pressure']"),
    case("frame-without-the-boundary", lambda p: writer(p, boundary_masses=np.ones(2)).write_frame(0.0, **FRAME),
         "this stage has a boundary prim: pass boundary=... with every frame"),
    case("frame-without-the-probes", lambda p: writer(p, probes=["p"]).write_frame(0.0, **FRAME),
         "this stage has a probes prim: pass probes=(positions, readings) with every frame"),
    case("frame-without-the-bodies",
         lambda p: writer(p, bodies={"b": (np.zeros((2, 3)), np.ones(2))}).write_frame(0.0, **FRAME),
         "this stage has the bodies ['b']: pass bodies=... for each, every frame"),
    case("frame-with-other-bodies",
         lambda p: writer(p, bodies={"b": (np.zeros((2, 3)), np.ones(2))}).write_frame(
             0.0, **FRAME, bodies={"c": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))}),
         "this stage has the bodies ['b']: pass bodies=... for each, every frame"),
    case("flatten-an-open-writer", lambda p: writer(p).flatten(), "flatten() needs a closed writer: call close() first",
         RuntimeError),
    case("output-folder-not-writable", locked_folder, "locked' is not writable", marks=NOT_AS_ROOT),
])
def test_usd_writer_refuses(tmp_path, make, error, message):
    refuses(make, error, message, tmp_path)
