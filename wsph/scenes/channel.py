"""A 2D channel with open ends: plane Poiseuille flow between no-slip walls, fluid entering through an inflow
buffer at x = 0 and leaving through an outflow buffer at x = L (:mod:`wsph.open_boundaries`).

The liquid is weakly compressible (linear EOS, ``c0 = c0_factor u_max``), with the continuity density and
delta-SPH, Morris' laminar viscosity and Adami's no-slip walls (the physics of the periodic Poiseuille test);
it starts in the steady state of the inflow's profile: the velocity everywhere, the pressure falling linearly
from the plane Poiseuille gradient ``dp/dx = -8 rho0 nu u_max / H^2`` to the outlet's pressure at the outlet.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .. import eos as _eos
from .. import kernels as _kernels
from ..bodies import Bodies, Body
from ..geometry import Sphere, lattice_points, obstacle_points
from ..open_boundaries import DEAD, FLUID, INLET, OUTLET, inflow_velocity, parabolic, uniform
from ..probes import Probes, vector_component
from ..solver import DELTA_GRADIENTS, OUTLETS, SolverConfig, check_range
from ..state import ParticleState
from .tank import layers_for, pad3
from .validate import Floats, check_count, check_positive, check_solver_options

__all__ = ["open_channel", "Channel", "Cylinder", "INFLOWS", "SCHAEFER_TUREK_2D1", "recirculation_length"]

# Schäfer & Turek (1996), benchmark 2D-1 (Re = 20, steady): their reference intervals are C_D 5.57-5.59,
# C_L 0.0104-0.0110, the pressure difference between the cylinder's front and back points
# p(0.15, 0.2) - p(0.25, 0.2) = 0.1172-0.1176 Pa (rho0 = 1 kg/m^3) and the recirculation length behind it
# (from its back point to where the centre line's velocity turns downstream) 0.0842-0.0852 m; their mid-points
SCHAEFER_TUREK_2D1 = {"cd": 5.58, "cl": 0.0106, "dp": 0.1174, "la": 0.0847}
WAKE_READ = 4.0  # the recirculation length is sought over this many diameters behind the cylinder

INFLOWS = ("parabolic", "uniform")
SPARE = 0.25  # free slots reserved, a fraction of the live particles


def open_channel(length: float, height: float, spacing: float, u_mean: float | None, nu: float, rho0: float = 1.0,
                 inflow="parabolic", kernel: str = "wendland_c4", h_factor: float | None = None,
                 c0_factor: float = 10.0, delta: float = 0.1, courant: float = 0.4, outlet_pressure: float = 0.0,
                 bodies=(), spare: int | None = None, outlet: str = "characteristic",
                 delta_gradient: str = "hydrostatic", shift: float = 0.0, u_max: float | None = None, device=None):
    """``(SolverConfig, ParticleState)`` of the open channel ``[0, length] x [0, height]`` [m].

    Args:
        length, height: the channel's length L and height H [m].
        spacing: particle spacing dx [m]; H must be a whole number of spacings.
        u_mean: a named inflow's mean speed U [m/s] (parabolic: maximum 1.5 U); None with a user function.
        nu: kinematic viscosity [m^2/s].
        rho0: density [kg/m^2] (2D).
        inflow: ``"parabolic"`` or ``"uniform"``, or the user's Warp function ``(x: wp.vec3, t: float) ->
            wp.vec3`` [m/s] (a profile that changes in time: a ramped start, a pulse), which the buffer's kernel
            is specialised on, evaluated over the whole fluid at t = 0 (the fluid starts with that velocity, at
            the outlet's pressure), in the inflow buffer every step, and in the outflow buffer and its section
            as the reference its drift and sound wave are measured from; its z-velocity must be 0 (the channel is
            2D).
        kernel, h_factor: smoothing kernel and ``h = h_factor dx``.
        c0_factor: ``c0 = c0_factor u_max`` (Mach 0.1 at 10).
        delta: delta-SPH coefficient.
        courant: Courant factor.
        outlet_pressure: the outlet's pressure [Pa] (the pressure level).
        bodies: fixed rigid bodies in the channel (:class:`wsph.bodies.Body`; the fluid's force on each is logged),
            clear of the walls and the buffers by a support.
        spare: free slots for particles the inflow creates ahead of those the outflow removes (default a quarter
            of the live particles, at least 64).
        outlet: the outlet's treatment, ``"characteristic"`` (non-reflecting) or ``"pressure"``
            (:class:`wsph.solver.SolverConfig`).
        delta_gradient: the density gradient delta-SPH leaves alone, ``"hydrostatic"`` or ``"renormalised"``
            (:class:`wsph.solver.SolverConfig`).
        shift: particle-shifting coefficient A (Lind et al. 2012), the fluid moved by ``-A (H/2) u_max dt grad C``
            each step towards a uniform arrangement, which the continuity and momentum equations see
            (``SolverConfig.shift_continuity``, ``shift_momentum``); 0 = off.
        u_max: a user inflow function's largest speed [m/s], > 0, which sets the sound speed and the shifting's
            scale (a named inflow's follows from ``u_mean``).
        device: Warp device.
    """
    dx = float(spacing)
    rows = round(height / dx)
    if rows < 4 or not math.isclose(rows * dx, height, rel_tol=1e-6):
        raise ValueError(f"spacing must divide the channel height {height} m into at least 4 rows, got {dx}")
    named = isinstance(inflow, str)
    if named and inflow not in INFLOWS or not named and not isinstance(inflow, wp.Function):
        raise ValueError(f"inflow must be one of {', '.join(INFLOWS)} or a Warp function (x: wp.vec3, t: float) -> "
                         f"wp.vec3, got {inflow!r}")
    if named:  # a named profile's speed is its mean, a user function's its largest
        speed, value, other, other_value = "u_mean", u_mean, "u_max", u_max
    else:
        speed, value, other, other_value = "u_max", u_max, "u_mean", u_mean
    if other_value is not None:
        raise ValueError(f"{other} is not for this inflow (a named profile takes u_mean [m/s], a user function "
                         f"u_max [m/s]), got {other}={other_value!r}")
    if isinstance(value, bool) or not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{speed} must be > 0 [m/s] (u_max: a user function's largest speed, c0 = c0_factor "
                         f"u_max), got {value!r}")
    hf, radius, layers = _reach(kernel, h_factor, dx)
    buffer = layers * dx
    _check_length(length, buffer)
    if named:
        u_max = 1.5 * u_mean if inflow == "parabolic" else u_mean
        profile = parabolic(u_max, 0.0, height) if inflow == "parabolic" else uniform(u_mean)
    else:
        profile = inflow
    c0 = c0_factor * u_max
    eos = _eos.linear(rho0, c0)
    bodies = list(bodies)
    _check_bodies(bodies, length, height, radius, buffer)
    liquid = lattice_points((-buffer, 0.0), (length + buffer, height), dx, origin=(-buffer, 0.0))
    for b in bodies:
        liquid = liquid[b.shape.signed_distance(liquid) >= 0.0]
    x, y = liquid[:, 0], liquid[:, 1]
    kind = np.where(x < 0.0, INLET, np.where(x >= length, OUTLET, FLUID)).astype(np.int32)
    if named:
        u = np.zeros((len(y), 3))
        u[:, 0] = 4.0 * u_max * y * (height - y) / height**2 if inflow == "parabolic" else u_mean
    else:
        u = inflow_velocity(profile, pad3(liquid), 0.0, device)
    gradient = 8.0 * rho0 * nu * u_max / height**2 if inflow == "parabolic" else 0.0  # a user's: unknown
    # the linear EOS, p = c0^2 (rho - rho0): the outlet's level plus the plane Poiseuille drop ahead of it
    rho = rho0 + (outlet_pressure + gradient * (length - x)) / c0**2
    spare = max(64, int(SPARE * len(liquid))) if spare is None else int(spare)
    walls = np.concatenate([
        lattice_points((-buffer, -buffer), (length + buffer, 0.0), dx, origin=(-buffer, -buffer)),
        lattice_points((-buffer, height), (length + buffer, height + buffer), dx, origin=(-buffer, height)),
    ])
    # a circle's wall fitted rings (mirror-symmetric about y = y_c at any spacing), other shapes' the lattice's
    body_walls = [obstacle_points(b.shape, dx, layers, origin=(-buffer, 0.0)) for b in bodies]
    walls = np.concatenate([walls, *body_walls])
    positions = np.concatenate([liquid, np.zeros((spare, 2)), walls])
    velocity = np.zeros((len(positions), 3))
    velocity[: len(liquid)] = u
    density = np.concatenate([rho, np.full(spare, rho0), np.full(len(walls), rho0)])
    cfg = SolverConfig(
        dim=2, eos=eos, kernel=kernel, h_factor=hf, adaptive_h=False, density="continuity", delta=delta,
        delta_gradient=delta_gradient, viscosity="none", nu=nu, walls=True, no_slip=True, courant=courant,
        box_lo=(-buffer, -buffer), box_hi=(length + buffer, height + buffer), inlet_x=0.0, outlet_x=length,
        buffer_length=buffer, inflow=profile, outlet_pressure=outlet_pressure, outlet=outlet, bodies=bool(bodies),
        # the bodies are wholly immersed: their forces measured from the pressure level the outlet holds
        force_reference_pressure=outlet_pressure if bodies else 0.0,
        # an open flow's shifting in its continuity equation too, so the fluid keeps its particle count, and in
        # its momentum equation, so a shifted particle takes the velocity where it is moved to
        shift_coefficient=shift, shift_speed=u_max if shift > 0.0 else 0.0, shift_continuity=shift > 0.0,
        shift_momentum=shift > 0.0,
    )
    state = ParticleState.for_config(cfg, pad3(positions), velocity, rho0 * dx * dx * np.ones(len(positions)),
                                     density, n_fixed=len(walls), smoothing_lengths=np.full(len(positions), hf * dx),
                                     device=device)
    state.kind.assign(np.concatenate([kind, np.full(spare, DEAD, dtype=np.int32)]))
    if bodies:
        ends = len(positions) - sum(len(w) for w in body_walls) + np.cumsum([len(w) for w in body_walls])
        Bodies(bodies, device=state.device).attach(state, [np.arange(e - len(w), e)
                                                          for e, w in zip(ends, body_walls, strict=True)])
    return cfg, state


def _reach(kernel: str, h_factor: float | None, dx: float):
    """``(h_factor, support radius [m], wall and buffer layers)`` of the kernel at spacing dx."""
    k = _kernels.get(kernel)
    hf = k.default_h_factor if h_factor is None else float(h_factor)
    radius = k.support * hf * dx
    return hf, radius, layers_for(radius, dx)


def _check_length(length: float, buffer: float) -> None:
    if length < 2.0 * buffer:
        raise ValueError(f"channel: the length must be at least two buffer lengths ({2.0 * buffer:.3g} m), got "
                         f"{length}")


def _check_bodies(bodies, length: float, height: float, radius: float, buffer: float) -> None:
    """Fixed 2D bodies clear of the walls and the buffers by a support."""
    for b in bodies:
        lo, hi = b.shape.bounds()
        if b.motion != "fixed" or b.dim != 2:
            raise ValueError(f"body {b.name!r}: the channel takes fixed 2D bodies, got a {b.motion} {b.dim}D one")
        if lo[0] < buffer + radius or hi[0] > length - buffer - radius or lo[1] < radius or hi[1] > height - radius:
            raise ValueError(f"body {b.name!r} (bounds {np.round(lo, 6).tolist()} .. {np.round(hi, 6).tolist()} m) "
                             f"must clear the walls and the buffers by a support ({radius:.3g} m): x in "
                             f"[{buffer + radius:.3g}, {length - buffer - radius:.3g}], y in [{radius:.3g}, "
                             f"{height - radius:.3g}] m")


def recirculation_length(offsets, u) -> float:
    """Where the velocity ``u`` [m/s] read along a body's wake axis at ``offsets`` [m] behind it (rising from 0)
    last turns downstream from running upstream: the end of the recirculation [m] (linear between the readings;
    the last crossing, so that the noise of the slow flow next to the body cannot end it early); 0 where it never
    runs upstream, the last offset where it never turns back."""
    offsets, u = np.asarray(offsets, dtype=np.float64), np.asarray(u, dtype=np.float64)
    if offsets.shape != u.shape or offsets.ndim != 1:
        raise ValueError(f"offsets and u must be two 1D arrays of one length, got {offsets.shape} and {u.shape}")
    upstream = np.flatnonzero(u < 0.0)
    if upstream.size == 0:
        return 0.0
    k = int(upstream[-1]) + 1  # u[k - 1] < 0 <= u[k]
    if k == len(u):
        return float(offsets[-1])
    return float(offsets[k - 1] + (offsets[k] - offsets[k - 1]) * (-u[k - 1]) / (u[k] - u[k - 1]))


@dataclass(frozen=True)
class Channel:
    """Plane Poiseuille flow through an open channel: inflow at x = 0, outflow at x = L, no-slip walls.

    Attributes:
        channel: the channel's length and height L,H [m], each > 0.
        particles: approximate number of fluid particles [-], >= 200 (sets the spacing; H a whole number of them).
        t_end: end time [s], > 0.
        inflow: the inflow's profile [-], parabolic or uniform.
        u_mean: the inflow's mean speed U [m/s], > 0.
        nu: kinematic viscosity [m^2/s], > 0.
        rho0: density [kg/m^2], > 0.
        kernel: smoothing kernel [-], a name of ``wsph kernels``.
        h_factor: smoothing length over the particle spacing [-], in (0, 20] (default: the kernel's).
        c0_factor: sound speed over the largest inflow speed [-], > 0.
        delta: delta-SPH density diffusion coefficient [-], in [0, 1].
        courant: Courant factor [-], in (0, 10].
        outlet: the outlet [-], characteristic (non-reflecting) or pressure (holds the level; reflects sound).
        delta_gradient: what delta-SPH leaves alone [-], hydrostatic (a still liquid's density gradient) or
            renormalised (each particle's own, an extra pair pass; Antuono et al. 2010).
        shift: particle-shifting coefficient A in dr = -A (H/2) u_max dt grad C [-], in [0, 100] (0: off; Lind et
            al. 2012): keeps the particles round a body regular.
    """

    channel: Floats = (1.0, 0.2)
    particles: int = 2000
    t_end: float = 2.0
    inflow: str = "parabolic"
    u_mean: float = 0.2
    nu: float = 1.0e-3
    rho0: float = 1.0
    kernel: str = "wendland_c4"
    h_factor: float | None = None
    c0_factor: float = 10.0
    delta: float = 0.1
    courant: float = 0.4
    outlet: str = "characteristic"
    delta_gradient: str = "hydrostatic"
    shift: float = 0.0
    history: list = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self):
        check_count("particles", self.particles, 200)
        check_solver_options(self)
        check_positive(self, "t_end", "u_mean", "nu", "rho0", "c0_factor")
        check_range("shift", self.shift, 0.0, 100.0)
        if len(self.channel) != 2 or not all(math.isfinite(v) and v > 0 for v in self.channel):
            raise ValueError(f"channel must be two positive lengths L,H [m], got {self.channel!r}")
        if self.inflow not in INFLOWS:
            raise ValueError(f"inflow must be one of {', '.join(INFLOWS)}, got {self.inflow!r}")
        if self.outlet not in OUTLETS:
            raise ValueError(f"outlet must be one of {', '.join(OUTLETS)}, got {self.outlet!r}")
        if self.delta_gradient not in DELTA_GRADIENTS:
            raise ValueError(f"delta_gradient must be one of {', '.join(DELTA_GRADIENTS)}, got "
                             f"{self.delta_gradient!r}")
        _kernels.get(self.kernel)
        _, radius, layers = _reach(self.kernel, self.h_factor, self.spacing)
        _check_length(self.channel[0], layers * self.spacing)
        _check_bodies(self._bodies(), *self.channel, radius, layers * self.spacing)

    def _bodies(self) -> list:
        return []

    @property
    def spacing(self) -> float:
        length, height = self.channel
        dx = math.sqrt(length * height / self.particles)
        return height / max(4, round(height / dx))

    def config(self):
        """The solver configuration (that of :meth:`build`, which samples the particles to find it)."""
        return self.build("cpu")[0]

    def build(self, device=None):
        length, height = self.channel
        self.history.clear()
        return open_channel(length, height, self.spacing, self.u_mean, self.nu, self.rho0, self.inflow, self.kernel,
                            self.h_factor, self.c0_factor, self.delta, self.courant, outlet=self.outlet,
                            delta_gradient=self.delta_gradient, shift=self.shift, device=device)

    def monitor(self, state, t: float) -> None:
        """Every 0.01 s: (t, mass in, mass out, mean pressure of the fluid in the middle fifth of the channel)."""
        if self.history and t < self.history[-1][0] + 0.01:
            return
        length = self.channel[0]
        kind = state.kind.numpy()[: state.n_active]
        x = state.x.numpy()[: state.n_active, 0]
        middle = (kind == FLUID) & (np.abs(x - 0.5 * length) < 0.1 * length)
        report = state.open.report()
        self.history.append((t, report["mass_in"], report["mass_out"], float(state.p.numpy()[: state.n_active]
                                                                               [middle].mean())))

    def exact_velocity(self, y) -> np.ndarray:
        """The inflow's profile u(y) [m/s], which plane Poiseuille flow keeps along the channel."""
        height = self.channel[1]
        if self.inflow == "uniform":
            return np.full(np.shape(y), self.u_mean)
        return 6.0 * self.u_mean * np.asarray(y) * (height - np.asarray(y)) / height**2

    SCORE_UNITS = {"mass_in": "kg/m", "mass_out": "kg/m", "mass_inside": "kg/m"}  # per unit depth

    def score(self, state, t) -> dict:
        """The fluid's velocity against the inflow's profile (largest error over the largest speed), the outflow's
        mass rate over the inflow's and the middle's pressure swing over the dynamic pressure, over the last
        half; the fluid's mean density over rho0, less 1, at the end."""
        if len(self.history) < 10:
            return {}
        kind = state.kind.numpy()[: state.n_active]
        fluid = kind == FLUID
        x, v = state.x.numpy()[: state.n_active][fluid], state.v.numpy()[: state.n_active][fluid]
        exact = self.exact_velocity(x[:, 1])
        h = np.array(self.history)
        late = h[h[:, 0] >= 0.5 * h[-1, 0]]
        rate_in = (late[-1, 1] - late[0, 1]) / (late[-1, 0] - late[0, 0])
        rate_out = (late[-1, 2] - late[0, 2]) / (late[-1, 0] - late[0, 0])
        dynamic = 0.5 * self.rho0 * self.u_mean**2
        report = state.open.report()
        return {"profile_error": float(np.max(np.abs(v[:, 0] - exact)) / np.max(self.exact_velocity(x[:, 1]))),
                "cross_flow": float(np.max(np.abs(v[:, 1])) / float(np.max(exact))),
                "outflow_over_inflow": float(rate_out / rate_in) if rate_in > 0 else float("nan"),
                "pressure_swing": 0.5 * float(np.ptp(late[:, 3])) / dynamic,
                "density_error": float(np.mean(state.rho.numpy()[: state.n_active][fluid])) / self.rho0 - 1.0,
                "mass_in": report["mass_in"], "mass_out": report["mass_out"], "mass_inside": report["mass_inside"]}


@dataclass(frozen=True)
class Cylinder(Channel):
    """The flow past a circular cylinder in a channel (Schäfer & Turek 1996): the channel's set-up with a fixed
    cylinder, no-slip; its drag and lift coefficients ``C_D = 2 F_x / (rho0 U^2 D)``, ``C_L = 2 F_y / (rho0 U^2 D)``
    (U the mean inflow speed), where the lift oscillates the Strouhal number ``St = f D / U``, and the benchmark's
    two flow quantities: the pressure difference between the cylinder's front and back points and the length of
    the recirculation behind it.

    Attributes:
        diameter: the cylinder's diameter D [m], > 0.
        centre: its centre x,y [m].
        outlet_pressure: the outlet's pressure [Pa], >= 0 (default: rho0 u_max^2): a background that keeps the
            wake's pressure positive (without one and without shifting the fluid opens voids, the tensile
            instability: 1.7% of the particles lost in 6 s at 0, D = 10 spacings). The fluid starts at this level,
            the plane Poiseuille drop above it. The cylinder's force is measured from it
            (``SolverConfig.force_reference_pressure``): the symmetric pressure gradient's sum of a constant
            pressure does not cancel round the body's disordered neighbours (at D = 10 spacings, C_D over 2-6 s,
            the exact reaction gives 5.76 at this level, 5.43 measured from it).
        delta_gradient: what delta-SPH leaves alone [-], hydrostatic (default) or renormalised, as the channel's.
            The hydrostatic form diffuses the flow's own density gradient where the body truncates the fluid's
            support, at a rate that does not fall with the resolution, and lowers the drag and the front-back
            pressure difference. The renormalised form gives C_D 5.688 (+1.9%) and the pressure difference
            0.1259 Pa (+7%) at 10 spacings (3-8 s), 5.796 (+3.9%) and 0.133 Pa (+13%) at 14 (2-6 s): further from
            the reference at the finer resolution, where the hydrostatic form converges from below
            (docs/validation.md).
        shift: particle-shifting coefficient A [-], in [0, 100] (default 2), as the channel's: the particles
            round the body and in its wake stay regular (without shifting the drag reads +4 to +5%); with the
            cylinder's wall sampled as fitted rings (:func:`wsph.geometry.ring_points`) the drag is within 1.5% of
            Schäfer & Turek's at 10, 14 and 20 spacings. The continuity equation sees the shifting
            (``SolverConfig.shift_continuity``: without it the fluid's particle count drifts down, -2% over 1-6 s
            at 10 spacings, thinning along the wake), and so does the momentum equation
            (``SolverConfig.shift_momentum``: without it the lift reads 2-3x the reference from 12 spacings, with
            it 0.0123 over 3-40 s at 14 against 0.0106; docs/validation.md).
        average_from: the start of the window the score averages the coefficients over [s], in [0, t_end)
            (default: the last half).
    """

    channel: Floats = (2.2, 0.41)
    particles: int = 9000
    t_end: float = 8.0
    diameter: float = 0.1
    centre: Floats = (0.2, 0.2)
    outlet_pressure: float | None = None
    shift: float = 2.0
    average_from: float | None = None
    _probes: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    def __post_init__(self):
        check_positive(self, "diameter")
        if len(self.centre) != 2 or not all(math.isfinite(v) for v in self.centre):
            raise ValueError(f"centre must be two finite coordinates x,y [m], got {self.centre!r}")
        if self.outlet_pressure is not None and not (math.isfinite(self.outlet_pressure)
                                                     and self.outlet_pressure >= 0.0):
            raise ValueError(f"outlet_pressure must be >= 0 [Pa], got {self.outlet_pressure!r}")
        super().__post_init__()
        a = self.average_from
        if a is not None and (isinstance(a, bool) or not isinstance(a, numbers.Real) or not 0.0 <= a < self.t_end):
            raise ValueError(f"average_from must be in [0, t_end) = [0, {self.t_end}) [s], got {a!r}")

    SCORE_UNITS = {**Channel.SCORE_UNITS, "dp": "Pa", "dp_se": "Pa", "la": "m", "la_se": "m"}
    DEVELOPED = 3.0  # [s]: the flow round the cylinder develops over its first seconds (the start's transients
    # ring for a few); the validations average from 3 s or later

    def score_note(self, t: float) -> str | None:
        """Why the score of a run to ``t`` [s] means nothing yet, else None: its window (from ``average_from``,
        default ``t / 2``) must begin once the flow has developed, at :attr:`DEVELOPED` s or later."""
        start = 0.5 * t if self.average_from is None else self.average_from
        if start >= self.DEVELOPED * (1.0 - 1e-9):
            return None
        remedy = (f"give --average-from {self.DEVELOPED:g} or later" if self.average_from is not None else
                  f"run to --t-end {2.0 * self.DEVELOPED:g} or more, or give --average-from {self.DEVELOPED:g}")
        return (f"the score would average from {start:g} s, while the flow develops (its first {self.DEVELOPED:g} "
                f"s): {remedy}")

    def _bodies(self) -> list:
        return [Body("cylinder", Sphere(tuple(self.centre), 0.5 * self.diameter), "fixed")]

    def build(self, device=None):
        length, height = self.channel
        self.history.clear()
        u_max = 1.5 * self.u_mean if self.inflow == "parabolic" else self.u_mean
        p_out = self.rho0 * u_max**2 if self.outlet_pressure is None else self.outlet_pressure
        return open_channel(length, height, self.spacing, self.u_mean, self.nu, self.rho0, self.inflow, self.kernel,
                            self.h_factor, self.c0_factor, self.delta, self.courant, outlet_pressure=p_out,
                            bodies=self._bodies(), outlet=self.outlet, delta_gradient=self.delta_gradient,
                            shift=self.shift, device=device)

    def monitor(self, state, t: float) -> None:
        """Every 0.01 s: the channel's record, the fluid's force on the cylinder, the pressure difference between
        its front and back points (upstream and downstream on its centre line) and the recirculation length behind
        it, read by linear probes (:class:`wsph.probes.Probes`, ``fit="linear"``: the front and back points, and
        the centre line behind the cylinder every quarter spacing, whose velocity turns downstream at the end of
        the recirculation; 0 where it never turns upstream; the pressure and the velocity read over one grid, the
        velocity in place, :func:`wsph.probes.vector_component`), and the force's shear part
        (``Bodies.shear_force``)."""
        before = len(self.history)
        super().monitor(state, t)
        if len(self.history) > before:
            f = state.bodies.force.numpy()[0]
            p, u = self._probes_for(state).read([state.p, vector_component(state.v, 0)])  # no gravity here
            shear = state.bodies.shear_force.numpy()[0]
            self.history[-1] = (*self.history[-1], float(f[0]), float(f[1]), float(p[0] - p[1]),
                                recirculation_length(self._wake_offsets, u[2:]), float(shear[0]), float(shear[1]))

    @property
    def _wake_offsets(self) -> np.ndarray:
        """The wake probes' distances behind the cylinder's back point [m]: every quarter spacing, to
        ``WAKE_READ`` diameters or the outlet, whichever is nearer."""
        reach = min(WAKE_READ * self.diameter, self.channel[0] - self.centre[0] - 0.5 * self.diameter)
        return np.arange(0.0, reach, 0.25 * self.spacing)

    def _probes_for(self, state) -> Probes:
        """The front, back and wake probes, made once for ``state``."""
        if self._probes.get("state") is not state:
            (xc, yc), r = self.centre, 0.5 * self.diameter
            wake = [("probe", f"wake{k}", (xc + r + d, yc)) for k, d in enumerate(self._wake_offsets)]
            self._probes.update(state=state, probes=Probes(
                state, self.kernel, float(state.h.numpy()[0]), 2,
                [("probe", "front", (xc - r, yc)), ("probe", "back", (xc + r, yc)), *wake],
                ((0.0, 0.0), tuple(self.channel)), fit="linear"))
        return self._probes["probes"]

    def score(self, state, t) -> dict:
        """Drag and lift coefficients from ``average_from`` (mean, min, max, and the mean's standard error
        ``cd_se``, ``cl_se`` from the spread of its one-second block means, where it holds at least three: a rough
        estimate from few blocks), the front-back pressure difference ``dp`` [Pa] and the recirculation length
        ``la`` [m] (means, with ``dp_se``, ``la_se`` likewise; Schäfer & Turek's 0.1174 Pa and 0.0847 m for
        2D-1), the coefficients' shear parts ``cd_shear``, ``cl_shear`` (means, with ``_se``; the rest the
        pressure's; a finite-element solution's 1.946 and 0.0038, ``wsph/data/schafer_turek_2d1_fem.csv``),
        the Strouhal number where the lift oscillates, the mass in and out; empty until the window holds two
        records.

        The coefficients swing with the channel's sound (at Mach 0.1, 10 spacings: 84% of the lift's variance at
        2-10 Hz, peaks at 9-10 Hz, sound standing across the gaps between the cylinder and the walls, c0 / 2 gap,
        and at 3 Hz): C_D's standard deviation is about 4% (its one-second means within 1%), C_L's 0.38 (its
        one-second means +-0.04, so that a mean over 9 s is known to about +-0.012, the size of the reference
        0.0106)."""
        if len(self.history) < 10:
            return {}
        h = np.array(self.history)
        late = h[h[:, 0] >= (0.5 * h[-1, 0] if self.average_from is None else self.average_from)]
        if len(late) < 2:  # the window has not begun (or holds one record)
            return {}
        scale = 2.0 / (self.rho0 * self.u_mean**2 * self.diameter)
        cd, cl, dp, la = scale * late[:, 4], scale * late[:, 5], late[:, 6], late[:, 7]
        cd_shear, cl_shear = scale * late[:, 8], scale * late[:, 9]
        out = {"cd": float(cd.mean()), "cd_min": float(cd.min()), "cd_max": float(cd.max()),
               "cl": float(cl.mean()), "cl_min": float(cl.min()), "cl_max": float(cl.max()), "dp": float(dp.mean()),
               "la": float(la.mean()), "cd_shear": float(cd_shear.mean()), "cl_shear": float(cl_shear.mean())}
        blocks = np.floor(late[:, 0] - late[0, 0]).astype(int)  # one-second blocks from the window's start
        full = [k for k in np.unique(blocks) if np.ptp(late[blocks == k, 0]) >= 0.9]  # a partial last one left out
        if len(full) >= 3:
            for name, series in (("cd", cd), ("cl", cl), ("dp", dp), ("la", la), ("cd_shear", cd_shear),
                                 ("cl_shear", cl_shear)):
                means = np.array([series[blocks == k].mean() for k in full])
                out[f"{name}_se"] = float(means.std(ddof=1) / math.sqrt(len(means)))
        times = np.linspace(late[0, 0], late[-1, 0], len(late))  # the record's times, evened out for a spectrum
        power = np.abs(np.fft.rfft(np.interp(times, late[:, 0], cl) - cl.mean())) ** 2
        if len(power) > 8:
            peak = 1 + int(np.argmax(power[1:]))
            window = late[-1, 0] - late[0, 0]
            # a shedding lift: one frequency holds most of the swing, at least three periods in the window
            if power[max(1, peak - 2): peak + 3].sum() > 0.5 * power[1:].sum() and peak >= 3:
                out["strouhal"] = (peak / window) * self.diameter / self.u_mean
        report = state.open.report()
        out.update(mass_in=report["mass_in"], mass_out=report["mass_out"], mass_inside=report["mass_inside"])
        return out
