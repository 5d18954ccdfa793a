"""The force pass: one fused loop over each fluid particle's neighbours that calls every pair term the key
turns on (:mod:`wsph.terms`) and writes the rates (dv/dt, du/dt, drho/dt, grad C) and the stable time step.

Momentum ``dv_a/dt = g - sum_b m_b [A_a F_ab(h_a) + A_b F_ab(h_b)] r_ab/|r_ab| + laminar``, with
``A = (P + q)/(Omega rho^2)`` and the viscous pressures q (or the seed's difference form); energy
``du_a/dt = sum_b m_b A_a F_ab(h_a) w + conductivity`` (Price 2012, JCP 231, 759). With adaptive h the pairs
that interact are those with ``r < max(H_a, H_b)`` and ``r < s min(H_a, H_b)`` (s the search factor): a set
symmetric in a and b, so momentum and energy stay conserved to round-off while each particle queries ``s H_a``.

Neighbours come from the grid (mode ``GRID``), or, with ``key.neighbour_list``, mode ``RECORD`` queries the grid
out to ``(1 + skin) H`` and records those pairs in a Verlet list while it computes the forces of the pairs within
H, and mode ``LISTED`` loops over the list; each mode is a kernel of its own. A list stays valid while no
particle has moved more than ``skin H / 2`` since it was recorded (the solver checks before each pass); it
visits about 1.4 entries per neighbour where the grid scan inspects 6.4 candidates in 3D.

With half lists (``key.half_list``) the ``LISTED`` kernel evaluates each near pair once and adds its reaction to
the other particle: the same pair terms with the roles turned (``r_ba = -r_ab``, ``v_ba . r_ba = w``), so the
rates are the gather's up to the order of the additions, by chunks in two phases (:mod:`.pairs`); the even chunks
clear the accumulators first, and ``force_finish`` adds gravity and sets the time step once both phases have run.

The optional pair terms are those of the :data:`wsph.terms.OPTIONS` rows that are on (their
:class:`~wsph.terms.PairTerm`), added in the table's order after the pressure gradient and the artificial
viscosity.
"""

from __future__ import annotations

import warp as wp

from .. import terms
from ..state import ParticleArrays
from ..terms import (
    balsara,
    courant_dt,
    delta_sph_coefficient,
    force_dt,
    full_support_factor,
    full_support_normalised,
    kernel_moment,
    moment_factor,
    moment_normalised,
    momentum_pair,
    pair_signal_velocity,
    viscous_dt,
    viscous_pressures,
)
from .key import GRID, LISTED, ROWS, Spec, SphParams
from .pairs import Pair, PairPass, create_pair_kernel

__all__ = ["create_force", "create_force_finish", "create_list_record", "force_terms", "Particle", "PairData",
           "Rates"]


@wp.struct
class Particle:
    """One particle as the force pass's pair terms read it (fields a key does not use are 0).

    Attributes:
        x, v: position [m] and the predicted velocity [m/s].
        m: mass [kg].
        h, inv_h, big_h, ell: h [m], 1/h, the support radius H [m] and H/2.
        rho, inv_rho: the density the pass sees [kg/m^d] and its inverse.
        inv_orho2: ``1/(Omega rho^2)``.
        p, pa: pressure [Pa] and ``(P + P_0)/(Omega rho^2)`` with ``P_0`` the pass's reference (the background
            pressure; the bodies' pass: measured from ``force_reference_pressure``).
        c: sound speed [m/s].
        omega: the grad-h factor Omega.
        alpha: its artificial viscosity coefficient (switched, limited).
        u: internal energy [J/kg] (energy).
        v_shift: shifting velocity [m/s] (shifting in the continuity equation).
        grad_rho: renormalised density gradient [kg/m^(d+1)] (renormalised delta-SPH).
        v_wall: a wall's mirrored velocity [m/s] (no-slip).
        rho_h: ``rho0 / c^2`` [kg s^2/m^(d+2)], the hydrostatic density gradient per unit of g.
        diffusion: delta-SPH's coefficient ``delta H/2 c0`` [m^2/s].
        scale: the pressure and laminar pair sums' factors (bodies).
        fluid: an active particle (not a wall).
    """

    x: wp.vec3
    v: wp.vec3
    m: float
    h: float
    inv_h: float
    big_h: float
    ell: float
    rho: float
    inv_rho: float
    inv_orho2: float
    p: float
    pa: float
    c: float
    omega: float
    alpha: float
    u: float
    v_shift: wp.vec3
    grad_rho: wp.vec3
    v_wall: wp.vec3
    rho_h: float
    diffusion: float
    scale: wp.vec2
    fluid: bool


@wp.struct
class PairData:
    """What the pair terms need of both sides, computed once per pair (and turned for the other side).

    Attributes:
        vij: ``v_a - v_b`` [m/s].
        w: ``v_ab . r_ab / |r_ab|`` [m/s].
        w_drift: the same at the velocities the particles drift at (with shifting, ``v + v_shift``).
        vis_v: the viscous velocity difference [m/s] (a no-slip wall's mirrored velocity).
        viscous: the viscous terms act (between fluid particles, and with no-slip walls).
        q: the viscous pressures ``(q_a, q_b)`` [Pa].
    """

    vij: wp.vec3
    w: float
    w_drift: float
    vis_v: wp.vec3
    viscous: bool
    q: wp.vec2


@wp.struct
class Rates:
    """One particle's pair sums.

    Attributes:
        a: the pressure (and artificial viscosity) part of dv/dt [m/s^2].
        visc: the laminar part [m/s^2].
        shift: ``(v_shift . grad) v`` [m/s^2] (shifting in the momentum equation).
        du: du/dt [W/kg].
        drho: drho/dt [kg/(m^d s)].
        grad_c: the concentration gradient [1/m] (shifting).
        moment: the kernel moment M_a (moment normalisation) [-].
        v_sig: the largest signal velocity [m/s].
    """

    a: wp.vec3
    visc: wp.vec3
    shift: wp.vec3
    du: float
    drho: float
    grad_c: wp.vec3
    moment: float
    v_sig: float


def _with_term(pair, rate: str, term):
    """``pair`` followed by ``term``, whose value is added to the sum ``rate`` (:data:`wsph.terms.RATES`)."""

    @wp.func(inline=True)
    def paired(params: SphParams, state: ParticleArrays, a: Particle, b: Particle, g: Pair, d: PairData,
               s: Rates) -> Rates:
        s = pair(params, state, a, b, g, d, s)
        value = term(params, a, b, g, d)
        if wp.static(rate == "a"):
            s.a = s.a + value
        elif wp.static(rate == "visc"):
            s.visc = s.visc + value
        elif wp.static(rate == "shift"):
            s.shift = s.shift + value
        elif wp.static(rate == "du"):
            s.du = s.du + value
        elif wp.static(rate == "drho"):
            s.drho = s.drho + value
        else:
            s.grad_c = s.grad_c + value
        return s

    return paired


def force_terms(spec: Spec, reference):
    """The force pass's funcs for ``spec``: ``(particle, data, turn, pair, zero)``, with the particles' pressures
    measured from ``reference(params)`` [Pa]. ``pair(params, state, a, b, g, d, s)`` adds the pressure gradient
    and artificial viscosity (``momentum_pair``), the signal velocity and every pair term of the options the key
    turns on (their :class:`~wsph.terms.PairTerm` rows, in the table's order) to a's sums; the same func with the
    roles turned (``b, a, turned(g), turn(d)``) gives b's."""
    key = spec.key

    @wp.func(inline=True)
    def particle(params: SphParams, state: ParticleArrays, k: int) -> Particle:
        s = Particle()
        s.x = state.x[k]
        s.v = state.v_pred[k]
        s.m = state.m[k]
        h = state.h[k]
        s.h = h
        s.inv_h = 1.0 / h
        big_h = params.support * h
        s.big_h = big_h
        ell = 0.5 * big_h
        s.ell = ell
        rho = float(0.0)
        if wp.static(key.continuity):  # predicted to the end of the step, as v_pred and u_pred
            rho = state.rho_pred[k]
        else:
            rho = state.rho[k]
        s.rho = rho
        inv_rho = 1.0 / rho
        s.inv_rho = inv_rho
        inv_orho2 = inv_rho * inv_rho
        if wp.static(key.adaptive_h):
            inv_orho2 = inv_orho2 / state.omega[k]
        s.inv_orho2 = inv_orho2
        p = state.p[k]
        s.p = p
        s.pa = (p + reference(params)) * inv_orho2
        c = state.c[k]
        s.c = c
        s.omega = state.omega[k]
        alpha = float(params.alpha)
        if wp.static(key.switch):
            alpha = state.alpha[k]
        if wp.static(key.balsara):
            alpha = alpha * balsara(state.div_v[k], state.curl_v[k], c, ell)
        s.alpha = alpha
        if wp.static(key.energy):
            s.u = state.u_pred[k]
        if wp.static(key.shifting_continuity):
            s.v_shift = state.v_shift[k]
        if wp.static(key.diffusion_renormalised):
            s.grad_rho = state.grad_rho[k]
        if wp.static(key.no_slip):
            s.v_wall = state.v_wall[k]
        if wp.static(key.bodies):
            s.scale = state.force_scale[k]
        s.rho_h = params.eos.rho0 / (c * c)
        s.diffusion = delta_sph_coefficient(params.delta, ell, params.eos.c0)
        s.fluid = True
        if wp.static(key.walls):
            s.fluid = k < params.n_active
        return s

    @wp.func(inline=True)
    def data(params: SphParams, a: Particle, b: Particle, g: Pair) -> PairData:
        d = PairData()
        vij = a.v - b.v
        d.vij = vij
        w = wp.dot(vij, g.rhat)
        d.w = w
        w_drift = w  # the velocity the particles drifted at: with shifting, v + v_shift
        if wp.static(key.shifting_continuity):
            w_drift = wp.dot(vij + a.v_shift - b.v_shift, g.rhat)
        d.w_drift = w_drift
        vis_v = vij  # walls count only with no-slip, with their mirrored velocity
        viscous = True
        if wp.static(key.walls):
            if not b.fluid:
                viscous = False
                if wp.static(key.no_slip):
                    viscous = True
                    vis_v = a.v - b.v_wall
        d.vis_v = vis_v
        d.viscous = viscous
        if wp.static(key.viscosity):
            d.q = viscous_pressures(a.alpha, b.alpha, a.c, b.c, a.rho, b.rho, params.beta,
                                    wp.where(viscous, wp.dot(vis_v, g.rhat), 0.0))
        return d

    @wp.func(inline=True)
    def turn(d: PairData) -> PairData:
        t = PairData()
        t.vij = -d.vij
        t.w = d.w
        t.w_drift = d.w_drift
        t.vis_v = -d.vis_v
        t.viscous = d.viscous
        t.q = wp.vec2(d.q[1], d.q[0])
        return t

    @wp.func(inline=True)
    def core(params: SphParams, state: ParticleArrays, a: Particle, b: Particle, g: Pair, d: PairData,
             s: Rates) -> Rates:
        if wp.static(key.laminar_normalised or key.pressure_normalised):  # M_a is summed
            s.moment = s.moment + kernel_moment(b.m, b.inv_rho, g.r, g.f_a)
        if wp.static(key.pressure_difference):  # the seed's (P_b - P_a) / (rho_a rho_b), fixed h
            pa = float(0.0)
            pb = (b.p - a.p) * (a.inv_rho * b.inv_rho)
        else:  # (A_a, A_b) without q
            pa = float(a.pa)
            pb = float(b.pa)
        s.a = s.a - momentum_pair(b.m, pa + d.q[0] * a.inv_orho2, g.f_a, pb + d.q[1] * b.inv_orho2, g.f_b, g.rhat)
        s.v_sig = wp.max(s.v_sig, pair_signal_velocity(a.c, b.c, params.beta, d.w))
        return s

    pair = core
    for o in terms.OPTIONS:  # the pair terms of the options that are on, in the table's order
        if o.pair is not None and getattr(key, o.flag):
            pair = _with_term(pair, o.pair.rate, o.pair.func_for(key))

    @wp.func(inline=True)
    def zero() -> Rates:
        return Rates()

    return particle, data, turn, pair, zero


@wp.func
def background(params: SphParams) -> float:
    """The force pass's pressure reference: the background pressure [Pa] (a tensile remedy), 0 by default."""
    return params.background_pressure


def force_pass(spec: Spec, mode: int) -> PairPass:
    """The force pass of ``spec`` in ``mode`` (with half lists in ``LISTED``, the sums added to the reactions')."""
    key, DIM = spec.key, spec.dim
    half = mode == LISTED and key.half_list
    particle, data, turn, pair, zero = force_terms(spec, background)

    @wp.func(inline=True)
    def radius(params: SphParams, a: Particle) -> float:
        if wp.static(key.adaptive_h):
            return params.search_factor * a.big_h
        return a.big_h

    @wp.func(inline=True)
    def accept(params: SphParams, a: Particle, b: Particle, r2: float, r: float) -> bool:
        return (r <= wp.max(a.big_h, b.big_h)) and (r <= params.search_factor * wp.min(a.big_h, b.big_h))

    @wp.func(inline=True)
    def start(params: SphParams, a: Particle) -> Rates:
        s = Rates()
        s.v_sig = a.c
        return s

    @wp.func(inline=True)
    def accumulate(state: ParticleArrays, k: int, acc: wp.vec3, s: Rates):
        """Adds a sum's acceleration ``acc`` [m/s^2] and its other rates to particle k's."""
        state.a[k] = state.a[k] + acc
        state.v_sig[k] = wp.max(state.v_sig[k], s.v_sig)
        if wp.static(key.energy):
            state.du[k] = state.du[k] + s.du
        if wp.static(key.continuity):
            state.drho[k] = state.drho[k] + s.drho
        if wp.static(key.shifting):
            state.grad_c[k] = state.grad_c[k] + s.grad_c

    @wp.func(inline=True)
    def add(params: SphParams, state: ParticleArrays, k: int, s: Rates):
        accumulate(state, k, s.a + (s.visc + s.shift), s)

    @wp.func(inline=True)
    def clear(params: SphParams, state: ParticleArrays, k: int):
        state.a[k] = wp.vec3(0.0, 0.0, 0.0)
        state.v_sig[k] = 0.0
        if wp.static(key.energy):
            state.du[k] = 0.0
        if wp.static(key.continuity):
            state.drho[k] = 0.0
        if wp.static(key.shifting):
            state.grad_c[k] = wp.vec3(0.0, 0.0, 0.0)

    @wp.func(inline=True)
    def finish(params: SphParams, state: ParticleArrays, i: int, a: Particle, s: Rates):
        if wp.static(key.pressure_normalised):
            pressure = full_support_normalised(s.a, s.moment, DIM)
        else:
            pressure = wp.vec3(s.a)
        if wp.static(key.laminar_normalised):
            visc = moment_normalised(s.visc, s.moment, DIM)
        else:
            visc = wp.vec3(s.visc)
        if wp.static(key.bodies):  # the walls' reactions are scaled as the fluid's sums (wsph.bodies)
            scale = wp.vec2(1.0, 1.0)
            if wp.static(key.pressure_normalised):
                scale[0] = full_support_factor(s.moment, DIM)
            if wp.static(key.laminar_normalised):
                scale[1] = moment_factor(s.moment, DIM)
            state.force_scale[i] = scale
        total = pressure + (visc + s.shift)
        if wp.static(half):  # added to what earlier pairs gave i; force_finish completes the rates
            accumulate(state, i, total, s)
        else:
            if wp.static(key.gravity):
                total = total + params.gravity
            state.a[i] = total
            if wp.static(key.energy):
                state.du[i] = s.du
            if wp.static(key.continuity):
                state.drho[i] = s.drho
            if wp.static(key.shifting):
                state.grad_c[i] = s.grad_c
            if wp.static(spec.backward and key.laminar):  # a taped run's d/d nu (wsph.gradients)
                state.a_laminar[i] = visc
            dt_i = courant_dt(params.courant, a.ell, s.v_sig)
            if wp.static(key.laminar):
                dt_i = viscous_dt(dt_i, a.ell, params.nu)
            state.dt_p[i] = force_dt(dt_i, params.force_factor, a.ell, total)

    return PairPass("force", particle, radius, start, pair, finish, values=("rhat", "f"),
                    accept=accept if key.adaptive_h else None, data=data, turn=turn, add=add, zero=zero, clear=clear)


def create_force(spec: Spec, mode: int = GRID):
    """The force pass's kernel in ``mode``."""
    return create_pair_kernel(spec, mode, force_pass(spec, mode))


def create_list_record(spec: Spec):
    """``list_record``: writes each fluid particle's row of the Verlet list, as the force pass's ``RECORD`` mode
    counted it (every particle within ``(1 + skin) H``; with half lists, not i itself nor j's near pairs)."""
    return create_pair_kernel(spec, ROWS, force_pass(spec, ROWS), name="list_record")


def create_force_finish(spec: Spec):
    """After both phases of a half-list force pass: gravity added, and each particle's stable time step."""
    key = spec.key

    def force_finish(offset: int, params: SphParams, state: ParticleArrays):
        i = wp.tid() + offset
        a = state.a[i]
        if wp.static(key.gravity):
            a += params.gravity
            state.a[i] = a
        ell = 0.5 * params.support * state.h[i]
        dt_i = courant_dt(params.courant, ell, state.v_sig[i])
        if wp.static(key.laminar):
            dt_i = viscous_dt(dt_i, ell, params.nu)
        state.dt_p[i] = force_dt(dt_i, params.force_factor, ell, a)

    return spec.kernel(force_finish, "force_finish")
