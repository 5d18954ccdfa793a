"""The rigid bodies' passes (:mod:`wsph.bodies`): their leapfrog, their walls placed on their pose, and the
fluid's force and torque on them.

Per step, in the solver's kick-drift-kick: ``body_drift`` (one thread a body) half-kicks a dynamic body, drifts
its pose a full step and predicts its velocities to the end of the step, or takes a kinematic body's velocities
as set and differences them into its acceleration; ``place_walls`` (one thread a wall particle) puts every wall
particle of a moving body at ``X + R(q) r`` with velocity ``V + W x R r`` and the acceleration Adami's wall
pressure needs. After the force pass, ``body_force`` (one thread a wall particle of a body) sums the fluid's pair
forces on it — the pair terms of the force pass with the roles turned, scaled by the fluid particle's
``force_scale`` — so each is the exact reaction of what the wall does to the fluid; ``body_sum`` (one thread a
body, over the wall particles in index order, so the result does not depend on the thread count) gives the
force and torque, and a dynamic body's accelerations; ``body_kick`` closes the step.
"""

from __future__ import annotations

import warp as wp

from ..bodies import MOTION_CODE, BodyArrays
from ..neighbours import wrap_into_box
from ..state import ParticleArrays
from ..terms import (
    euler_angular_acceleration,
    momentum_pair,
    morris_laminar,
    rigid_point_acceleration,
    rigid_point_velocity,
    rigid_rotation,
    viscous_pressures,
)
from .key import GRID, LISTED, MODE_NAMES, NeighbourLists, Spec, SphParams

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


def create_body_force(spec: Spec, mode: int = GRID):
    """The fluid's force on each wall particle of a body: ``f_w = -sum_a m_a s_a (dv_a/dt)_w``, the pair terms
    of the force pass (pressure, artificial and laminar viscosity) of fluid particle a with wall w, scaled by a's
    ``force_scale``, with the pressures measured from ``force_reference_pressure`` (0: the exact reaction); the laminar
    terms' part apart too, ``f_shear``. Mode ``GRID`` queries the grid (fluid group), ``LISTED`` loops over the
    wall's list rows (recorded out to ``(1 + skin) H``, so the pairs beyond H are skipped)."""
    key, DWDR_INV, sep = spec.key, spec.dwdr_inv, spec.sep

    def body_force(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        i = wp.tid() + offset
        if state.body[i] < 0:
            return
        rho = state.rho
        if wp.static(key.continuity):  # the density the force pass saw
            rho = state.rho_pred
        x, v_pred, m, h, p, c, v_wall, scale = state.x, state.v_pred, state.m, state.h, state.p, state.c, \
            state.v_wall, state.force_scale
        wall_nbr = lists.wall_nbr
        xi = x[i]
        radius = params.support * state.h[i]
        rhow = rho[i]
        inv_rhow = 1.0 / rhow
        inv_rho2_w = inv_rhow * inv_rhow
        gauge = params.background_pressure - params.force_reference_pressure  # what the pressure is measured from
        pw = (p[i] + gauge) * inv_rho2_w
        f, f_shear = wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)
        listed, base = int(0), int(0)
        if wp.static(mode == LISTED):
            listed = lists.wall_count[i - params.n_active]
            base = lists.wall_start[i - params.n_active]
        query = wp.hash_grid_query(params.grid, xi, radius, 0)  # group 0: the fluid
        j, slot = int(0), int(0)
        while True:
            if wp.static(mode == LISTED):
                if slot >= listed:
                    break
                j = wall_nbr[base + slot]
                slot += 1
            elif not wp.hash_grid_query_next(query, j):
                break
            if j < params.n_active:
                dx = sep(x[j] - xi, params.per)  # r_aw: a = j the fluid particle, as the force pass sees it
                r2 = wp.dot(dx, dx)
                big_ha = params.support * h[j]
                if r2 <= radius * radius and r2 <= big_ha * big_ha and r2 > 0.0:
                    r = wp.sqrt(r2)
                    inv_r = 1.0 / r
                    rhat = dx * inv_r
                    fa = DWDR_INV(r, 1.0 / h[j])
                    rhoa = rho[j]
                    inv_rhoa = 1.0 / rhoa
                    inv_rho2_a = inv_rhoa * inv_rhoa
                    pair = wp.vec2((p[j] + gauge) * inv_rho2_a, pw)  # the symmetric form (bodies need it)
                    vis_v = v_pred[j] - v_pred[i]
                    viscous = False
                    if wp.static(key.no_slip):
                        viscous = True
                        vis_v = v_pred[j] - v_wall[i]
                    q = wp.vec2(0.0, 0.0)
                    if wp.static(key.viscosity):
                        q = viscous_pressures(params.alpha, params.alpha, c[j], c[i], rhoa, rhow, params.beta,
                                              wp.where(viscous, wp.dot(vis_v, rhat), 0.0))
                    s = scale[j]
                    acc = -s[0] * momentum_pair(m[i], pair[0] + q[0] * inv_rho2_a, fa, pair[1] + q[1] * inv_rho2_w,
                                                fa, rhat)
                    if wp.static(key.laminar):
                        if viscous:
                            shear = (s[1] * m[j]) * morris_laminar(m[i], params.nu, rhoa, rhow, inv_rhoa, inv_rhow,
                                                                   fa, inv_r, vis_v)
                            f_shear -= shear
                            f -= shear
                    f -= m[j] * acc
        state.f_wall[i] = f
        state.f_shear[i] = f_shear

    return spec.kernel(body_force, "body_force" + MODE_NAMES[mode])


def create_body_sum(spec: Spec):
    key, sep, DIM = spec.key, spec.sep, spec.key.dim

    def body_sum(params: SphParams, n: int, state: ParticleArrays, bodies: BodyArrays):
        b = wp.tid()
        xb = bodies.position[b]
        f, f_shear = wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)
        t = wp.vec3(0.0, 0.0, 0.0)
        for i in range(params.n_active, n):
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
