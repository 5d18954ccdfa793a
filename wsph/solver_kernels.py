"""Warp kernels of the SPH solver, generated once per physics configuration.

:func:`build` specialises every kernel on a :class:`KernelKey` — dimension,
smoothing kernel, EOS, and which terms are on — so a term a scene does not
model is not compiled and costs nothing at run time.  Each kernel only loops
and gathers; the physics lives in :mod:`wsph.terms`, :mod:`wsph.eos` and
:mod:`wsph.kernels`.  Kernels are cached per key for the life of the process
and Warp's kernel cache keeps the compiled code across runs.

Equations (Price 2012, JCP 231, 759; Price et al. 2018, PASA 35, e031):

* density, grad-h:  ``rho_a = sum_b m_b W_ab(h_a)``, ``h_a = eta (m_a/rho_a)^(1/d)``
  solved by Newton-Raphson, ``Omega_a = 1 + h_a/(d rho_a) sum_b m_b dW_ab/dh``;
* momentum:  ``dv_a/dt = g - sum_b m_b [(P_a + q_a)/(Omega_a rho_a^2) grad_a W_ab(h_a)
  + (P_b + q_b)/(Omega_b rho_b^2) grad_a W_ab(h_b)]`` with the viscous pressures q, or with the
  seed's difference form ``(P_b - P_a)/(rho_a rho_b)`` in place of the pressure terms (fixed h);
* energy:  ``du_a/dt = (P_a + q_a)/(Omega_a rho_a^2) sum_b m_b v_ab . grad_a W_ab(h_a)
  + conductivity``, the SPH form of the seed's ``de/dt = -(P/rho) div v`` plus shock heating;
* particle shifting (Lind et al. 2012, JCP 231, 1499), for flows that need regular particles:
  ``dr_a = -A (H/2) U_ref dt grad C_a``, ``grad C_a = sum_b V_b grad_a W_ab``;
* conductivity (Price 2008):  ``sum_b m_b alpha_u v_sig^u (u_a - u_b) 1/2 [F_ab(h_a)/(Omega_a rho_a)
  + F_ab(h_b)/(Omega_b rho_b)]``.

Liquids (weakly compressible SPH, fixed h): density by the seed's continuity
equation ``drho_a/dt = sum_b m_b v_ab . grad_a W_ab`` plus delta-SPH diffusion
(Molteni & Colagrossi 2009) ``delta (H/2) c0 sum_b V_b 2 (rho_a - rho_b - rho^H_ab) F_ab / r_ab``
with the hydrostatic part ``rho^H_ab = rho^H_a - rho^H_b = rho0 g . r_ab / c_a^2`` removed
(Fourtakas et al. 2019);
laminar viscosity (Morris, Fox & Zhu 1997)
``sum_b m_b nu (rho_a + rho_b)/(rho_a rho_b) F_ab / r_ab v_ab`` (every wsph kernel has dW/dr ~ r at the
origin, so F/r is bounded and needs none of the usual ``0.01 h^2`` regulariser, which weakened the nearest
pairs by 2%), optionally divided by the discrete moment ``-(1/d) sum_b V_b r_ab F_ab``; and wall
particles whose pressure is extrapolated from the fluid (Adami, Hu & Adams 2012, eq. 27)
``p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf``, clamped at 0, with
density from the inverse EOS and, for no-slip, velocity ``2 v_w - sum_f v_f W_wf / sum_f W_wf``.

With adaptive h the pairs that interact are those with ``r < max(H_a, H_b)``
and ``r < s min(H_a, H_b)`` (H the support radius, s the search factor): a set
symmetric in a and b, so momentum and energy stay conserved to round-off while
each particle queries only ``s H_a``.

With fixed h on the CPU (``KernelKey.neighbour_list``) the force pass runs in one
of three modes (``SphParams.list_mode``): 0 queries the grid; 1 queries it out to
``(1 + skin) H`` and records those pairs in a Verlet list (Verlet 1967; Allen &
Tildesley, ch. 5.3) while it computes the forces of the pairs within H; 2 loops
over the list.  A list stays valid while no particle has moved more than
``skin H / 2`` since it was recorded (the solver checks this before each pass),
and the wall pass skips the wall particles that had no fluid within
``(1 + skin) H``.  A list pass visits about 1.4 entries per neighbour instead of
the grid scan's 6.4 candidates in 3D.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import warp as wp

from . import eos as _eos
from . import kernels as _kernels
from .neighbors import Periodicity, separation
from .terms import (
    balsara,
    conductivity_signal_velocity,
    dw_dh,
    morris_monaghan_alpha,
    viscous_pressure,
    viscous_signal_velocity,
)

MAX_H_ITERATIONS = 30


@wp.struct
class SphParams:
    """Run-time constants of the solver kernels (see :class:`wsph.solver.SolverConfig`)."""

    grid: wp.uint64
    per: Periodicity
    box_lo: wp.vec3
    n_active: int
    support: float  # support radius / h
    h_factor: float  # h = h_factor (m/rho)^(1/d)
    search: float  # search factor s >= 1 (adaptive h)
    h_tol: float
    h_max: float  # largest h a periodic box allows (queries must not wrap onto themselves)
    alpha: float
    beta: float
    alpha_min: float
    alpha_max: float
    alpha_u: float
    delta: float  # delta-SPH coefficient
    nu: float  # kinematic viscosity [m^2/s] (laminar)
    damping: float  # velocity damping rate [1/s] of a settling phase (0 after it)
    p_background: float  # background pressure [Pa] added in the momentum equation (tensile remedy)
    shift: float  # particle shifting: A U_ref [m/s] in dr = -A (H/2) U_ref dt grad C (Lind et al. 2012)
    list_mode: int  # neighbour list: 0 query the grid, 1 query it and record the list, 2 loop over the list
    list_cap: int  # list slots per particle
    list_reach: float  # recorded pairs: r <= list_reach H_a (1 + skin)
    courant: float
    force_factor: float
    gravity: wp.vec3
    eos: _eos.EosParams


@dataclass(frozen=True)
class KernelKey:
    """Everything that changes the generated code."""

    dim: int
    kernel: str
    eos: str
    energy: bool
    viscosity: bool
    switch: bool
    balsara: bool
    conductivity: bool
    gravity: bool
    periodic: bool
    adaptive_h: bool
    continuity: bool = False
    density_diffusion: bool = False
    laminar: bool = False
    walls: bool = False
    no_slip: bool = False
    damping: bool = False
    shifting: bool = False
    neighbour_list: bool = False
    pressure_difference: bool = False
    laminar_normalised: bool = False


@lru_cache(maxsize=None)
def build(key: KernelKey) -> dict:
    """The solver's kernels for ``key``: kick_drift, [density], equation_of_state, [wall_state], force, kick, min_dt,
    health."""
    kernel = _kernels.get(key.kernel)
    W = kernel.w(key.dim)
    DWDR = kernel.dwdr(key.dim)
    DWDR_INV = kernel.dwdr_inv(key.dim)
    sep = separation(key.periodic)
    pressure, sound_speed, density_of = _eos.FUNCTIONS[key.eos]
    DIMF = float(key.dim)
    ENERGY = key.energy
    VISC = key.viscosity
    SWITCH = key.switch
    BALSARA = key.balsara
    COND = key.conductivity and key.energy
    GRAVITY = key.gravity
    PERIODIC = key.periodic
    ADAPTIVE = key.adaptive_h
    NEED_DIV = key.switch or key.balsara
    CONT = key.continuity
    DIFFUSION = key.density_diffusion and key.continuity
    LAMINAR = key.laminar
    WALLS = key.walls
    NO_SLIP = key.walls and key.no_slip
    DAMPING = key.damping
    SHIFTING = key.shifting
    LIST = key.neighbour_list
    PDIFF = key.pressure_difference
    NORMALISED = key.laminar and key.laminar_normalised
    HALF_SUPPORT = 0.5  # Courant length = half the support radius (Price's h for support-2h kernels)

    def kick_drift(
        offset: int,
        p: SphParams,
        dt: float,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        a: wp.array(dtype=wp.vec3),
        v_pred: wp.array(dtype=wp.vec3),
        u: wp.array(dtype=float),
        du: wp.array(dtype=float),
        u_pred: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        drho: wp.array(dtype=float),
        rho_pred: wp.array(dtype=float),
        h: wp.array(dtype=float),
        grad_c: wp.array(dtype=wp.vec3),
    ):
        i = wp.tid() + offset
        vi = v[i]
        if i < p.n_active:
            vi = vi + (0.5 * dt) * a[i]
            v[i] = vi
            v_pred[i] = vi + (0.5 * dt) * a[i]
            if wp.static(ENERGY):
                ui = wp.max(u[i] + 0.5 * dt * du[i], 0.0)
                u[i] = ui
                u_pred[i] = wp.max(ui + 0.5 * dt * du[i], 0.0)
            if wp.static(CONT):
                ri = rho[i] + 0.5 * dt * drho[i]
                rho[i] = ri
                rho_pred[i] = ri + 0.5 * dt * drho[i]
        xi = x[i] + dt * vi
        if wp.static(SHIFTING):
            if i < p.n_active:
                xi = xi - (p.shift * HALF_SUPPORT * p.support * h[i] * dt) * grad_c[i]
        if wp.static(PERIODIC):
            d = xi - p.box_lo
            d = d - wp.cw_mul(p.per.length, wp.vec3(
                wp.floor(d[0] * p.per.inv_length[0]),
                wp.floor(d[1] * p.per.inv_length[1]),
                wp.floor(d[2] * p.per.inv_length[2]),
            ))
            xi = p.box_lo + d
        x[i] = xi

    def density(
        offset: int,
        p: SphParams,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        m: wp.array(dtype=float),
        h: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        omega: wp.array(dtype=float),
        div_v: wp.array(dtype=float),
        curl_v: wp.array(dtype=float),
    ):
        i = wp.tid() + offset
        xi = x[i]
        vi = v[i]
        hi = h[i]
        rho_s = float(0.0)
        drho_dh = float(0.0)
        sum_div = float(0.0)
        sum_curl = wp.vec3(0.0, 0.0, 0.0)
        iterations = int(1)
        if wp.static(ADAPTIVE):
            iterations = MAX_H_ITERATIONS
        for it in range(iterations):
            radius = p.support * hi
            rho_s = float(0.0)
            drho_dh = float(0.0)
            sum_div = float(0.0)
            sum_curl = wp.vec3(0.0, 0.0, 0.0)
            query = wp.hash_grid_query(p.grid, xi, radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):
                dx = sep(xi - x[j], p.per)
                r2 = wp.dot(dx, dx)
                if r2 <= radius * radius:
                    r = wp.sqrt(r2)
                    mj = m[j]
                    wij = W(r, hi)
                    rho_s += mj * wij
                    if wp.static(ADAPTIVE or NEED_DIV):
                        fij = DWDR(r, hi)
                        if wp.static(ADAPTIVE):
                            drho_dh += mj * dw_dh(wij, fij, r, hi, DIMF)
                        if wp.static(NEED_DIV):
                            if r > 0.0:
                                g = dx * (fij / r)
                                vij = vi - v[j]
                                sum_div += mj * wp.dot(vij, g)
                                sum_curl += mj * wp.cross(vij, g)
            if wp.static(ADAPTIVE):
                # Newton-Raphson on f(h) = rho_sum(h) - m (eta/h)^d
                rho_h = m[i] * wp.pow(p.h_factor / hi, DIMF)
                f = rho_s - rho_h
                df = drho_dh + DIMF * rho_h / hi
                # fixed-point value h = eta (m/rho_sum)^(1/d): the fallback when Newton is not safe
                h_new = p.h_factor * wp.pow(m[i] / rho_s, 1.0 / DIMF)
                if df > 0.0:
                    h_newton = hi - f / df
                    if h_newton > 0.7 * hi and h_newton < 1.5 * hi:
                        h_new = h_newton
                h_new = wp.min(h_new, p.h_max)
                if wp.abs(h_new - hi) < p.h_tol * hi:
                    break
                if it < iterations - 1:
                    hi = h_new
        om = float(1.0)
        if wp.static(ADAPTIVE):
            om = 1.0 + hi / (DIMF * rho_s) * drho_dh
            if om < 0.2:
                om = 0.2
        h[i] = hi
        rho[i] = rho_s
        omega[i] = om
        if wp.static(NEED_DIV):
            scale = -1.0 / (om * rho_s)
            div_v[i] = scale * sum_div
            if wp.static(BALSARA):
                curl_v[i] = wp.length(scale * sum_curl)

    def equation_of_state(
        offset: int,
        p: SphParams,
        rho: wp.array(dtype=float),
        u: wp.array(dtype=float),
        pres: wp.array(dtype=float),
        cs: wp.array(dtype=float),
    ):
        i = wp.tid() + offset
        ui = float(0.0)
        if wp.static(ENERGY):
            ui = u[i]
        pi = pressure(rho[i], ui, p.eos)
        pres[i] = pi
        cs[i] = sound_speed(rho[i], ui, pi, p.eos)

    def wall_state(
        offset: int,
        p: SphParams,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        a: wp.array(dtype=wp.vec3),
        h: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        pres: wp.array(dtype=float),
        cs: wp.array(dtype=float),
        v_wall: wp.array(dtype=wp.vec3),
        wall_start: wp.array(dtype=int),
        wall_nbr: wp.array(dtype=int),
        wall_count: wp.array(dtype=int),
    ):
        # one wall particle w = offset + tid (offset >= n_active): gather the fluid around it
        i = wp.tid() + offset
        xi = x[i]
        hi = h[i]
        radius = p.support * hi
        sum_w = float(0.0)
        sum_p = float(0.0)
        sum_rho_r = wp.vec3(0.0, 0.0, 0.0)
        sum_v = wp.vec3(0.0, 0.0, 0.0)
        # with a neighbour list, mode 1 counts the fluid within (1 + skin) H of the wall particle while it
        # gathers (wall_record then lists them), and mode 2 loops over that list (no grid query at all)
        reach = radius
        listed = int(-1)  # -1: query the grid
        base = int(0)
        if wp.static(LIST):
            if p.list_mode == 1:
                reach = p.list_reach * radius
            elif p.list_mode == 2:
                listed = wall_count[i - p.n_active]
                base = wall_start[i - p.n_active]
        query = wp.hash_grid_query(p.grid, xi, reach, 0)  # group 0: the fluid particles only
        j = int(0)
        slot = int(0)
        while True:
            if listed >= 0:
                if slot >= listed:
                    break
                j = wall_nbr[base + slot]
                slot += 1
            elif not wp.hash_grid_query_next(query, j):
                break
            if j < p.n_active:
                dx = sep(xi - x[j], p.per)
                r2 = wp.dot(dx, dx)
                if wp.static(LIST):
                    if listed < 0 and r2 <= reach * reach:
                        slot += 1
                if r2 <= radius * radius:
                    wij = W(wp.sqrt(r2), hi)
                    sum_w += wij
                    sum_p += pres[j] * wij
                    sum_rho_r += rho[j] * wij * dx
                    if wp.static(NO_SLIP):
                        sum_v += wij * v[j]
        pw = float(0.0)
        vw = v[i]
        if sum_w > 0.0:
            pw = wp.max((sum_p + wp.dot(p.gravity - a[i], sum_rho_r)) / sum_w, 0.0)
            if wp.static(NO_SLIP):
                vw = 2.0 * v[i] - sum_v / sum_w
        if wp.static(LIST):
            if p.list_mode == 1:
                wall_count[i - p.n_active] = slot
        pres[i] = pw
        rw = density_of(pw, p.eos)
        rho[i] = rw
        cs[i] = sound_speed(rw, 0.0, pw, p.eos)
        if wp.static(NO_SLIP):
            v_wall[i] = vw

    def force(
        offset: int,
        p: SphParams,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        m: wp.array(dtype=float),
        u: wp.array(dtype=float),
        h: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        omega: wp.array(dtype=float),
        pres: wp.array(dtype=float),
        cs: wp.array(dtype=float),
        alpha: wp.array(dtype=float),
        div_v: wp.array(dtype=float),
        curl_v: wp.array(dtype=float),
        v_wall: wp.array(dtype=wp.vec3),
        acc: wp.array(dtype=wp.vec3),
        du: wp.array(dtype=float),
        drho: wp.array(dtype=float),
        grad_c: wp.array(dtype=wp.vec3),
        nbr: wp.array(dtype=int),
        nbr_count: wp.array(dtype=int),
        dt_p: wp.array(dtype=float),
    ):
        i = wp.tid() + offset
        xi = x[i]
        vi = v[i]
        hi = h[i]
        rhoi = rho[i]
        ci = cs[i]
        big_hi = p.support * hi
        ell = HALF_SUPPORT * big_hi
        inv_hi = 1.0 / hi
        inv_rhoi = 1.0 / rhoi
        inv_orho2_i = inv_rhoi * inv_rhoi / omega[i]  # 1 / (Omega_a rho_a^2)
        pa = (pres[i] + p.p_background) * inv_orho2_i
        # per-particle factors of the pair terms, so that the pair loop multiplies where it would divide
        diffusion_i = 2.0 * p.delta * ell * p.eos.c0
        rho_h_i = p.eos.rho0 / (ci * ci)
        alpha_i = p.alpha
        if wp.static(SWITCH):
            alpha_i = alpha[i]
        if wp.static(BALSARA):
            alpha_i = alpha_i * balsara(div_v[i], curl_v[i], ci, ell)
        ui = float(0.0)
        if wp.static(ENERGY or COND):
            ui = u[i]
        a_sum = wp.vec3(0.0, 0.0, 0.0)
        du_sum = float(0.0)
        drho_sum = float(0.0)
        gc_sum = wp.vec3(0.0, 0.0, 0.0)
        visc_sum = wp.vec3(0.0, 0.0, 0.0)
        moment = float(0.0)
        v_sig_max = ci
        radius = big_hi
        if wp.static(ADAPTIVE):
            radius = p.search * big_hi
        # the neighbours come from the grid, or from a list recorded by an earlier grid pass (Verlet list:
        # every pair within (1 + skin) H, valid while no particle has moved more than skin H / 2)
        reach = radius
        if wp.static(LIST):
            if p.list_mode == 1:
                reach = p.list_reach * radius
        query = wp.hash_grid_query(p.grid, xi, reach)
        j = int(0)
        slot = int(0)
        listed = int(0)
        base = int(0)
        if wp.static(LIST):
            base = i * p.list_cap
            if p.list_mode == 2:
                listed = nbr_count[i]
        while True:
            if wp.static(LIST):
                if p.list_mode == 2:
                    if slot >= listed:
                        break
                    j = nbr[base + slot]
                    slot += 1
                elif not wp.hash_grid_query_next(query, j):
                    break
            elif not wp.hash_grid_query_next(query, j):
                break
            dx = sep(xi - x[j], p.per)
            r2 = wp.dot(dx, dx)
            if wp.static(LIST):
                if p.list_mode == 1 and r2 <= reach * reach:
                    if slot < p.list_cap:
                        nbr[base + slot] = j
                    slot += 1  # counts past the capacity, so the host sees an overflow
            if r2 <= radius * radius and r2 > 0.0:  # cheap rejection first: no sqrt for non-neighbours
                r = wp.sqrt(r2)
                hj = hi
                if wp.static(ADAPTIVE or BALSARA):
                    hj = h[j]
                big_hj = p.support * hj
                inside = True
                if wp.static(ADAPTIVE):
                    inside = (r <= wp.max(big_hi, big_hj)) and (r <= p.search * wp.min(big_hi, big_hj))
                if inside:
                    inv_r = 1.0 / r
                    rhat = dx * inv_r
                    fi = DWDR_INV(r, inv_hi)
                    fj = fi
                    if wp.static(ADAPTIVE):
                        fj = DWDR(r, hj)
                    rhoj = rho[j]
                    inv_rhoj = 1.0 / rhoj
                    inv_orho2_j = inv_rhoj * inv_rhoj
                    if wp.static(ADAPTIVE):
                        inv_orho2_j = inv_orho2_j / omega[j]
                    mj = m[j]
                    vij = vi - v[j]
                    w = wp.dot(vij, rhat)
                    fluid_j = True
                    if wp.static(WALLS):
                        fluid_j = j < p.n_active
                    if wp.static(SHIFTING):
                        gc_sum += (mj * inv_rhoj * fi) * rhat  # grad C = sum_b V_b grad W_ab
                    if wp.static(CONT):
                        drho_sum += mj * w * fi
                        if wp.static(DIFFUSION):
                            if fluid_j:
                                # hydrostatic part rho^H_a - rho^H_b = rho0 g . r_ab / c_a^2 (dP = c^2 drho)
                                rho_h = rho_h_i * wp.dot(p.gravity, dx)
                                drho_sum += diffusion_i * (mj * inv_rhoj) * (rhoi - rhoj - rho_h) * fi * inv_r
                    # viscous velocity difference: walls count only with no-slip, with their mirrored velocity
                    vis_v = vij
                    viscous = True
                    if wp.static(WALLS):
                        if not fluid_j:
                            viscous = False
                            if wp.static(NO_SLIP):
                                viscous = True
                                vis_v = vi - v_wall[j]
                    if wp.static(LAMINAR):
                        if viscous:
                            visc_sum += mj * p.nu * (rhoi + rhoj) * (inv_rhoi * inv_rhoj) * fi * inv_r * vis_v
                        if wp.static(NORMALISED):
                            moment += (mj * inv_rhoj) * r * fi
                    w_visc = wp.dot(vis_v, rhat)
                    if not viscous:
                        w_visc = 0.0
                    qi = float(0.0)
                    qj = float(0.0)
                    if wp.static(VISC):
                        alpha_j = p.alpha
                        if wp.static(SWITCH):
                            alpha_j = alpha[j]
                        if wp.static(BALSARA):
                            alpha_j = alpha_j * balsara(div_v[j], curl_v[j], cs[j], HALF_SUPPORT * big_hj)
                        qi = viscous_pressure(rhoi, viscous_signal_velocity(alpha_i, ci, p.beta, w_visc), w_visc)
                        qj = viscous_pressure(rhoj, viscous_signal_velocity(alpha_j, cs[j], p.beta, w_visc),
                                              w_visc)
                    pair_i = pa
                    pair_j = (pres[j] + p.p_background) * inv_orho2_j
                    if wp.static(PDIFF):  # the seed's difference form (P_b - P_a) / (rho_a rho_b), fixed h
                        pair_i = 0.0
                        pair_j = (pres[j] - pres[i]) * (inv_rhoi * inv_rhoj)
                    ai = pair_i + qi * inv_orho2_i
                    aj = pair_j + qj * inv_orho2_j
                    a_sum -= mj * (ai * fi + aj * fj) * rhat
                    if wp.static(ENERGY):
                        du_sum += mj * ai * fi * w
                        if wp.static(COND):
                            vsu = conductivity_signal_velocity(pres[i], pres[j], rhoi, rhoj)
                            du_sum += mj * p.alpha_u * vsu * (ui - u[j]) * 0.5 * (
                                fi * inv_rhoi / omega[i] + fj * inv_rhoj / omega[j]
                            )
                    v_sig_max = wp.max(v_sig_max, ci + cs[j] + p.beta * wp.max(-w, 0.0))
        if wp.static(NORMALISED):
            if moment < 0.0:  # -(1/d) sum_b V_b r_ab dW/dr = 1 in the continuum
                visc_sum = visc_sum * (-DIMF / moment)
        a_sum += visc_sum
        if wp.static(GRAVITY):
            a_sum += p.gravity
        acc[i] = a_sum
        if wp.static(ENERGY):
            du[i] = du_sum
        if wp.static(CONT):
            drho[i] = drho_sum
        if wp.static(SHIFTING):
            grad_c[i] = gc_sum
        if wp.static(LIST):
            if p.list_mode == 1:
                nbr_count[i] = slot
        dt_i = p.courant * ell / v_sig_max
        if wp.static(LAMINAR):
            dt_i = wp.min(dt_i, 0.125 * ell * ell / p.nu)
        amag = wp.length(a_sum)
        if amag > 0.0:
            dt_i = wp.min(dt_i, p.force_factor * wp.sqrt(ell / amag))
        dt_p[i] = dt_i

    def kick(
        offset: int,
        p: SphParams,
        dt: float,
        v: wp.array(dtype=wp.vec3),
        a: wp.array(dtype=wp.vec3),
        u: wp.array(dtype=float),
        du: wp.array(dtype=float),
        alpha: wp.array(dtype=float),
        h: wp.array(dtype=float),
        cs: wp.array(dtype=float),
        div_v: wp.array(dtype=float),
        rho: wp.array(dtype=float),
        drho: wp.array(dtype=float),
    ):
        i = wp.tid() + offset
        vi = v[i] + (0.5 * dt) * a[i]
        if wp.static(DAMPING):
            vi = vi / (1.0 + dt * p.damping)  # settling phase: implicit velocity damping
        v[i] = vi
        if wp.static(ENERGY):
            u[i] = wp.max(u[i] + 0.5 * dt * du[i], 0.0)
        if wp.static(CONT):
            rho[i] = rho[i] + 0.5 * dt * drho[i]
        if wp.static(SWITCH):
            ell = HALF_SUPPORT * p.support * h[i]
            alpha[i] = morris_monaghan_alpha(alpha[i], div_v[i], cs[i], ell, p.alpha_min, p.alpha_max, dt)

    def health(
        n: int,
        p: SphParams,
        lo: wp.vec3,
        hi: wp.vec3,
        x: wp.array(dtype=wp.vec3),
        v: wp.array(dtype=wp.vec3),
        a: wp.array(dtype=wp.vec3),
        rho: wp.array(dtype=float),
        pres: wp.array(dtype=float),
        u: wp.array(dtype=float),
        out: wp.array(dtype=int),
    ):
        # out = (code, particle) of the first bad particle; code 0 = healthy. Codes: 1 non-finite
        # position, velocity or acceleration, 2 non-finite or non-positive density, 3 non-finite or negative
        # pressure / internal energy (gas), 4 outside the closed domain [lo, hi]
        for i in range(n):
            xi = x[i]
            vi = v[i]
            code = int(0)
            if not (wp.isfinite(xi) and wp.isfinite(vi) and wp.isfinite(a[i])):
                code = 1
            elif not (wp.isfinite(rho[i]) and rho[i] > 0.0):
                code = 2
            elif not wp.isfinite(pres[i]):
                code = 3
            else:
                if wp.static(ENERGY):
                    if pres[i] < 0.0 or not (wp.isfinite(u[i]) and u[i] >= 0.0):
                        code = 3
                for k in range(3):
                    if xi[k] < lo[k] or xi[k] > hi[k]:
                        code = 4
            if code != 0:
                out[0] = code
                out[1] = i
                return
        out[0] = 0
        out[1] = -1

    def min_dt(n: int, dt_p: wp.array(dtype=float), out: wp.array(dtype=float)):
        best = float(1.0e30)
        for k in range(n):
            best = wp.min(best, dt_p[k])
        out[0] = best

    def list_status(n: int, p: SphParams, x: wp.array(dtype=wp.vec3), x_ref: wp.array(dtype=wp.vec3),
                    nbr_count: wp.array(dtype=int), out: wp.array(dtype=float)):
        # out = (largest displacement since the list was recorded [m], largest recorded count)
        moved = float(0.0)
        most = int(0)
        for k in range(n):
            moved = wp.max(moved, wp.length(sep(x[k] - x_ref[k], p.per)))
            most = wp.max(most, nbr_count[k])
        out[0] = moved
        out[1] = float(most)

    def wall_record(
        offset: int,
        p: SphParams,
        x: wp.array(dtype=wp.vec3),
        h: wp.array(dtype=float),
        wall_start: wp.array(dtype=int),
        wall_count: wp.array(dtype=int),
        wall_nbr: wp.array(dtype=int),
    ):
        # after a counting wall pass: list wall particle w's fluid within (1 + skin) H from wall_start[w] on
        # (compressed rows: a wall with no fluid near takes no room)
        i = wp.tid() + offset
        w = i - p.n_active
        if wall_count[w] == 0:
            return
        xi = x[i]
        reach = p.list_reach * p.support * h[i]
        base = wall_start[w]
        slot = int(0)
        query = wp.hash_grid_query(p.grid, xi, reach, 0)
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            if j < p.n_active:
                dx = sep(xi - x[j], p.per)
                if wp.dot(dx, dx) <= reach * reach:
                    wall_nbr[base + slot] = j
                    slot += 1

    suffix = "_".join(
        [f"{key.dim}d", key.kernel, key.eos]
        + [name for name, on in (
            ("energy", ENERGY), ("visc", VISC), ("switch", SWITCH), ("balsara", BALSARA),
            ("cond", COND), ("gravity", GRAVITY), ("periodic", PERIODIC), ("adaptive", ADAPTIVE),
            ("continuity", CONT), ("diffusion", DIFFUSION), ("laminar", LAMINAR), ("walls", WALLS),
            ("noslip", NO_SLIP), ("damping", DAMPING), ("shifting", SHIFTING), ("list", LIST),
        ) if on]
    )
    built = {}
    functions = [kick_drift, equation_of_state, force, kick, min_dt, health]
    if LIST:
        functions.append(list_status)
    if not CONT:
        functions.append(density)
    if WALLS:
        functions.append(wall_state)
        if LIST:
            functions.append(wall_record)
    for fn in functions:
        name = fn.__name__
        fn.__name__ = fn.__qualname__ = f"sph_{name}_{suffix}"
        built[name] = wp.kernel(fn, enable_backward=False, module="unique")
    return built
