"""The SPH solver: a frozen configuration, the kernels it specialises, and the time loop.

:class:`SolverConfig` says which physics a scene models; :class:`Solver` builds
the Warp kernels for exactly that (``wsph._solver_kernels``), owns the
particle state and the neighbour grid, and advances them with kick-drift-kick
leapfrog.  ``Solver.step(dt)`` allocates nothing, copies nothing to the host
and takes a Python float, so it can be captured in a graph; the adaptive time
step is read with :meth:`Solver.stable_dt`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from . import kernels as _kernels
from . import parallel, terms
from ._solver_kernels import (
    GRID,
    HEALTH_CAUSES,
    LISTED,
    MODE_NAMES,
    RECORD,
    REDUCE_BLOCKS,
    KernelKey,
    NeighbourLists,
    SphParams,
    build,
    open_kernels,
)
from .eos import EquationOfState
from .neighbours import NeighbourGrid, expected_neighbours
from .open_boundaries import DEAD, CapacityExhausted, OpenFlow
from .state import ParticleState
from .terms import check_settings, resolve

__all__ = ["SolverConfig", "Solver", "SimulationDiverged"]

# half neighbour lists: a force pass has a multiple of HALF_CHUNKS chunks (at least that many), so that each phase
# holds a multiple of HALF_CHUNKS / 2 equal chunks to share between threads
HALF_CHUNKS = 8

# a reduction's particle counted in neighbour visits (parallel.threads_for): it reads a value or two, where a pair
# of the force pass costs ~26 ns on this project's machine (the 3D dam break at 60k: min_dt 1.7 ns a particle,
# list_status 10 ns), so the reductions split only from about 130k particles
REDUCE_VISITS = 0.25

# the characteristic outlet's mean flow: the outlet section's velocity averaged over this many sound crossings of
# the open length (its perturbation from that average is the plane acoustic wave's; slower changes are the flow's)
OUTLET_CROSSINGS = 10.0


@wp.kernel(enable_backward=False)
def _cell_order_kernel(grid: wp.uint64, order: wp.array(dtype=wp.int32)):
    k = wp.tid()
    order[k] = wp.hash_grid_point_id(grid, k)


class SimulationDiverged(RuntimeError):
    """A run went unstable. Attributes: step, time [s], particle (index, or -1), cause (text)."""

    def __init__(self, step: int, time: float, particle: int, cause: str):
        self.step, self.time, self.particle, self.cause = step, time, particle, cause
        where = f", first bad particle {particle}" if particle >= 0 else ""
        super().__init__(f"simulation diverged at step {step}, t = {time:.6g} s{where}: {cause}")

VISCOSITIES = ("none", "artificial")
DENSITIES = ("summation", "continuity")
SWITCHES = ("none", "morris_monaghan")
CONDUCTIVITY_SIGNALS = ("pressure", "velocity")
OUTLETS = ("characteristic", "pressure")
DELTA_GRADIENTS = ("hydrostatic", "renormalised")


def _recording_tape():
    """The ``wp.Tape`` recording launches now, or None (Warp's runtime holds it while a ``with tape:`` block runs)."""
    try:
        from warp._src.context import runtime
    except ImportError:  # Warp releases before the _src layout
        from warp.context import runtime
    return getattr(runtime, "tape", None)


def check_range(name, value, lo, hi=math.inf, lo_open=False):
    """``value`` as a float, or ``ValueError`` naming ``name`` and the range ``[lo, hi]`` (``(lo, hi]``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number in {'(' if lo_open else '['}{lo}, {hi}], got {value!r}")
    value = float(value)
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {bracket}{lo}, {hi}], got {value!r}")
    return value


# the ranges of the settings that scenes take as their own options too (wsph.scenes.validate checks those early)
RANGES = {"h_factor": (0.0, 20.0, True), "alpha": (0.0, 10.0, False), "courant": (0.0, 10.0, True),
          "delta": (0.0, 1.0, False)}


def check_setting(name: str, value) -> float:
    """A setting of :data:`RANGES` in its range (``ValueError`` naming it and the range otherwise)."""
    lo, hi, lo_open = RANGES[name]
    return check_range(name, value, lo, hi, lo_open=lo_open)


@dataclass(frozen=True)
class SolverConfig:
    """Which physics to model, and its constants.

    Attributes:
        dim: spatial dimension, 1, 2 or 3.
        eos: equation of state (:mod:`wsph.eos`); an energy equation is integrated iff ``eos.has_energy``.
        kernel: smoothing kernel name (:func:`wsph.kernels.names`).
        h_factor: ``h = h_factor (m/rho)^(1/d)``, h being the kernel scale (the support radius for the
            compact kernels); default the kernel's ``default_h_factor``.
        adaptive_h: solve h per particle with its density (grad-h SPH) instead of keeping it fixed.
        viscosity: ``"artificial"`` (signal-velocity form, Monaghan 1997) or ``"none"``.
        alpha, beta: viscosity parameters (alpha the constant value, or the switch's maximum).
        switch: ``"none"`` or ``"morris_monaghan"`` (time-dependent alpha in [alpha_min, alpha]).
        alpha_min: floor of the switch.
        balsara: multiply alpha by the Balsara (1995) limiter (suppresses viscosity in shear flows).
        conductivity: artificial conductivity coefficient alpha_u (Price 2008); 0 switches it off.
        conductivity_signal: the conductivity's signal velocity ``v_sig^u``: ``"pressure"``,
            ``sqrt(|P_a - P_b| / rho_ab)`` (Price 2008, JCP 227, 10040), which also diffuses the energy
            across a contact discontinuity wherever SPH leaves a pressure blip on it; or ``"velocity"``,
            ``|v_ab . r_ab| / |r_ab|`` (Wadsley, Veeravalli & Couchman 2008, MNRAS 387, 427; Price et al. 2018,
            PASA 35, e031, sec. 2.2.8), zero between particles that move together, so a contact moving with the
            flow keeps its jump while shocks and the start-up of a discontinuous state are diffused.
        gravity: uniform acceleration [m/s^2] (``dim`` components) or None.
        box_lo, box_hi: domain corners [m]; needed for periodic axes. On open (non-periodic) axes they
            bound a closed domain that no particle may leave (``math.inf`` for an open side).
        periodic: per-axis periodic flags.
        courant: Courant factor C in ``dt = C (H/2) / v_sig`` (H the support radius).
        force_factor: factor in ``dt = f sqrt((H/2) / |a|)``.
        background_pressure: added to the pressure in the momentum equation [Pa] (barotropic EOS only):
            keeps the pressure positive, the remedy for the tensile instability in periodic or confined
            flows (Morris, Fox & Zhu 1997; Adami, Hu & Adams 2013).
        shift_coefficient: particle shifting strength A (Lind et al. 2012; 0 = off, 2 is usual): each step
            moves particles by ``-A (H/2) shift_speed dt grad C`` towards a uniform distribution.
        shift_speed: the reference speed U_ref of the shifting [m/s] (the flow's maximum speed).
        shift_continuity: with shifting and the continuity equation, drho/dt takes the velocity the particles
            drift at, ``v + v_shift`` (the ``-rho div v_shift`` of the ALE form, Sun et al. 2017), so the density
            follows the particles' spacing as it does without shifting: an open flow keeps its particle count
            (without it a cylinder's wake thins, -2% of the fluid in 5 s). The density then carries the
            arrangement's noise: a periodic Taylor-Green vortex decays worse with it (docs/validation.md). The
            force pass takes the last drift's v_shift, half a step behind the drift it integrates over (v_shift
            changes slowly).
        shift_momentum: with ``shift_continuity``, dv/dt gains ``(v_shift . grad) v``, the change of the velocity
            field along the shifting (the ALE momentum equation's convective term, Oger et al. 2016; Lind et al.
            2012's Taylor correction as a rate), so that a shifted particle takes the velocity of the point it is
            moved to; the gradient is summed over the fluid and no-slip walls at their mirrored velocity. Without
            it the shifting carries the velocity with the particle across a boundary layer's gradient: a
            cylinder's lift (Schafer & Turek 2D-1, 14 spacings) reads 2.4x the reference, with it 1.16x
            (docs/validation.md). Not a pair force: the bodies' forces do not see it.
        sort_every: reorder the particle arrays by grid cell every this many steps (locality; 0 = never).
        neighbour_skin: with fixed h on the CPU, the force pass loops over a Verlet neighbour list of the
            pairs within ``(1 + skin) H``, recorded by a grid pass and re-recorded once a particle has moved
            ``skin H / 2`` (or after a sort); 0 queries the grid every step. Lists cost 4 bytes per recorded
            pair within ``(1 + skin) H`` (each pair once with half lists) and 8 per fluid particle (12 with half
            lists, and 4 per particle for the signal velocity's scratch).
        half_list: with neighbour lists, record and evaluate each pair once and add its reaction to the other
            particle (Newton's third law, as molecular dynamics codes do): half the pair work and half the list.
            It needs the neighbour lists (fixed h, ``neighbour_skin > 0``, the CPU), every pair term symmetric
            (not ``laminar_normalised`` or ``pressure_normalised``) and one h for the fluid. ``None`` (the
            default): wherever those hold, the full lists otherwise; ``True``: required, a configuration or
            state without them refused (``ValueError`` naming the reason); ``False``: the full lists.
            Results do not depend on the thread count; they differ from ``half_list=False`` by round-off (the
            sums are added in another order).
        search_factor: with adaptive h, pairs with ``r < s min(H_a, H_b)`` interact (s >= 1).
        h_tolerance: relative convergence tolerance of the h iteration.
        density: ``"summation"`` or ``"continuity"`` (the seed's drho/dt = -rho div v; fixed h only).
        delta: delta-SPH density diffusion coefficient (continuity only; 0 = off; 0.1 is usual).
        delta_gradient: what delta-SPH's term leaves alone, the part of each pair's density difference that a
            smooth density gradient explains: ``"hydrostatic"`` (default) — a still liquid's (Fourtakas et al.
            2019), so the term diffuses every other gradient, a flow's pressure gradient among them, where the
            support is truncated (a body, a wall: the sum is over the fluid) at a rate of order
            ``delta c0 |grad rho|`` that does not fall with the resolution; ``"renormalised"`` — each particle's own
            renormalised density gradient (Antuono et al. 2010), solved in an extra pair pass (the hydrostatic one
            where too few neighbours leave it ill-conditioned), so the term is zero for any linear density field on
            any particle arrangement and falls about as H^3 on a smooth one on a lattice (O(H) with the hydrostatic
            part). Needs ``delta > 0``.
        nu: kinematic viscosity [m^2/s] of the laminar (Morris 1997) term; 0 = off.
        laminar_normalised: divide particle a's laminar term by its discrete kernel moment
            ``M_a = -(1/d) sum_b V_b r_ab dW/dr`` (1 in the continuum): the Morris operator is then exact for a
            quadratic velocity on a full lattice, where it is otherwise weak by 1 - M, whatever the resolution,
            since M depends on H/dx only (``test_laminar_term_on_the_taylor_green_field``). The pair forces are
            then no longer antisymmetric: momentum is conserved to the truncation error, not to round-off. Off by
            default.
        pressure_normalised: divide particle a's pressure (and artificial viscosity) force by its discrete kernel
            moment ``M_a`` (the scalar kernel-gradient correction, :func:`wsph.terms.moment_normalised`): exact
            for a linear pressure on a full support, so a still liquid's pressure gradient is rho g where it is
            otherwise steeper by 1/M (``tests/test_geometry.py``). Momentum is then conserved to the truncation
            error only. Fixed h. Off by default.
        pressure_gradient: ``"symmetric"`` — ``sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2) grad W_ab``, conserves
            momentum and energy to round-off; or ``"difference"`` — the seed's difference form
            ``(1/rho_a) sum_b m_b (P_b - P_a)/rho_b grad W_ab`` (from ``rho grad P = grad(rho P) - P grad rho``
            with the interpolant), exact for a uniform pressure on any particle arrangement, so negative
            pressures do not clump the particles (tensile instability) and a constant pressure offset does
            nothing; momentum is conserved only to the truncation error. Fixed h, barotropic EOS and no
            background pressure only.
        walls: the fixed particles are walls (pressure extrapolated from the fluid, Adami et al. 2012);
            otherwise they are ghosts that keep their state.
        no_slip: walls are no-slip for the viscous terms (else free-slip).
        settle_time: for t < settle_time [s] velocities are damped at ``settle_rate`` [1/s] (a settling
            phase that lets a set-up relax to equilibrium; 0 = none).
        settle_rate: damping rate of the settling phase [1/s].
        bodies: the walls include rigid bodies (:mod:`wsph.bodies`; the state's ``bodies``) that move, are
            moved, or report the fluid's force on them; needs walls, fixed h and the symmetric pressure
            gradient.
        force_reference_pressure: with bodies, the pressure [Pa] their fluid forces are measured from (a gauge
            pressure): a closed body's force does not change with a constant added to the pressure, but its SPH
            sum over the wall particles does, by the disorder of the fluid particles around it, so in a flow held
            at a high pressure level (an outlet pressure, a background) the level's share of the sum is an error
            of the readout. The fluid's momentum equation is unchanged; 0 (default) makes the body's force the
            exact reaction of the walls' forces on the fluid (momentum conserved to round-off with dynamic
            bodies). Only for fixed and kinematic bodies wholly immersed in fluid at that level (refused with
            a dynamic body, or without bodies).
        absorb_start, absorb_end: an absorbing zone along x [m] (a wave tank's far end): velocities are damped
            at ``absorb_rate s^2`` [1/s], s rising from 0 at absorb_start to 1 at absorb_end (Altomare et al.
            2017); absorb_end may be below absorb_start (a zone at the low end).
        absorb_rate: the zone's damping rate [1/s] at full strength; 0 = no zone.
        inlet_x, outlet_x: open boundaries (:mod:`wsph.open_boundaries`): fluid enters through the plane
            ``x = inlet_x`` and leaves through ``x = outlet_x > inlet_x`` [m]; None (both) for none. The state's
            active particles carry a ``kind`` (fluid, buffer or free slot). Fixed h, a barotropic EOS, no
            periodic axis.
        buffer_length: the buffers' length along x [m], at least the kernel's support radius.
        outlet_pressure: the outlet's reference pressure [Pa] (it sets the pressure level).
        outlet: ``"characteristic"`` (the default): a non-reflecting outlet, whose buffer takes the pressure and
            velocity perturbation of the outgoing characteristic alone (Lastiwka et al. 2009;
            :mod:`wsph._solver_kernels.open`), so that sound waves leave and the steady pressure relaxes to
            ``outlet_pressure``; ``"pressure"``: the buffer holds ``outlet_pressure`` (a pressure outlet, which
            reflects sound waves, inverted). Either buffer's particles drift at the velocity they crossed with plus
            the change since of the flow's estimate at their point (:mod:`wsph.open_boundaries`).
        inflow: the inflow velocity, a Warp function ``(x: wp.vec3, t: float) -> wp.vec3`` [m/s]
            (:func:`wsph.open_boundaries.parabolic`, :func:`~wsph.open_boundaries.uniform` or the user's own).
    """

    dim: int
    eos: EquationOfState
    kernel: str = _kernels.DEFAULT
    h_factor: float | None = None
    adaptive_h: bool = True
    viscosity: str = "artificial"
    alpha: float = 1.0
    beta: float = 2.0
    switch: str = "none"
    alpha_min: float = 0.1
    balsara: bool = False
    conductivity: float = 0.0
    conductivity_signal: str = "pressure"
    gravity: tuple | None = None
    box_lo: tuple | None = None
    box_hi: tuple | None = None
    periodic: tuple | None = None
    courant: float = 0.3
    force_factor: float = 0.25
    search_factor: float = 1.25
    h_tolerance: float = 1e-4
    density: str = "summation"
    delta: float = 0.0
    delta_gradient: str = "hydrostatic"
    nu: float = 0.0
    walls: bool = False
    no_slip: bool = False
    settle_time: float = 0.0
    settle_rate: float = 0.0
    background_pressure: float = 0.0
    shift_coefficient: float = 0.0
    shift_speed: float = 0.0
    shift_continuity: bool = False
    shift_momentum: bool = False
    pressure_gradient: str = "symmetric"
    laminar_normalised: bool = False
    pressure_normalised: bool = False
    sort_every: int = 25
    neighbour_skin: float = 0.1
    half_list: bool | None = None
    bodies: bool = False
    force_reference_pressure: float = 0.0
    absorb_start: float = 0.0
    absorb_end: float = 0.0
    absorb_rate: float = 0.0
    inlet_x: float | None = None
    outlet_x: float | None = None
    buffer_length: float = 0.0
    outlet_pressure: float = 0.0
    outlet: str = "characteristic"
    inflow: object = field(default=None, compare=False)

    def __post_init__(self):
        if self.dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {self.dim!r}")
        if not isinstance(self.eos, EquationOfState):
            raise TypeError("eos must be a wsph.eos.EquationOfState (e.g. wsph.eos.ideal_gas(1.4))")
        kernel = _kernels.get(self.kernel)
        if self.h_factor is None:
            object.__setattr__(self, "h_factor", kernel.default_h_factor)
        check_setting("h_factor", self.h_factor)
        if self.viscosity not in VISCOSITIES:
            raise ValueError(f"viscosity must be one of {VISCOSITIES}, got {self.viscosity!r}")
        if self.switch not in SWITCHES:
            raise ValueError(f"switch must be one of {SWITCHES}, got {self.switch!r}")
        check_setting("alpha", self.alpha)
        check_range("beta", self.beta, 0.0, 20.0)
        if self.switch != "none":
            check_range("alpha_min", self.alpha_min, 0.0, self.alpha)
        check_range("conductivity", self.conductivity, 0.0, 10.0)
        if self.conductivity_signal not in CONDUCTIVITY_SIGNALS:
            raise ValueError(f"conductivity_signal must be one of {CONDUCTIVITY_SIGNALS}, got "
                             f"{self.conductivity_signal!r}")
        check_setting("courant", self.courant)
        check_range("force_factor", self.force_factor, 0.0, 10.0, lo_open=True)
        check_range("search_factor", self.search_factor, 1.0, 4.0)
        check_range("h_tolerance", self.h_tolerance, 0.0, 0.1, lo_open=True)
        if self.density not in DENSITIES:
            raise ValueError(f"density must be one of {DENSITIES}, got {self.density!r}")
        check_setting("delta", self.delta)
        if self.delta_gradient not in DELTA_GRADIENTS:
            raise ValueError(f"delta_gradient must be one of {', '.join(DELTA_GRADIENTS)}, got {self.delta_gradient!r}")
        check_range("nu", self.nu, 0.0)
        check_range("settle_time", self.settle_time, 0.0)
        check_range("settle_rate", self.settle_rate, 0.0)
        check_range("background_pressure", self.background_pressure, 0.0)
        check_range("shift_coefficient", self.shift_coefficient, 0.0, 100.0)
        check_range("shift_speed", self.shift_speed, 0.0)
        if self.pressure_gradient not in ("symmetric", "difference"):
            raise ValueError(f"pressure_gradient must be 'symmetric' or 'difference', got {self.pressure_gradient!r}")
        if self.pressure_gradient == "difference" and self.background_pressure > 0.0:
            raise ValueError("pressure_gradient='difference' needs background_pressure=0 (it is exact for a uniform "
                             "pressure, so an offset does nothing)")
        if self.background_pressure > 0.0 and self.eos.has_energy:
            raise ValueError("background_pressure needs a barotropic EOS (it would do work on the gas)")
        if isinstance(self.sort_every, bool) or not isinstance(self.sort_every, int) or self.sort_every < 0:
            raise ValueError(f"sort_every must be an integer >= 0, got {self.sort_every!r}")
        check_range("neighbour_skin", self.neighbour_skin, 0.0, 1.0)
        if self.half_list is not None and not isinstance(self.half_list, bool):
            raise ValueError(f"half_list must be None (where possible), True or False, got {self.half_list!r}")
        for name in ("shift_continuity", "shift_momentum"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_range("absorb_rate", self.absorb_rate, 0.0)
        check_range("force_reference_pressure", self.force_reference_pressure, -math.inf)
        if self.force_reference_pressure != 0.0 and not self.bodies:
            raise ValueError("force_reference_pressure measures the bodies' forces: it needs bodies=True, got "
                             f"{self.force_reference_pressure!r} without bodies")
        if self.absorb_rate > 0.0 and not (math.isfinite(self.absorb_start) and math.isfinite(self.absorb_end)
                                           and self.absorb_start != self.absorb_end):
            raise ValueError(f"absorb_start and absorb_end must be finite and differ, got {self.absorb_start!r}, "
                             f"{self.absorb_end!r}")
        if self.outlet not in OUTLETS:
            raise ValueError(f"outlet must be one of {', '.join(OUTLETS)}, got {self.outlet!r}")
        if (self.inlet_x is None) != (self.outlet_x is None):
            raise ValueError("inlet_x and outlet_x go together (open boundaries at both ends), got "
                             f"{self.inlet_x!r}, {self.outlet_x!r}")
        if self.inlet_x is not None:
            for name in ("inlet_x", "outlet_x"):
                check_range(name, getattr(self, name), -math.inf)
            if not self.outlet_x > self.inlet_x:
                raise ValueError(f"outlet_x must exceed inlet_x, got {self.inlet_x}, {self.outlet_x}")
            check_range("buffer_length", self.buffer_length, 0.0, lo_open=True)
            check_range("outlet_pressure", self.outlet_pressure, -math.inf)
            if not isinstance(self.inflow, wp.Function):
                raise TypeError("inflow must be a Warp function (x: wp.vec3, t: float) -> wp.vec3, e.g. "
                                f"wsph.open_boundaries.parabolic(...), got {type(self.inflow).__name__}")
            if self.box_lo is None or self.box_hi is None or not (
                    self.box_lo[0] <= self.inlet_x - self.buffer_length
                    and self.box_hi[0] >= self.outlet_x + self.buffer_length):
                raise ValueError("open boundaries: box_lo and box_hi must hold both buffers along x, "
                                 f"[{self.inlet_x - self.buffer_length:g}, {self.outlet_x + self.buffer_length:g}] m")
        for name in ("box_lo", "box_hi"):
            box = getattr(self, name)
            if box is not None and (len(box) != self.dim or any(math.isnan(float(b)) for b in box)):
                raise ValueError(f"{name} must have {self.dim} numbers (math.inf for an open side), got {box!r}")
        if self.box_lo is not None and self.box_hi is not None:
            low = [a for a in range(self.dim) if not self.box_lo[a] < self.box_hi[a]]
            if low:
                raise ValueError(f"box_lo must be below box_hi on every axis, got {self.box_lo} and {self.box_hi} "
                                 f"(axis {low[0]})")
        if self.gravity is not None and len(self.gravity) != self.dim:
            raise ValueError(f"gravity must have {self.dim} components, got {len(self.gravity)}")
        if self.periodic is not None and len(self.periodic) != self.dim:
            raise ValueError(f"periodic must have {self.dim} flags, got {len(self.periodic)}")
        check_settings(self)  # the rules between settings: wsph.terms.OPTIONS, the one source

    @property
    def support(self) -> float:
        """Kernel support radius in units of h."""
        return _kernels.get(self.kernel).support

    @property
    def is_periodic(self) -> bool:
        return bool(self.periodic) and any(self.periodic)

    def kernel_key(self) -> KernelKey:
        """The part of the configuration that changes the generated code: the terms of
        :data:`wsph.terms.OPTIONS` it turns on (the neighbour list before the solver's device check)."""
        on = resolve(self)
        return KernelKey(self.dim, self.kernel, self.eos.name, frozenset(f for f, v in on.items() if v))

    def smoothing_length(self, mass, density):
        """``h = h_factor (m/rho)^(1/d)`` [m] (NumPy)."""
        return self.h_factor * (np.asarray(mass, dtype=np.float64) / np.asarray(density)) ** (1.0 / self.dim)


class Solver:
    """Advances a :class:`ParticleState` under the physics of a :class:`SolverConfig`.

    Args:
        config: what to model.
        state: the particles (fixed ones at the end).
        device: Warp device; must match the state's.
        halo_exchange: ``stage -> None``, called where a run split over domains brings the copies of other
            domains' particles (its ghosts, fluid and fixed ones) up to date before the next pass reads them:
            ``"drifted"`` after the kick-drift, ``"density"`` after the density pass (or the EOS), ``"walls"``
            after the wall state, ``"gradient"`` after the density gradient, ``"forces"`` after the force pass
            (so that a ghost's kick, time step and health are its owner's). None (the default): one domain.
        time: None (the default) for a new run: the state is sorted (with ``sort_every``) and its rates evaluated;
            or the time [s] at which ``state`` continues a run as it stands, its rates those of its last step (a
            run's particles handed to a new solver, as after they moved between domains).
        h_range: ``(smallest, median, largest)`` h [m] that size the neighbour grid (its cell is the support at
            the median) and the Verlet lists (their skin at the smallest, their reach at the largest): None (the
            default) for ``state``'s; every domain of a split run takes the whole run's, so that its neighbour sums
            run in the whole run's cell order and its lists are re-recorded at the whole run's steps.
        largest: ``float -> float``, the largest of a value over the domains of a split run, which decide
            together when to re-record the neighbour lists (from the largest displacement); None (the default):
            one domain.
        ghosts: (n,) bool, the particles whose pair sums no pass computes (a split run's ghosts: ``halo_exchange``
            gives them their owners' values), or None (the default): none.
        body_walls: ``() -> (arrays, first, n)``, the wall particles the bodies' force and torque are summed over
            after each force pass: a :class:`~wsph.state.ParticleArrays` whose ``x``, ``body``, ``f_wall`` and
            ``f_shear`` hold them at ``first .. n - 1`` in the one-domain order (a split run's, gathered from every
            domain), or None (the default): the state's own fixed particles.
        open_transfer: ``(t, dt) -> (created, exhausted)``, the particles across the open boundaries in a step (a
            split run's, over the whole run: :class:`wsph.distributed.DistributedRun`), or None (the default): this
            solver's own ``open_transfer`` pass over its state.
    """

    STAGES = ("drifted", "density", "walls", "gradient", "forces")  # the halo exchange's stages, in the order of a step

    def __init__(self, config: SolverConfig, state: ParticleState, device=None, halo_exchange=None,
                 time: float | None = None, h_range=None, largest=None, ghosts=None, body_walls=None,
                 open_transfer=None):
        self.config = config
        self.open_transfer = open_transfer
        self.largest = largest
        self.body_walls = body_walls
        self.state = state
        self.halo_exchange = halo_exchange
        self.host_reads = 0  # device-to-host copies made by the stepping (what a step waits for on a GPU)
        self.device = wp.get_device(device) if device is not None else state.device
        if self.device != state.device:
            raise ValueError(f"state is on {state.device}, solver asked for {self.device}")
        key = config.kernel_key()
        self._check_state(key, state)
        h0 = state.h.numpy()
        if h_range is None:
            h_range = (float(h0.min()), float(np.median(h0)), float(h0.max()))
        h_lo, h_mid, h_hi = (float(h) for h in h_range)
        if not (0.0 < h_lo <= h_mid <= h_hi < math.inf):
            raise ValueError(f"h_range must be (smallest, median, largest) h, 0 < ... < inf [m], got {h_range!r}")
        self.h_range = (h_lo, h_mid, h_hi)
        self.bodies = state.bodies
        if config.force_reference_pressure != 0.0 and state.bodies is not None:
            dynamic = [b.name for b in state.bodies.bodies if b.motion == "dynamic"]
            if dynamic:  # its motion would follow the gauge force, not the walls' exact reaction
                raise ValueError(f"force_reference_pressure must be 0 with a dynamic body ({dynamic[0]!r}): it "
                                 "measures fixed and kinematic bodies' forces only")
        if key.bodies and float(h0.min()) != float(h0.max()):
            raise ValueError("bodies need one smoothing length for every particle (the walls' reactions are summed "
                             f"at the fluid's h), got h in [{h0.min():g}, {h0.max():g}] m")
        cell = h_mid * config.support
        boxed = config.box_lo is not None and config.box_hi is not None  # a box sizes the grid to its cells
        self.grid = NeighbourGrid(
            state.n, cell, config.dim,
            box_lo=config.box_lo if boxed else None,
            box_hi=config.box_hi if boxed else None,
            periodic=config.periodic if config.is_periodic else None,
            device=self.device,
        )
        # Verlet lists where they pay: the CPU (a host check per step decides when to re-record) and fixed h,
        # in a periodic box only if the recording query, out to (1 + skin) H, stays under half the box
        reach = (1.0 + config.neighbour_skin) * config.support * h_hi
        listed = key.neighbour_list and self.device.is_cpu and reach <= self.grid.max_query_radius
        # half lists: a pair's terms seen from either side are one another's only where both have one h
        fluid_h = h0[: state.n_active]
        uniform_h = float(fluid_h.min()) == float(fluid_h.max())
        if config.half_list is True and not (listed and uniform_h):
            if listed:
                why = f"one h for the fluid (it has h from {float(fluid_h.min()):.6g} to {float(fluid_h.max()):.6g} m)"
            elif not self.device.is_cpu:
                why = f"the neighbour lists, which are kept on the CPU only (device {self.device})"
            else:
                why = (f"the neighbour lists, whose recording reach {reach:.6g} m exceeds half the periodic box "
                       f"({self.grid.max_query_radius:.6g} m)")
            raise ValueError(f"half_list=True needs {why}; half_list=None takes them where possible")
        key = key.with_flags(neighbour_list=listed, half_list=key.half_list and listed and uniform_h)
        self.key = key
        if key.half_list and state.v_sig.shape[0] != state.n:  # the half-list force pass's scratch
            state.v_sig = wp.zeros(state.n, dtype=float, device=self.device)
        # a fluid particle's neighbour visits, for the thread count of each pass: the d-ball of the support on a
        # lattice of spacing h / h_factor; a wall particle sees about half as many fluid ones
        self._visits = expected_neighbours(config.dim, config.support * config.h_factor)
        self.kernels = dict(build(key))
        self.open = None
        if key.open_boundaries:
            self.open = self._open_boundaries(config, state, float(h0.max()) * config.support)
            state.open = self.open
        for kernel in self.kernels.values():  # compile/load now, never inside the time loop
            wp.load_module(kernel.module, device=self.device)
        # grid groups: 0 fluid, 1 fixed (the wall pass queries the fluid only)
        self._groups = None
        if key.walls:
            groups = np.zeros(state.n, dtype=np.int32)
            groups[state.n_active:] = 1
            self._groups = wp.array(groups, dtype=wp.int32, device=self.device)
        self.params = self._params()
        if self.open is not None:
            self.params.park_origin = wp.vec3(*self._park_origin)
            self.params.park_step = self._park_step
        self._dt_out = wp.zeros(REDUCE_BLOCKS, dtype=float, device=self.device)
        self._health = wp.zeros((REDUCE_BLOCKS, 2), dtype=int, device=self.device)
        lo = [-math.inf] * 3
        hi = [math.inf] * 3
        if config.box_lo is not None and config.box_hi is not None:
            slack = 1e-6 * max(abs(b) for b in (*config.box_lo, *config.box_hi) if math.isfinite(b))
            for a in range(config.dim):
                if not (config.periodic and config.periodic[a]):
                    lo[a] = config.box_lo[a] - slack
                    hi[a] = config.box_hi[a] + slack
        self._domain = (wp.vec3(*lo), wp.vec3(*hi))
        x0 = state.x.numpy()[: state.n_active]
        if self.open is not None:  # free slots are parked outside
            x0 = x0[state.kind.numpy()[: state.n_active] != DEAD]
        outside = np.flatnonzero(np.any((x0 < np.array(lo, dtype=np.float32)) | (x0 > np.array(hi, dtype=np.float32)),
                                        axis=1))
        if outside.size:
            raise ValueError(
                f"positions: particle {int(outside[0])} at {x0[outside[0]].tolist()} is outside the closed domain "
                f"[{config.box_lo}, {config.box_hi}] ({outside.size} particles outside)"
            )
        self._dt0 = None
        self.list_mode = GRID  # where the last pass found its neighbours: GRID, RECORD or LISTED
        self._list_valid = False
        self._list_out = wp.zeros((REDUCE_BLOCKS, 2), dtype=float, device=self.device)
        # the lists' reference positions: the fluid's, and the walls' where bodies move them
        self._n_ref = state.n if key.bodies and self.bodies.moving else state.n_active
        n_list = state.n_active if key.neighbour_list else 0
        n_wall_list = state.n_fixed if key.neighbour_list and key.walls else 0
        self.lists = NeighbourLists()
        self.lists.nbr_start = wp.zeros(n_list, dtype=int, device=self.device)
        self.lists.nbr_count = wp.zeros(n_list, dtype=int, device=self.device)
        self.lists.nbr = wp.zeros(0, dtype=int, device=self.device)
        self.lists.gap = wp.zeros(n_list if key.half_list else 0, dtype=int, device=self.device)
        # half lists: the first recording takes the largest chunk, each later one the smallest that holds the largest
        # gap the previous one saw (and an eighth more) in a multiple of HALF_CHUNKS chunks (_chunk_for)
        self.lists.max_chunk = max(1, -(-state.n_active // HALF_CHUNKS))
        self.lists.chunk = self.lists.max_chunk
        self._next_chunk = self.lists.max_chunk
        self._list_gap = 0  # the largest index gap of a listed pair at the last recording
        self.lists.wall_start = wp.zeros(n_wall_list, dtype=int, device=self.device)
        self.lists.wall_count = wp.zeros(n_wall_list, dtype=int, device=self.device)
        self.lists.wall_nbr = wp.zeros(0, dtype=int, device=self.device)
        if ghosts is not None and np.shape(ghosts) != (state.n,):
            raise ValueError(f"ghosts must be None or one flag per particle ({state.n}), got shape {np.shape(ghosts)}")
        skip = np.zeros(0 if ghosts is None else state.n, dtype=np.int32)
        if ghosts is not None:
            skip[np.asarray(ghosts, dtype=bool)] = 1
        self.lists.skip = wp.array(skip, dtype=wp.int32, device=self.device)
        self._x_ref = wp.zeros(self._n_ref if key.neighbour_list else 0, dtype=wp.vec3, device=self.device)
        self._list_slack = 0.5 * config.neighbour_skin * config.support * h_lo  # skin H / 2
        self._cell_order = wp.empty(state.n, dtype=wp.int32, device=self.device)
        self.steps = 0
        self._clamps_before = 0  # energy clamp events before a restart (restore)
        if time is None:
            if config.sort_every:
                self.sort()
            self.time = 0.0
            self._t_rates = 0.0  # the time the rates are evaluated at (the inflow's)
            self._predict_from_state()
            # every particle's pressure and sound speed, ghosts included (they keep them)
            parallel.launch(self.kernels["equation_of_state"], state.n, [self.params, state.arrays], self.device)
            self._rates()
        else:
            if not (isinstance(time, numbers.Real) and math.isfinite(time) and time >= 0.0):
                raise ValueError(f"time must be a finite time >= 0 [s] or None, got {time!r}")
            self.time = self._t_rates = float(time)
        self.stable_dt()  # loads the reduction and health kernels now, not inside a timed loop
        self.check()

    def _open_boundaries(self, config: SolverConfig, state: ParticleState, radius: float) -> OpenFlow:
        """The open boundaries' kernels and bookkeeping; the free slots parked where they have no neighbour."""
        if config.buffer_length < radius * (1.0 - 1e-6):
            raise ValueError(f"buffer_length must be at least the kernel's support radius {radius:g} m, got "
                             f"{config.buffer_length:g}")
        self.kernels.update(open_kernels(self.key, config.inflow))
        self._park_step = 2.0 * radius * 1.001
        span = max(abs(b) for b in (*config.box_lo, *config.box_hi))
        self._park_origin = (config.box_hi[0] + span + 4.0 * radius, config.box_lo[1], 0.0)
        kind = state.kind.numpy()
        dead = np.flatnonzero(kind[: state.n_active] == DEAD)
        if dead.size:
            x = state.x.numpy()
            x[dead] = np.stack([self._park_origin[0] + (dead % 1024) * self._park_step,
                                self._park_origin[1] + (dead // 1024) * self._park_step, np.zeros(dead.size)], axis=1)
            state.x.assign(x)
        return OpenFlow(state)

    @staticmethod
    def _check_state(key: KernelKey, state: ParticleState) -> None:
        """The state carries every array the key's terms need; ``ValueError`` naming the array and the term."""
        for o in terms.OPTIONS:
            if not getattr(key, o.flag):
                continue
            for name in o.arrays:
                if getattr(state, name).shape[0] != state.n:
                    raise ValueError(f"the {o.label} ({o.how}) needs the state array {name!r}: build the state with "
                                     "ParticleState.for_config(config, ...)")
        if state.has_energy and not key.energy:
            raise ValueError("the state carries internal energy but the EOS has no energy equation")
        if key.walls and state.n_fixed == 0:
            raise ValueError("walls=True needs wall particles (n_fixed > 0)")
        if key.bodies and state.bodies is None:
            raise ValueError("bodies=True needs the state's bodies: attach them with wsph.bodies.Bodies.attach")
        if state.bodies is not None and not key.bodies:
            raise ValueError("the state has bodies: the configuration needs bodies=True")
        if state.bodies is not None and state.bodies.device != state.device:
            raise ValueError(f"the bodies are on {state.bodies.device}, the state on {state.device}")

    def _params(self) -> SphParams:
        c = self.config
        p = SphParams()
        p.grid = self.grid.id
        p.per = self.grid.periodicity
        lo = list(c.box_lo or [0.0] * c.dim) + [0.0] * (3 - c.dim)
        p.box_lo = wp.vec3(*lo)
        p.n_active = self.state.n_active
        p.support = c.support
        p.h_factor = c.h_factor
        p.search_factor = c.search_factor
        p.h_tolerance = c.h_tolerance
        p.h_max = 1.0e30
        if c.is_periodic:
            shortest = min(length for length, on in zip(self.grid.box_length, c.periodic, strict=True) if on)
            p.h_max = (shortest - self.grid.cell_width) / (2.0 * c.support * c.search_factor)
        p.alpha = c.alpha
        p.beta = c.beta
        p.alpha_min = c.alpha_min
        p.alpha_max = c.alpha
        p.alpha_u = c.conductivity
        p.conductivity_velocity = 1 if c.conductivity_signal == "velocity" else 0
        p.delta = c.delta
        p.nu = c.nu
        p.damping = c.settle_rate
        p.absorb_start = c.absorb_start
        p.absorb_end = c.absorb_end
        p.absorb_rate = c.absorb_rate
        if c.inlet_x is not None:
            p.inlet_x, p.outlet_x = c.inlet_x, c.outlet_x
            p.buffer_length, p.outlet_pressure = c.buffer_length, c.outlet_pressure
            p.outlet_relax = OUTLET_CROSSINGS * (c.outlet_x - c.inlet_x) / c.eos.c0
        p.background_pressure = c.background_pressure
        p.force_reference_pressure = c.force_reference_pressure
        p.shift = c.shift_coefficient * c.shift_speed
        p.list_reach = 1.0 + c.neighbour_skin
        p.courant = c.courant
        p.force_factor = c.force_factor
        g = list(c.gravity or [0.0] * c.dim) + [0.0] * (3 - c.dim)
        p.gravity = wp.vec3(*g)
        p.eos = c.eos.params()
        p.clamps = wp.zeros(self.state.n if self.key.energy else 1, dtype=wp.int32, device=self.device)
        return p

    def evaluate(self) -> None:
        """The right-hand side at the current state: ``state.a`` (and ``du``, ``drho``, ``grad_c``, ``dt_p``, the
        densities and pressures) from the positions, velocities, energies and densities as they are now.

        Sets the predicted velocities, energies and densities (``v_pred``, ``u_pred``, ``rho_pred``) to the
        current ones first; :meth:`step` runs the same passes between its half kicks at the predicted values.
        """
        self._predict_from_state()
        self._t_rates = self.time
        self._rates()

    def _predict_from_state(self) -> None:
        """The force pass reads the predicted fields: start them at the state's own (edited or not)."""
        s = self.state
        wp.copy(s.v_pred, s.v)
        if self.key.energy:
            wp.copy(s.u_pred, s.u)
        if self.key.continuity:
            wp.copy(s.rho_pred, s.rho)

    def _rates(self, eos: bool = True) -> None:
        """Neighbour grid, density and EOS, wall state, forces, at the positions and the predicted fields; in a
        step (``eos=False``) the continuity equation's EOS has run in the kick-drift pass."""
        s, k, p, dev, lists = self.state, self.kernels, self.params, self.device, self.lists
        if self.key.neighbour_list:
            moved = self._list_moved()
            if self.largest is not None:  # every domain alike
                moved = self.largest(moved)
            self.list_mode = LISTED if self._list_valid and moved <= self._list_slack else RECORD
            if self.list_mode == RECORD:
                self.lists.chunk = self._next_chunk  # the near pairs' largest gap, for this list's lifetime
        if not (self.list_mode == LISTED and self.key.continuity) or self.open is not None:
            self.grid.build(s.x, self._groups)  # a step that loops over the lists queries no grid (the open
            # boundaries' buffers query it)
        n = s.n_active
        mode = MODE_NAMES[self.list_mode]
        if not self.key.continuity:  # the density pass ends with the EOS
            parallel.launch(k["density"], n, [p, s.arrays, lists], dev, work=self._visits)
        elif eos:
            parallel.launch(k["equation_of_state"], n, [p, s.arrays], dev)
        self._exchange("density")
        if self.open is not None:  # the buffers' state, before the walls extrapolate theirs from all the liquid
            parallel.launch(k["open_state"], n, [p, self._t_rates, s.arrays, self.open.outlet], dev)
        if self.key.walls:
            parallel.launch(k["wall_state" + mode], s.n_fixed, [p, s.arrays, lists], dev, start=n,
                            work=0.5 * self._visits)
            self._exchange("walls")
        if "density_gradient" in self.key.passes:  # the grid where the force pass records the lists
            self._pair_pass("density_gradient" + MODE_NAMES[LISTED if self.list_mode == LISTED else GRID])
            parallel.launch(k["density_gradient_finish"], n, [p, s.arrays], dev)
            self._exchange("gradient")
        self._pair_pass("force" + mode)
        if self.list_mode == LISTED and self.key.half_list:
            parallel.launch(k["force_finish"], n, [p, s.arrays], dev)
        self._exchange("forces")
        if self.list_mode == RECORD:
            self._list_recorded()
        if self.key.bodies:  # after the recording: with lists, the wall rows are those of this step
            b = self.bodies
            body_force = k["body_force" + MODE_NAMES[LISTED if self.key.neighbour_list else GRID]]
            parallel.launch(body_force, s.n_fixed, [p, s.arrays, lists], dev, start=n)  # the bodies' few
            walls, first, last = (s.arrays, n, s.n) if self.body_walls is None else self.body_walls()
            parallel.launch_plain(k["body_sum"], b.count, [p, first, last, walls, b.arrays], dev)

    def _exchange(self, stage: str) -> None:
        if self.halo_exchange is not None:
            self.halo_exchange(stage)

    def _pair_pass(self, name: str) -> None:
        """Launch the pair pass ``name`` over the active particles: a thread per particle, or with half lists the
        even chunks, then the odd ones (no two threads of a phase write one particle)."""
        n, lists, kernel, inputs = self.state.n_active, self.lists, self.kernels[name], [self.params,
                                                                                          self.state.arrays, self.lists]
        if self.list_mode == LISTED and self.key.half_list:
            chunks = -(-n // lists.chunk)
            even, work = (chunks + 1) // 2, 0.5 * lists.chunk * self._visits
            parallel.launch(kernel, even, inputs, self.device, work=work)
            parallel.launch(kernel, chunks - even, inputs, self.device, start=even, work=work)
        else:
            parallel.launch(kernel, n, inputs, self.device, work=self._visits)

    def _list_moved(self) -> float:
        """Largest displacement [m] of a fluid particle (or a moving body's wall particle) since the neighbour
        lists were recorded."""
        s = self.state
        inputs = [self._n_ref, self.params, s.arrays, self._x_ref, self.lists, self._list_out]
        status = self._reduce(self.kernels["list_status"], self._n_ref, inputs, self._list_out)
        self._list_gap = int(status[:, 1].max())
        return float(status[:, 0].max())

    def _reduce(self, kernel, n: int, inputs: list, out: wp.array) -> np.ndarray:
        """Launch a reduction kernel's blocks over ``n`` particles (the threads it repays) and read its rows."""
        parallel.launch(kernel, REDUCE_BLOCKS, inputs, self.device, work=REDUCE_VISITS * n / REDUCE_BLOCKS)
        return self._read(out)

    def _read(self, array: wp.array) -> np.ndarray:
        """``array.numpy()``, counted in :attr:`host_reads`."""
        self.host_reads += 1
        return array.numpy()

    def _list_recorded(self) -> None:
        """After a recording pass: keep the reference positions, and write the rows the pass counted."""
        s, p, lists = self.state, self.params, self.lists
        wp.copy(self._x_ref, s.x, count=self._n_ref)
        self._list_moved()
        lists.nbr = self._rows(lists.nbr_count, lists.nbr_start, lists.nbr)
        parallel.launch(self.kernels["list_record"], s.n_active, [p, s.arrays, lists], self.device,
                        work=self._visits)
        if self.key.walls:  # the wall pass counted each wall's fluid
            lists.wall_nbr = self._rows(lists.wall_count, lists.wall_start, lists.wall_nbr)
            parallel.launch(self.kernels["wall_record"], s.n_fixed, [p, s.arrays, lists], self.device,
                            start=s.n_active, work=0.5 * self._visits)
        if self.key.half_list:  # the next recording's chunk, from the largest gap of this one's pairs
            self._next_chunk = self._chunk_for(self._list_gap + self._list_gap // 8)
        self._list_valid = True

    def _chunk_for(self, gap: int) -> int:
        """The half lists' chunk for pairs up to ``gap`` apart in index order: ``ceil(n / c)`` with c the largest
        multiple of HALF_CHUNKS whose chunks are still ``gap`` long (c = HALF_CHUNKS, the largest chunk, at least),
        so both phases hold nearly equal chunks in a number that 2 and 4 threads divide."""
        n = self.state.n_active
        chunks = HALF_CHUNKS * max(1, n // (HALF_CHUNKS * max(1, gap)))
        return max(1, -(-n // chunks))

    def recorded_lists(self) -> dict[str, np.ndarray] | None:
        """The neighbour lists as the last recording left them (host copies), or None without valid lists:
        ``count`` and ``rows`` (each fluid particle's neighbours, indices into the state, one row after the
        other), ``wall_count`` and ``wall_rows`` (each fixed particle's fluid neighbours) and ``x_ref`` (the
        positions they were recorded at [m]: the fluid's, and the walls' too where bodies move them)."""
        if not (self.key.neighbour_list and self._list_valid) or self.key.half_list:
            return None
        lists = self.lists
        count, wall_count = lists.nbr_count.numpy().copy(), lists.wall_count.numpy().copy()
        return {"count": count, "rows": lists.nbr.numpy()[: count.sum()].copy(), "wall_count": wall_count,
                "wall_rows": lists.wall_nbr.numpy()[: wall_count.sum()].copy(),
                "x_ref": self._x_ref.numpy().copy()}

    def adopt_lists(self, recorded: dict[str, np.ndarray]) -> None:
        """Take neighbour lists as :meth:`recorded_lists` gives them (indices into this solver's state) as this
        solver's, recorded at their ``x_ref``: the passes loop over them until a particle moves half the skin
        from there. Full lists only (``ValueError`` with half lists or where the solver keeps none)."""
        if not self.key.neighbour_list or self.key.half_list:
            raise ValueError("adopt_lists takes full neighbour lists, for a solver that keeps them (fixed h, CPU, "
                             "no half lists)")
        self._adopt(recorded)

    def _adopt(self, recorded: dict[str, np.ndarray]) -> None:
        """Lists from their rows (``count``, ``rows``, ``wall_count``, ``wall_rows``, ``x_ref``), valid from now."""
        lists = self.lists
        for name, rows, n in (("count", "rows", lists.nbr_count.shape[0]),
                              ("wall_count", "wall_rows", lists.wall_count.shape[0]), ("x_ref", None, self._n_ref)):
            if recorded[name].shape[0] != n or (rows and recorded[rows].shape != (int(recorded[name].sum()),)):
                raise ValueError(f"recorded lists: {name} must have {n} entries" + (f" and {rows} their sum" if rows
                                                                                     else ""))
        for counts, rows, count_array, start_array, flat in (
                (recorded["count"], recorded["rows"], lists.nbr_count, lists.nbr_start, "nbr"),
                (recorded["wall_count"], recorded["wall_rows"], lists.wall_count, lists.wall_start, "wall_nbr")):
            counts = counts.astype(np.int32)
            count_array.assign(counts)
            start_array.assign(np.cumsum(counts, dtype=np.int32) - counts)
            rows = np.concatenate([rows, [0]]).astype(np.int32)  # never empty
            setattr(lists, flat, wp.array(rows, dtype=int, device=self.device))
        self._x_ref.assign(np.asarray(recorded["x_ref"], dtype=np.float32))
        self._list_valid = True

    # the bodies' arrays that change as a run goes on (the rest is the bodies' description)
    BODY_STATE = ("position", "orientation", "velocity", "angular_velocity", "velocity_pred", "angular_velocity_pred",
                  "acceleration", "angular_acceleration", "force", "shear_force", "torque")
    OPEN_STATE = ("free", "count", "flow", "outlet")  # the open boundaries' bookkeeping

    def snapshot(self) -> tuple[dict, dict[str, np.ndarray]]:
        """What the solver carries beyond the particles, for a checkpoint (:mod:`wsph.checkpoint`): ``(values,
        arrays)`` — the time [s], the steps, the first time step [s], the smoothing lengths that size the grid and
        the lists (``h_range``), the energy clamp events, and, where the lists are valid, the lists' rows (indices
        into the state as it stands) and reference positions [m]; the bodies' and the open boundaries' arrays.
        :meth:`restore` takes them back into a solver over the same particles."""
        values = {"time": self.time, "t_rates": self._t_rates, "steps": self.steps, "dt0": self._dt0,
                  "h_range": list(self.h_range), "clamp_events": self.clamp_events, "lists": None}
        arrays = {}
        lists = self.lists
        if self.key.neighbour_list and self._list_valid:
            count, wall_count = lists.nbr_count.numpy(), lists.wall_count.numpy()
            arrays = {"lists/count": count, "lists/rows": lists.nbr.numpy()[: int(count.sum())],
                      "lists/wall_count": wall_count,
                      "lists/wall_rows": lists.wall_nbr.numpy()[: int(wall_count.sum())],
                      "lists/x_ref": self._x_ref.numpy()}
            values["lists"] = "half" if self.key.half_list else "full"
            if self.key.half_list:
                arrays["lists/gap"] = lists.gap.numpy()
        if self.key.half_list:  # the chunks of the lists as recorded and of the next recording, valid lists or not
            values.update(chunk=lists.chunk, next_chunk=self._next_chunk, list_gap=self._list_gap)
        if self.bodies is not None:
            arrays.update({f"bodies/{name}": getattr(self.bodies, name).numpy() for name in self.BODY_STATE})
        if self.open is not None:
            arrays.update({f"open/{name}": getattr(self.open, name).numpy() for name in self.OPEN_STATE})
        return values, {name: np.array(a, copy=True) for name, a in arrays.items()}

    def restore(self, values: dict, arrays: dict[str, np.ndarray]) -> None:
        """Take back what :meth:`snapshot` gave, into a solver built over the same particles (their arrays as the
        snapshot's state held them) with ``time=values["time"]`` and ``h_range=values["h_range"]``: it then steps
        as the snapshot's solver would have, bit for bit. Lists of the other kind than this solver's (half or full)
        are left out: the first step records them anew (round-off apart, the same run). ``ValueError`` where an
        array does not fit."""
        if [float(v) for v in values["h_range"]] != list(self.h_range):
            raise ValueError(f"restore: the solver must be built with h_range={values['h_range']}, got "
                             f"{list(self.h_range)}")
        self.time, self._t_rates, self.steps = float(values["time"]), float(values["t_rates"]), int(values["steps"])
        self._dt0 = None if values["dt0"] is None else float(values["dt0"])
        self.params.clamps.zero_()
        self._clamps_before = int(values["clamp_events"])
        for prefix, owner, names in (("bodies", self.bodies, self.BODY_STATE), ("open", self.open, self.OPEN_STATE)):
            for name in names if owner is not None else ():
                target = getattr(owner, name)
                given = arrays.get(f"{prefix}/{name}")
                if given is None or len(given) != target.shape[0]:
                    raise ValueError(f"restore: {prefix}/{name} must have shape {target.shape}, got "
                                     f"{None if given is None else given.shape}")
                target.assign(given)
        kind = values.get("lists")
        self._list_valid = False
        if self.key.half_list and "next_chunk" in values:
            self.lists.chunk, self._next_chunk = int(values["chunk"]), int(values["next_chunk"])
            self._list_gap = int(values["list_gap"])
        if kind is None or not self.key.neighbour_list or (kind == "half") != self.key.half_list:
            return
        recorded = {name: arrays[f"lists/{name}"] for name in ("count", "rows", "wall_count", "wall_rows", "x_ref")}
        self._adopt(recorded)
        if kind == "half":
            self.lists.gap.assign(arrays["lists/gap"])

    def _rows(self, count: wp.array, start: wp.array, rows: wp.array) -> wp.array:
        """Row starts from the counts (compressed rows), and the rows' array, grown if it is too short."""
        counts = self._read(count)
        start.assign(np.concatenate([[0], np.cumsum(counts[:-1])]).astype(np.int32))
        total = int(counts.sum())
        if total > rows.shape[0]:
            return wp.zeros(total + total // 8 + 16, dtype=int, device=self.device)
        return rows

    def sort(self) -> None:
        """Reorder the particles by grid cell (actives first, then fixed ones), for memory locality.

        Copies the cell order to the host once; the per-particle values are unchanged, so the physics is
        the same and ``state.ids`` follows every particle. :meth:`advance_to` calls it every
        ``config.sort_every`` steps.
        """
        s = self.state
        self.grid.build(s.x, self._groups)
        parallel.launch_plain(_cell_order_kernel, s.n, [self.grid.id, self._cell_order], self.device)
        order = self._read(self._cell_order)
        order = np.concatenate([order[order < s.n_active], order[order >= s.n_active]]).astype(np.int32)
        s.permute(wp.array(order, dtype=wp.int32, device=self.device))
        if self.open is not None:
            self.open.recount()  # the free slots moved
        self._list_valid = False  # the list holds the old indices
        # nothing to recompute: every per-particle value moved with its particle, and the next step
        # rebuilds the grid

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] with kick-drift-kick leapfrog: :meth:`drift`, then :meth:`finish`.

        No host synchronisation on a CUDA device; on the CPU with a neighbour list, one scalar read per
        step decides whether the list is still valid. A kinematic body with a Python ``trajectory`` is set from
        the host before the step (not capture-safe: drive it from a Warp kernel instead).
        """
        self.drift(dt)
        self.finish(dt)

    def drift(self, dt: float) -> None:
        """The first part of :meth:`step`: the half kick and the drift of the particles, and the open boundaries'
        transfer (a split run may move particles between its domains before :meth:`finish`)."""
        if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive, finite time step [s], got {dt!r}")
        if _recording_tape() is not None:
            raise RuntimeError("Solver.step under a wp.Tape: its kernels have no adjoints and overwrite their state, "
                               "so the tape's gradients would be wrong; record the steps with "
                               "wsph.gradients.TapedRun (forward(tape=...) records them on a pipeline's own tape)")
        s, k, p, dev = self.state, self.kernels, self.params, self.device
        if self.key.damping and self.time >= self.config.settle_time:
            p.damping = 0.0
        parallel.launch(k["kick_drift"], s.n, [p, dt, s.arrays, s.arrays], dev)
        self._exchange("drifted")
        if self.open is not None:
            self._transfer(self.time + dt, dt)

    def finish(self, dt: float) -> None:
        """The rest of :meth:`step` after :meth:`drift` of ``dt`` [s]: the bodies' drift and their walls, the rates
        at the drifted state, the second half kick."""
        s, k, p, dev = self.state, self.kernels, self.params, self.device
        if self.key.damping and self.time >= self.config.settle_time:
            p.damping = 0.0
        self._t_rates = self.time + dt
        if self.key.bodies and self.bodies.moving:
            b = self.bodies
            b.follow_trajectories(self.time + dt)
            parallel.launch_plain(k["body_drift"], b.count, [p, dt, b.arrays], dev)
            parallel.launch(k["place_walls"], s.n_fixed, [p, s.arrays, b.arrays], dev, start=s.n_active)
        self._rates(eos=False)
        parallel.launch(k["kick"], s.n_active, [p, dt, s.arrays, s.arrays], dev)
        if self.key.bodies and self.bodies.moving:
            parallel.launch_plain(k["body_kick"], self.bodies.count, [dt, self.bodies.arrays], dev)
        self.time += dt
        self.steps += 1

    def invalidate_lists(self) -> None:
        """Have the next pass record the neighbour lists anew (as new particles do)."""
        self._list_valid = False

    def _transfer(self, t: float, dt: float) -> None:
        """Particles across the open boundaries in a step of ``dt`` [s] to ``t`` (one thread); new ones invalidate
        the neighbour lists. One small host read per step."""
        o, s = self.open, self.state
        if self.open_transfer is not None:
            created, exhausted = self.open_transfer(t, dt)
        else:
            inputs = [self.params, t, dt, s.arrays, s.ids, o.free, o.count, o.flow, o.outlet]
            parallel.launch_plain(self.kernels["open_transfer"], 1, inputs, self.device)
            free, _, created, exhausted = (int(v) for v in self._read(o.count))
        if exhausted:
            raise CapacityExhausted(f"open boundaries: no free slot for an inflow particle at t = {self.time:.6g} s "
                                    f"(capacity {o.capacity} active slots, all live): build the state with more "
                                    "free slots")
        if created:
            self._list_valid = False

    @property
    def clamp_events(self) -> int:
        """How many times an internal energy went below 0 and was set to 0 in the kicks since the start (0 without
        an energy equation): the energy the clamps added is not the scheme's (one host read)."""
        return self._clamps_before + int(self.params.clamps.numpy().sum())

    def stable_dt(self) -> float:
        """The largest stable time step [s] (Courant and force criteria) at the current state."""
        n = self.state.n_active
        return float(self._reduce(self.kernels["min_dt"], n, [n, self.state.arrays, self._dt_out], self._dt_out).min())

    def check(self, dt: float | None = None) -> None:
        """Raise :class:`SimulationDiverged` if any particle is unhealthy (see the ``health`` kernel)."""
        s = self.state
        found = self._reduce(self.kernels["health"], s.n_active, [s.n_active, *self._domain, s.arrays, self._health],
                             self._health)
        bad = np.flatnonzero(found[:, 0])
        if bad.size:  # the first bad block's first bad particle
            code, index = (int(v) for v in found[bad[0]])
            raise SimulationDiverged(self.steps, self.time, index,
                                     f"{HEALTH_CAUSES[code]} ({self._found(index)}){self._step_cause(dt)}")

    def _found(self, i: int) -> str:
        """What particle ``i`` holds (on an error only: host reads)."""
        s = self.state
        rho = (s.rho_pred if self.key.continuity else s.rho).numpy()[i]
        x, v = s.x.numpy()[i][: self.config.dim], s.v.numpy()[i][: self.config.dim]
        return (f"x = {np.array2string(x, precision=4)} m, v = {np.array2string(v, precision=4)} m/s, "
                f"rho = {rho:.4g}, p = {s.p.numpy()[i]:.4g}")

    def _step_cause(self, dt: float | None) -> str:
        """The time step's part in a divergence, where it has one: a fixed step above the stable one, or a Courant
        factor above 1, past leapfrog's stability (the dam break's sweep: stable at 1.2, diverged at 1.4)."""
        stable = self.stable_dt()
        if dt is not None and math.isfinite(stable) and dt > stable:
            return f"; the fixed time step {dt:.3g} s exceeds the stable {stable:.3g} s (Courant condition)"
        if dt is None and self.config.courant > 1.0:
            return (f"; the Courant factor {self.config.courant:g} is above 1, past leapfrog's stability "
                    "(lower courant)")
        return ""

    def advance_to(self, t_end: float, dt: float | None = None, callback=None, check_every: int = 10) -> None:
        """Step until ``time == t_end``: adaptive steps (or fixed ``dt``), the last one cut to land on t_end.

        ``callback(solver)`` runs after every step; every ``check_every`` steps and at the end the state
        is checked (:meth:`check`), and a time step that collapses below 1e-6 of the first one raises
        :class:`SimulationDiverged`.
        """
        if not (isinstance(t_end, numbers.Real) and math.isfinite(t_end)):
            raise ValueError(f"t_end must be a finite time [s], got {t_end!r}")
        if dt is not None and not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be None (adaptive) or a positive, finite time step [s], got {dt!r}")
        while self.time < t_end * (1.0 - 1e-12):
            step = dt if dt is not None else self.stable_dt()
            if self._dt0 is None:
                self._dt0 = step
            if not (math.isfinite(step) and step > 1e-6 * self._dt0):
                self.check(dt)
                dt_p = self.state.dt_p.numpy()[: self.state.n_active]
                if self.open is not None:  # not a free slot
                    dt_p = np.where(self.state.kind.numpy()[: self.state.n_active] == DEAD, np.inf, dt_p)
                worst = int(np.argmin(dt_p))  # the particle that limits
                raise SimulationDiverged(self.steps, self.time, worst,
                                         f"the time step collapsed to {step:.3g} s (from {self._dt0:.3g} s) at "
                                         f"this particle ({self._found(worst)}), its acceleration or sound speed "
                                         f"blowing up{self._step_cause(dt)}")
            self.step(min(step, t_end - self.time))
            if self.config.sort_every and self.steps % self.config.sort_every == 0:
                self.sort()
            if callback is not None:
                callback(self)
            if check_every and self.steps % check_every == 0:
                self.check(dt)
        self.check(dt)

    def kinetic_energy(self) -> float:
        """Total kinetic energy of the active particles [J], in float64."""
        v = self.state.numpy("v").astype(np.float64)
        m = self.state.numpy("m").astype(np.float64)
        return float(0.5 * np.sum(m * np.sum(v * v, axis=1)))

    def total_energy(self) -> float:
        """Kinetic plus internal energy of the active particles [J], in float64."""
        e = self.kinetic_energy()
        if self.state.has_energy:
            m = self.state.numpy("m").astype(np.float64)
            e += float(np.sum(m * self.state.numpy("u").astype(np.float64)))
        return e

    def momentum(self) -> np.ndarray:
        """Total momentum of the active particles [kg m/s], float64, 3 components."""
        v = self.state.numpy("v").astype(np.float64)
        m = self.state.numpy("m").astype(np.float64)
        return np.sum(m[:, None] * v, axis=0)
