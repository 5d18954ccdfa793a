"""The rigid bodies' passes (:mod:`wsph.bodies`): their leapfrog, their walls placed on their pose, and the
fluid's force and torque on them.

Per step, in the solver's kick-drift-kick: ``body_drift`` (one thread a body) half-kicks a dynamic body, drifts
its pose a full step and predicts its velocities to the end of the step, or takes a kinematic body's velocities
as set and differences them into its acceleration; ``place_walls`` (one thread a wall particle) puts every wall
particle of a moving body at ``X + R(q) r`` with velocity ``V + W x R r`` and the acceleration Adami's wall
pressure needs. After the force pass, ``body_force`` (one thread a wall particle of a body) sums the fluid's pair
forces on it — the force pass's own pair terms with the roles turned, scaled by the fluid particle's
``force_scale`` — so each is the exact reaction of what the wall does to the fluid; ``body_sum`` (one thread a
body, over the wall particles ``first .. n - 1`` in index order, so the result does not depend on the thread count;
a run split over ranks sums the whole run's wall particles, gathered in id order) gives the force and torque, and
a dynamic body's accelerations; ``body_kick`` closes the step.
"""

from __future__ import annotations

import warp as wp

from ..bodies import MOTION_CODE, BodyArrays
from ..neighbours import wrap_into_box
from ..state import ParticleArrays
from ..terms import (
    euler_angular_acceleration,
    rigid_point_acceleration,
    rigid_point_velocity,
    rigid_rotation,
)
from .force import Particle, force_terms
from .key import GRID, Spec, SphParams
from .pairs import WALL_ROWS, Pair, PairPass, create_pair_kernel, support_radius, turned

__all__ = ["create_body_drift", "create_place_walls", "create_body_force", "create_body_sum", "create_body_kick"]

FIXED, KINEMATIC, DYNAMIC = MOTION_CODE["fixed"], MOTION_CODE["kinematic"], MOTION_CODE["dynamic"]


def create_body_drift(spec: Spec):
    key = spec.key

    def body_drift(params: SphParams, dt: float, bodies: BodyArrays):
        b = wp.tid()
        motion = bodies.motion[b]
        if motion == DYNAMIC:
            v = bodies.velocity[b] + (0.5 * dt) * bodies.acceleration[b]
            w = bodies.angular_velocity[b] + (0.5 * dt) * bodies.angular_acceleration[b]
            bodies.velocity[b] = v
            bodies.angular_velocity[b] = w
            xb = bodies.position[b] + dt * v
            if wp.static(key.periodic):
                xb = wrap_into_box(xb, params.box_lo, params.per)
            bodies.position[b] = xb
            bodies.orientation[b] = rigid_rotation(bodies.orientation[b], w, dt)
            bodies.velocity_pred[b] = v + (0.5 * dt) * bodies.acceleration[b]
            bodies.angular_velocity_pred[b] = w + (0.5 * dt) * bodies.angular_acceleration[b]
        elif motion == KINEMATIC:  # the pipeline set the pose and velocities at the end of the step
            bodies.acceleration[b] = (bodies.velocity[b] - bodies.velocity_pred[b]) / dt
            bodies.angular_acceleration[b] = (bodies.angular_velocity[b] - bodies.angular_velocity_pred[b]) / dt
            bodies.velocity_pred[b] = bodies.velocity[b]
            bodies.angular_velocity_pred[b] = bodies.angular_velocity[b]

    return spec.kernel(body_drift, "body_drift")


def create_place_walls(spec: Spec):
    key = spec.key

    def place_walls(offset: int, params: SphParams, state: ParticleArrays, bodies: BodyArrays):
        i = wp.tid() + offset
        b = state.body[i]
        if b < 0:
            return
        if bodies.motion[b] == FIXED:
            return
        r = wp.quat_rotate(bodies.orientation[b], state.x_body[i])
        xi = bodies.position[b] + r
        if wp.static(key.periodic):
            xi = wrap_into_box(xi, params.box_lo, params.per)
        w = bodies.angular_velocity_pred[b]
        vi = rigid_point_velocity(bodies.velocity_pred[b], w, r)
        state.x[i] = xi
        state.v[i] = vi
        state.v_pred[i] = vi
        state.a[i] = rigid_point_acceleration(bodies.acceleration[b], bodies.angular_acceleration[b], w, r)

    return spec.kernel(place_walls, "place_walls")


@wp.struct
class WallForce:
    """The fluid's force on one wall particle [N] and its laminar (shear) part."""

    f: wp.vec3
    f_shear: wp.vec3


@wp.func
def gauge(params: SphParams) -> float:
    """The bodies' pressure reference: the force pass's background pressure less ``force_reference_pressure``
    [Pa] (0 with neither: the exact reaction)."""
    return params.background_pressure - params.force_reference_pressure


def create_body_force(spec: Spec, mode: int = GRID):
    """The fluid's force on each wall particle of a body: ``f_w = -sum_a m_a s_a (dv_a/dt)_w``, the force pass's
    pair terms (:func:`.force.force_terms`: pressure, artificial and laminar viscosity) of fluid particle a with
    wall w, scaled by a's ``force_scale``, with the pressures measured from ``force_reference_pressure``; the
    laminar terms' part apart too, ``f_shear``. Mode ``GRID`` queries the grid (fluid group), ``LISTED`` loops over
    the wall's list rows."""
    key = spec.key
    particle, data, _, fluid_pair, zero = force_terms(spec, gauge)

    @wp.func(inline=True)
    def in_support(params: SphParams, w: Particle, a: Particle, r2: float, r: float) -> bool:
        return r2 <= a.big_h * a.big_h  # and in the fluid particle's

    @wp.func(inline=True)
    def of_body(params: SphParams, state: ParticleArrays, i: int) -> bool:
        return state.body[i] >= 0

    @wp.func(inline=True)
    def start(params: SphParams, w: Particle) -> WallForce:
        return WallForce()

    @wp.func(inline=True)
    def pair(params: SphParams, state: ParticleArrays, w: Particle, a: Particle, g: Pair, none: int,
             s: WallForce) -> WallForce:
        t = turned(g)  # the pair as the force pass sees it: the fluid particle a first
        d = data(params, a, w, t)
        rates = fluid_pair(params, state, a, w, t, d, zero())
        acc = a.scale[0] * rates.a
        if wp.static(key.laminar):
            if d.viscous:
                shear = (a.scale[1] * a.m) * rates.visc
                s.f_shear = s.f_shear - shear
                s.f = s.f - shear
        s.f = s.f - a.m * acc
        return s

    @wp.func(inline=True)
    def finish(params: SphParams, state: ParticleArrays, i: int, w: Particle, s: WallForce):
        state.f_wall[i] = s.f
        state.f_shear[i] = s.f_shear

    return create_pair_kernel(spec, mode, PairPass(
        "body_force", particle, support_radius, start, pair, finish, values=("rhat", "f_b_inv"), rows=WALL_ROWS,
        fluid_group=True, active_only=True, accept=in_support, only=of_body))


def create_body_sum(spec: Spec):
    key, sep, DIM = spec.key, spec.sep, spec.key.dim

    def body_sum(params: SphParams, first: int, n: int, state: ParticleArrays, bodies: BodyArrays):
        b = wp.tid()
        xb = bodies.position[b]
        f, f_shear = wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)
        t = wp.vec3(0.0, 0.0, 0.0)
        for i in range(first, n):
            if state.body[i] == b:
                fw = state.f_wall[i]
                f += fw
                f_shear += state.f_shear[i]
                t += wp.cross(sep(state.x[i] - xb, params.per), fw)
        bodies.force[b] = f
        bodies.shear_force[b] = f_shear
        bodies.torque[b] = t
        if bodies.motion[b] == DYNAMIC:
            a = f / bodies.mass[b]
            if wp.static(key.gravity):
                a += params.gravity
            bodies.acceleration[b] = wp.cw_mul(bodies.linear_free[b], a)
            inertia = bodies.inertia[b]
            alpha = wp.vec3(0.0, 0.0, t[2] / inertia[2, 2])  # 2D: about z, I_zz
            if wp.static(DIM == 3):
                turn = wp.quat_to_matrix(bodies.orientation[b])
                alpha = euler_angular_acceleration(turn * inertia * wp.transpose(turn), t,
                                                   bodies.angular_velocity_pred[b])
            bodies.angular_acceleration[b] = wp.cw_mul(bodies.angular_free[b], alpha)

    return spec.kernel(body_sum, "body_sum")


def create_body_kick(spec: Spec):
    def body_kick(dt: float, bodies: BodyArrays):
        b = wp.tid()
        if bodies.motion[b] == DYNAMIC:
            bodies.velocity[b] = bodies.velocity[b] + (0.5 * dt) * bodies.acceleration[b]
            bodies.angular_velocity[b] = bodies.angular_velocity[b] + (0.5 * dt) * bodies.angular_acceleration[b]

    return spec.kernel(body_kick, "body_kick")
