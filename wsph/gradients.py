"""Gradients through the liquid solver: fixed-step runs recorded on a ``wp.Tape`` (reverse-mode differentiation).

:class:`TapedRun` advances a :class:`~wsph.solver.Solver`'s physics by a fixed number of fixed time steps with the
solver's own kernels compiled with their adjoints (``Spec.of(key, backward=True)``), each step's kick-drift, wall
state, force pass and closing kick writing a state of its own, so that no array the tape recorded is overwritten
before ``backward()`` (Warp evaluates a kernel's adjoint at its arrays' values as they stand then). What the
pipeline measures of any step (:attr:`TapedRun.stages`; :meth:`TapedRun.probe_pressure`,
:meth:`TapedRun.gauge_height`, :meth:`TapedRun.wall_force`, a particle field) is a scalar loss its own kernel writes
inside ``with run.tape:``;
``run.tape.backward(loss)`` then leaves ``d loss / d x0``, ``d loss / d v0`` and ``d loss / d rho0`` in
``run.x0.grad``, ``run.v0.grad`` and ``run.rho0.grad`` (:meth:`TapedRun.gravity_gradient` its derivative by a
uniform body force, :meth:`TapedRun.viscosity_gradient` by the laminar viscosity :attr:`TapedRun.nu`).
``forward(tape=...)`` records on a pipeline's own tape instead, so that its backward reaches the pipeline's inputs.

What the tape holds, and what it does not:

- The neighbour lists are those the solver recorded at the initial positions, out to ``(1 + neighbour_skin) H``,
  and fixed over the run: the gradient is that of a fixed neighbour set (Warp's hash-grid queries carry no
  gradient, as index sets have none). A pair that enters the support within the skin is exact (the kernel falls to
  0 smoothly at H); :meth:`TapedRun.forward` refuses a run in which a particle moved more than half the skin.
  Longer runs are segments (``previous=``), the lists re-recorded between them, the gradients carried back with
  :meth:`TapedRun.backward_from`.
- The lists are full lists (each pair evaluated from both sides, gather only): the half lists' reactions are
  scattered into the other particle, which the tape cannot replay. The force pass then does twice the half-list
  pass's pair work.
- No re-sort and no list re-recording inside a segment (the tape's indices are the initial ones).
- Warp's adjoint of a neighbour loop sees its sums only where they are stored: the wall pass, whose sums are
  divided, stores them and a kernel of their own finishes them (``wall_finish``); the moment normalisations, which
  divide inside the force pass, are refused.
- The physics: fixed h, the continuity equation, a barotropic EOS (Tait or linear), the pressure gradient in either
  form, laminar viscosity, delta-SPH's hydrostatic diffusion, gravity, periodic boxes and Adami walls, fixed or
  moving by prescribed rows (``wall_motion=True``: their positions, velocities and accelerations step by step).
  Artificial viscosity is taped, but it acts on approaching pairs only: where pairs sit at ``v_ab . r_ab = 0`` (a
  liquid at rest) the loss has no derivative, and finite differences do not converge to the tape. Refused with a
  ``ValueError`` naming the setting: :data:`UNSUPPORTED` and density summation. The CPU only (where the solver
  keeps its lists).
- Kinks: the artificial viscosity (approaching pairs only) and the walls' pressure clamped at 0 (near the free
  surface) are not differentiable where the run sits on them; the tape is the derivative of the side the run is on.
- Precision: float32, as the solver, or ``precision="float64"``: the same kernels in double precision
  (:mod:`wsph.precision`), the stages, inputs and gradients float64 arrays (the lists and the initial state are the
  solver's). Finite differences resolve a float32 run's derivatives to about 1e-2 to 1e-3 (the pressure is the
  density's small departure from rho0, which float32 keeps to about 4 digits), a float64 run's to about 1e-9:
  float64 is how the tape's adjoints are checked, and what an optimisation that needs more than 3 digits of its
  gradient takes (twice the memory; ``benchmarks/backward.py --precision float64``).
- Memory: every step keeps a state of its own, about 244 bytes per step and particle with the gradients
  (``benchmarks/backward.py``); :func:`checkpointed_backward` keeps only each segment's start and runs each
  segment's forward again on the backward pass (about ``2 sqrt(steps)`` states for twice the forward work).

Sources: the kick-drift-kick leapfrog and the physics are :mod:`wsph.solver`'s; reverse-mode differentiation of a
time-stepping code with its intermediate states kept is the adjoint method of Griewank & Walther (2008), *Evaluating
Derivatives*, 2nd ed., SIAM.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from functools import lru_cache

import numpy as np
import warp as wp

from . import precision as _precision
from ._solver_kernels import LISTED
from ._solver_kernels.bodies import create_body_force
from ._solver_kernels.density import create_equation_of_state
from ._solver_kernels.force import create_force
from ._solver_kernels.integrate import create_kick, create_kick_drift
from ._solver_kernels.key import KernelKey, Spec, SphParams
from ._solver_kernels.walls import create_wall_finish, create_wall_state
from .solver import Solver, SolverConfig
from .state import OPTIONAL, ParticleArrays, ParticleState
from .terms import rigid_point_acceleration, rigid_point_velocity

__all__ = ["TapedRun", "SegmentStart", "checkpointed_backward", "UNSUPPORTED", "taped_kernels", "probe_kernels",
           "gauge_kernels", "gauge_height", "wall_force_kernels", "KinematicBody"]

# the terms a taped run refuses (flags of wsph.terms.OPTIONS), each with why
UNSUPPORTED = {
    "adaptive_h": "adaptive h (its Newton iteration is a loop whose iterates the tape does not keep)",
    "shifting": "particle shifting",
    "switch": "a viscosity switch",
    "balsara": "the Balsara limiter",
    "energy": "an energy equation (use a barotropic EOS)",
    "bodies": "rigid bodies (a wall's prescribed motion is TapedRun(..., wall_motion=True))",
    "open_boundaries": "open boundaries (their slots change as particles enter and leave)",
    "damping": "a settling phase",
    "diffusion_renormalised": "delta-SPH's renormalised gradient (use delta_gradient='hydrostatic')",
    "laminar_normalised": "the moment-normalised laminar term (a division by a neighbour sum inside the force pass)",
    "pressure_normalised": "the moment-corrected pressure gradient (a division by a neighbour sum inside the force "
                           "pass)",
}

# what each stage of a step writes: kick_drift (and the wall state and force pass at its drifted state); the kick
STEP_ARRAYS = ("x", "v", "v_pred", "rho", "rho_pred", "p", "c", "a", "drho", "dt_p", "v_wall")
KICK_ARRAYS = ("v", "rho")
CARRIED = ("x", "v", "rho")  # what a segment hands the next (with the rates of its last force pass)
WALL_SUMS = ("wall_sum_w", "wall_sum_r", "wall_sum_v")  # the wall pass's sums (wsph.state), allocated here


@lru_cache(maxsize=None)
def taped_kernels(key: KernelKey, precision: str = "float32") -> dict:
    """The solver's kernels of ``key`` that a taped step launches, compiled with adjoints (once per key and
    precision, :mod:`wsph.precision`): kick_drift, equation_of_state, the force pass over full lists, wall_state
    over the walls' lists, kick."""
    spec = Spec.of(key, backward=True, precision=precision)
    kernels = {"kick_drift": create_kick_drift(spec), "kick": create_kick(spec),
               "equation_of_state": create_equation_of_state(spec), "force": create_force(spec, LISTED)}
    if key.walls:
        kernels["wall_state"] = create_wall_state(spec, LISTED)
        kernels["wall_finish"] = create_wall_finish(spec)
    return kernels


@lru_cache(maxsize=None)
def probe_kernels(key: KernelKey, precision: str = "float32") -> tuple:
    """A differentiable probe of the pressure: ``(gather, finish)``. ``gather(params, state, point, sums)`` adds each
    fluid particle's ``V_b p_b W(|point - x_b|, h_b)`` and ``V_b W`` (``V_b = m_b / rho_b``, the density the force pass
    sees) to ``sums[0]`` and ``sums[1]``; ``finish(sums, out)`` writes their ratio, the Shepard-normalised SPH
    interpolant of the pressure at the point [Pa] (Monaghan 1992, ARA&A 30, 543; the normalisation Shepard's, 1968,
    Proc. ACM National Conference, 517), to ``out[0]``. Two kernels, so that the sums reach the division as stored
    arrays. In ``precision`` (the state's)."""
    spec = Spec.of(key, backward=True, precision=precision)
    w, sep, continuity = spec.w, spec.sep, key.continuity

    def gather(params: SphParams, state: ParticleArrays, point: wp.vec3, sums: wp.array(dtype=float)):
        b = wp.tid()
        dx = sep(point - state.x[b], params.per)
        r = wp.length(dx)
        h = state.h[b]
        if r < params.support * h:
            rho = state.rho[b]
            if wp.static(continuity):
                rho = state.rho_pred[b]
            weight = state.m[b] / rho * w(r, h)
            wp.atomic_add(sums, 0, weight * state.p[b])
            wp.atomic_add(sums, 1, weight)

    def finish(sums: wp.array(dtype=float), out: wp.array(dtype=float)):
        out[0] = sums[0] / sums[1]

    gather.__name__ = gather.__qualname__ = f"probe_gather_{key.suffix}"
    finish.__name__ = finish.__qualname__ = "probe_finish"
    return _precision.kernel(gather, precision), _precision.kernel(finish, precision)


@lru_cache(maxsize=None)
def gauge_kernels(key: KernelKey, precision: str = "float32") -> tuple:
    """A differentiable wave gauge: ``(colour, gather, finish)``. The colour function of the fluid,
    ``C(s) = sum_b V_b W(|s - x_b|, h_b)`` (``V_b = m_b / rho_b``, the density the force pass sees; 1 in the liquid,
    0 above it, 1/2 at a flat surface), is what :mod:`wsph.probes`' gauge reads along the vertical line through the
    gauge: the surface is the height ``eta*`` where it last falls through 1/2 going up. ``colour(params, state,
    points, n, out)`` (no adjoint) samples it at points for that search; ``gather(params, state, point, sums)`` adds
    each fluid particle's ``V_b W`` and ``V_b dW/dy`` at ``point = (x, eta*)`` to ``sums[0]`` and ``sums[1]``, and
    ``finish(sums, eta, out)`` writes the Newton step ``eta* - (C - 1/2) / (dC/dy)`` [m] to ``out[0]``: ``eta*`` itself
    to the search's interpolation, and on the tape the implicit function's derivative, ``d eta = -dC / (dC/dy)``
    (``eta*``, a constant of the tape, contributes none). Two kernels, so that the sums reach the division as
    stored arrays. In ``precision`` (the state's)."""
    spec = Spec.of(key, backward=True, precision=precision)
    w, dwdr, sep, continuity = spec.w, spec.dwdr, spec.sep, key.continuity

    @wp.func
    def volume(state: ParticleArrays, b: int) -> float:
        rho = state.rho[b]
        if wp.static(continuity):
            rho = state.rho_pred[b]
        return state.m[b] / rho

    def colour(params: SphParams, state: ParticleArrays, points: wp.array(dtype=wp.vec3), n: int,
               out: wp.array(dtype=float)):
        k = wp.tid()
        c = float(0.0)
        for b in range(n):
            r = wp.length(sep(points[k] - state.x[b], params.per))
            if r < params.support * state.h[b]:
                c += volume(state, b) * w(r, state.h[b])
        out[k] = c

    def gather(params: SphParams, state: ParticleArrays, point: wp.vec3, sums: wp.array(dtype=float)):
        b = wp.tid()
        dx = sep(point - state.x[b], params.per)
        r = wp.length(dx)
        h = state.h[b]
        if r < params.support * h:
            v = volume(state, b)
            wp.atomic_add(sums, 0, v * w(r, h))
            if r > 0.0:
                wp.atomic_add(sums, 1, v * dwdr(r, h) * dx[1] / r)

    def finish(sums: wp.array(dtype=float), eta: float, out: wp.array(dtype=float)):
        out[0] = eta - (sums[0] - 0.5) / sums[1]

    colour.__name__ = colour.__qualname__ = f"gauge_colour_{key.suffix}"
    gather.__name__ = gather.__qualname__ = f"gauge_gather_{key.suffix}"
    finish.__name__ = finish.__qualname__ = "gauge_finish"
    return (_precision.kernel(colour, precision, enable_backward=False), _precision.kernel(gather, precision),
            _precision.kernel(finish, precision))


@lru_cache(maxsize=None)
def wall_force_kernels(key: KernelKey, precision: str = "float32") -> tuple:
    """A differentiable force of the fluid on marked walls: ``(per_wall, total)``. ``per_wall(offset, params, state,
    lists)``, a thread per wall particle from ``offset``, is :func:`wsph._solver_kernels.bodies.create_body_force`'s
    pass over the walls' lists (``key`` with the ``bodies`` flag): ``f_w = -sum_a m_a (dv_a/dt)_w``, the force pass's
    pressure and viscous pair terms of each fluid particle with wall particle w, for the walls whose ``state.body``
    is >= 0, into ``state.f_wall`` [N] (2D [N/m]); ``total(state, offset, out)`` adds them into ``out[0]``. In
    ``precision``."""
    spec = Spec.of(key.with_flags(bodies=True), backward=True, precision=precision)

    def total(state: ParticleArrays, offset: int, out: wp.array(dtype=wp.vec3)):
        """``out[0] += f_wall`` [N] of the marked wall particles (``body >= 0``), a thread per wall from ``offset``."""
        i = wp.tid() + offset
        if state.body[i] >= 0:
            wp.atomic_add(out, 0, state.f_wall[i])

    total.__name__ = total.__qualname__ = "wall_force_total"
    return create_body_force(spec, LISTED), _precision.kernel(total, precision)


def _add_field(a: wp.array(dtype=wp.vec3), field: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    """``out = a + field`` per particle: the accelerations [m/s^2] with a body force field's."""
    i = wp.tid()
    out[i] = a[i] + field[i]


def _move_walls(n_active: int, k: int, wall_x: wp.array2d(dtype=wp.vec3), wall_v: wp.array2d(dtype=wp.vec3),
                wall_a: wp.array2d(dtype=wp.vec3), out: ParticleArrays):
    """The fixed particles' positions [m], velocities [m/s] (``v`` and ``v_pred``) and accelerations [m/s^2] from
    row ``k`` of a prescribed motion."""
    j = wp.tid()
    i = n_active + j
    out.x[i] = wall_x[k, j]
    out.v[i] = wall_v[k, j]
    out.v_pred[i] = wall_v[k, j]
    out.a[i] = wall_a[k, j]


@lru_cache(maxsize=None)
def _motion_kernels(precision: str) -> tuple:
    """``_add_field`` and ``_move_walls`` as kernels in ``precision``, compiled once."""
    return tuple(_precision.kernel(fn, precision) for fn in (_add_field, _move_walls))


def gauge_height(key: KernelKey, params: SphParams, state: ParticleArrays, n_active: int, position,
                 device=None) -> wp.array:
    """A wave gauge's reading [m] at the horizontal ``position`` [m] (x in 2D, ``(x, z)`` in 3D) of the fluid (the
    first ``n_active`` particles of ``state``, the solver's arrays of ``key`` and ``params``): where the colour
    function last falls through 1/2 going up the vertical line through it (sampled every quarter spacing, linear
    between samples, as :mod:`wsph.probes`' gauge; the walls' share left out, so a gauge within a support radius of
    a side wall reads low), as a 1-element array whose derivative on a tape is the implicit function's
    (:func:`gauge_kernels`). ``ValueError`` where no liquid is under it."""
    position = tuple(float(c) for c in np.atleast_1d(position))
    dim = key.dim
    if dim < 2 or len(position) != dim - 1:
        raise ValueError(f"position must have {dim - 1} horizontal coordinates (2D or 3D), got {len(position)}")
    precision = _precision.precision_of(state.x)
    colour, gather, finish = gauge_kernels(key, precision)
    vec3, scalar = _precision.typed(wp.vec3, precision), _precision.scalar(precision)
    n = n_active
    y = state.x.numpy()[:n, 1]
    reach = float(params.support) * float(state.h.numpy()[:n].max())
    volume = state.m.numpy()[:n] / (state.rho_pred if key.continuity else state.rho).numpy()[:n]
    step = 0.25 * float(np.median(volume)) ** (1.0 / dim)
    heights = np.arange(y.min() - reach, y.max() + reach + step, step)
    points = np.zeros((len(heights), 3), dtype=np.float32)
    points[:, 0], points[:, 1] = position[0], heights
    if dim == 3:
        points[:, 2] = position[1]
    c = wp.zeros(len(heights), dtype=scalar, device=device)
    wp.launch(colour, len(heights), inputs=[params, state, wp.array(points, dtype=vec3, device=device), n, c],
              device=device)
    c = c.numpy()
    falls = np.nonzero((c[:-1] >= 0.5) & (c[1:] < 0.5))[0]
    if len(falls) == 0:
        raise ValueError(f"gauge_height: no liquid under the position {position}")
    k = falls[-1]
    eta = float(heights[k] + step * (c[k] - 0.5) / (c[k] - c[k + 1]))
    point = vec3(position[0], eta, position[1] if dim == 3 else 0.0)
    sums = wp.zeros(2, dtype=scalar, device=device, requires_grad=True)
    out = wp.zeros(1, dtype=scalar, device=device, requires_grad=True)
    wp.launch(gather, n, inputs=[params, state, point, sums], device=device)
    wp.launch(finish, 1, inputs=[sums, eta, out], device=device)
    return out


class SegmentStart:
    """Where a segment starts: copies of a run's last positions, velocities, densities and rates (``x``, ``v``,
    ``rho``, ``a``, ``drho``), all a later segment reads of it (:func:`checkpointed_backward` keeps these only)."""

    def __init__(self, run: TapedRun):
        last = run.stages[-1]
        for name in CARRIED + ("a", "drho"):
            setattr(self, name, wp.clone(getattr(last, name)))


class TapedRun:
    """``steps`` fixed time steps of ``dt`` [s] of the liquid solver, recorded on a ``wp.Tape``.

    Args:
        config: the physics (:class:`~wsph.solver.SolverConfig`); the run takes it with ``half_list=False`` and
            ``sort_every=0`` (full lists, no re-sort). Fixed h, the continuity equation and a barotropic EOS
            (:data:`UNSUPPORTED` lists what is refused); ``neighbour_skin`` sets how far the particles may move
            over the run (half the skin times the support radius H).
        state: the initial particles (fixed ones, walls or periodic ghosts, at the end), on the CPU.
        dt: the fixed time step [s], > 0 (the caller keeps it below :meth:`Solver.stable_dt`).
        steps: the number of steps, >= 1.
        device: Warp device (the state's by default); the neighbour lists are kept on the CPU only.
        previous: None, or the segment this one continues (built over the same ``state`` after its
            :meth:`forward`; or its :class:`SegmentStart`): the state is set to where it ended, the lists are
            recorded there, and the first step takes its last rates, so the segments step as one uninterrupted run
            does (to round-off: the lists' order changes the sums'). Its :meth:`backward_from` carries this
            segment's start gradients back. Segments are how a run goes further than half the lists' skin
            (:func:`checkpointed_backward` keeps only their starts).
        body_force: give the fluid a body force field, :attr:`body_force`, added to every force pass's
            accelerations (the walls' pressure takes ``config.gravity`` only).
        wall_motion: prescribe the fixed particles' motion step by step, :attr:`wall_x`, :attr:`wall_v` and
            :attr:`wall_a`, inputs of the tape (a kinematic wall's: a piston's stroke and phase reach the loss
            through a pipeline kernel that writes them, on the pipeline's tape, before :meth:`forward`).
        precision: ``"float32"`` (the solver's) or ``"float64"`` (the kernels in double precision,
            :mod:`wsph.precision`): the dtype of the stages, :attr:`x0`, :attr:`v0`, :attr:`rho0`,
            :attr:`body_force`, the wall rows and their gradients (``wp.vec3d`` and ``wp.float64`` in float64; a loss
            kernel takes them as they are: ``wsph.precision.kernel(fn, "float64")`` makes one from float32
            source).

    Attributes:
        solver: the :class:`~wsph.solver.Solver` whose lists, parameters and particle constants the run uses.
        x0, v0: the initial positions [m] and velocities [m/s], ``wp.vec3`` arrays of n with ``requires_grad``:
            assign new values before :meth:`forward` to run from another start; their ``grad`` after backward.
        rho0: the initial densities [kg/m^d], likewise.
        stages: ``stages[k]`` the :class:`~wsph.state.ParticleArrays` after step k (``stages[0]`` the start,
            its rates evaluated, or those taken over from ``previous``): ``x``, ``v``, ``rho``, and ``p``, ``c``,
            ``a`` and ``drho`` at the step's drifted state (the pressure at the predicted density, as the force pass
            sees it).
        body_force: with ``body_force=True``, the field [m/s^2], a ``wp.vec3`` per particle (n; the fluid's are
            used), 0 to start (assign it before :meth:`forward`), constant over the run, with ``requires_grad``;
            else None.
        wall_x, wall_v, wall_a: with ``wall_motion=True``, ``wp.vec3`` arrays of shape ``(steps, n_fixed)`` with
            ``requires_grad``: row k the fixed particles' positions [m], velocities [m/s] and accelerations
            [m/s^2] at the end of step k (the start is ``x0``'s and ``v0``'s and the state's ``a``), the state's
            to start; what the drifted state of step k takes for them (the wall pass's pressure takes
            ``g - a``, Adami et al. 2012, eq. 27; the continuity equation and a no-slip wall take ``v``); else None.
        tape: the ``wp.Tape`` of the last :meth:`forward` (None before, or where it ran without recording).
        precision: ``"float32"`` or ``"float64"``.
        params: the run-time parameters the kernels read (the solver's ``params``; in float64 a copy of them).
    """

    def __init__(self, config: SolverConfig, state: ParticleState, dt: float, steps: int, device=None,
                 previous: TapedRun | SegmentStart | None = None, body_force: bool = False, wall_motion: bool = False,
                 precision: str = "float32"):
        if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive, finite time step [s], got {dt!r}")
        if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        _precision.check_precision(precision)
        config = dataclasses.replace(config, half_list=False, sort_every=0)
        key = config.kernel_key()
        refused = [why for flag, why in UNSUPPORTED.items() if getattr(key, flag)]
        if config.density != "continuity":
            refused.append("density summation (use density='continuity')")
        if refused:
            raise ValueError(f"a taped run does not differentiate {refused[0]}")
        self.dt, self.steps = float(dt), int(steps)
        self.previous = previous
        last = previous.stages[-1] if isinstance(previous, TapedRun) else previous
        if previous is not None:  # the lists recorded where the previous segment ended
            if isinstance(previous, TapedRun) and previous.state is not state:
                raise ValueError("previous: a segment continues the run of the same state")
            if _precision.precision_of(last.x) != precision:
                raise ValueError(f"previous: a {_precision.precision_of(last.x)} segment continued in {precision}")
            for name in CARRIED:  # (rounded to the state's float32: the lists only see them)
                getattr(state, name).assign(getattr(last, name).numpy().astype(np.float32))
        self.solver = Solver(config, state, device=device)
        key = self.solver.key
        if not key.neighbour_list:
            raise ValueError("a taped run needs the solver's neighbour lists: fixed h, neighbour_skin > 0, the CPU, "
                             "and a recording reach (1 + neighbour_skin) H within half the periodic box")
        self.key, self.state, self.device = key, state, self.solver.device
        self.precision = precision
        self._vec3 = _precision.typed(wp.vec3, precision)
        self.kernels = taped_kernels(key, precision)
        self._motion = _motion_kernels(precision)
        double = precision == "float64"
        self.params = _precision.to_double(self.solver.params) if double else self.solver.params
        self._initial = _precision.to_double(state.arrays) if double else state.arrays
        self._x_ref = state.x.numpy()[: state.n_active].copy()
        self._x_walls = state.x.numpy()[state.n_active:].copy()
        start = self._initial if previous is None else last  # a continued segment: where the last one ended
        self.x0 = wp.clone(start.x, requires_grad=True)
        self.v0 = wp.clone(start.v, requires_grad=True)
        self.rho0 = wp.clone(start.rho, requires_grad=True)
        self.stages = [self._stage(self._initial, ("p", "c", "a", "drho", "dt_p", "rho_pred", "v_wall") + WALL_SUMS)]
        first = self.stages[0]
        # the force passes' laminar accelerations, one array for all (the stages share it): each pass's copied to
        # the host for d/d nu as it is written (the adjoint's replay, without the neighbour sums, writes 0 over it)
        first.a_laminar = wp.zeros(state.n if key.laminar else 0, dtype=self._vec3, device=self.device)
        first.x, first.v, first.v_pred, first.rho = self.x0, self.v0, self.v0, self.rho0
        if previous is not None:  # the rates the previous segment's last force pass gave, as inputs
            first.a = wp.clone(last.a, requires_grad=True)
            first.drho = wp.clone(last.drho, requires_grad=True)
        self._mid = []
        for _ in range(self.steps):
            mid = self._stage(self.stages[-1], STEP_ARRAYS + WALL_SUMS)
            self._mid.append(mid)
            self.stages.append(self._stage(mid, KICK_ARRAYS))
        self.body_force = None
        self._pair_views = {}  # with a body force: each stage as its force pass sees it, the pair sums apart
        if body_force:
            self.body_force = wp.zeros(state.n, dtype=self._vec3, device=self.device, requires_grad=True)
            for stage in ([] if previous is not None else self.stages[:1]) + self._mid:
                view = self._stage(stage, ("a",))
                self._pair_views[id(stage)] = view
        self.wall_x = self.wall_v = self.wall_a = None
        if wall_motion:
            n_fixed = state.n - state.n_active
            if n_fixed == 0:
                raise ValueError("wall_motion: the state has no fixed particles to move")
            for name in ("x", "v", "a"):
                rows = np.tile(getattr(self._initial, name).numpy()[state.n_active:], (self.steps, 1, 1))
                setattr(self, f"wall_{name}", wp.array(rows, dtype=self._vec3, device=self.device,
                                                       requires_grad=True))
        self.tape = None
        self._own_tape = False
        self._gravity_adjoint = np.zeros(3)
        self._nu_adjoint, self._nu_taped = 0.0, float(self.params.nu)

    def _stage(self, base: ParticleArrays, fresh: tuple) -> ParticleArrays:
        """A state that shares ``base``'s arrays but for ``fresh``, new ones (the initial state's values, which
        hold where a stage writes the active particles only) that carry gradients."""
        s = _precision.typed(ParticleArrays, self.precision)()
        for name in ParticleArrays.vars:
            setattr(s, name, getattr(base, name))
        for name in fresh:
            if name in WALL_SUMS:
                size = self.state.n if self.key.walls else 0
                setattr(s, name, wp.zeros(size, dtype=_precision.typed(OPTIONAL[name], self.precision),
                                          device=self.device, requires_grad=True))
            else:
                setattr(s, name, wp.clone(getattr(self._initial, name), requires_grad=True))
        return s

    def forward(self, record: bool = True, tape: wp.Tape | None = None) -> None:
        """Run the steps from ``x0``, ``v0``, ``rho0``, on a new :attr:`tape` (``record=False``: none, for a finite
        difference), or on ``tape``, a pipeline's own (its kernels before this wrote ``x0`` or ``v0``, those after
        read the stages; ``tape.backward`` then reaches the pipeline's own inputs, and zeroing it is the
        pipeline's). The gradients of a tape this run made are zeroed first (``x0.grad`` and ``v0.grad`` among them).
        ``RuntimeError`` where a particle moved more than half the lists' skin (the fixed lists no longer hold its
        neighbours: run shorter segments, or take a larger ``neighbour_skin``)."""
        if self.tape is not None and self._own_tape:
            self.tape.zero()
        self._own_tape = record and tape is None
        self.tape = tape if tape is not None else (wp.Tape() if record else None)
        if self.tape is not None:
            with self.tape:
                self._launch()
        else:
            self._launch()
        n = self.state.n_active  # the farthest any particle got at any step (one may go out and come back)
        moved = max(float(np.linalg.norm(self._displacement(stage.x.numpy()[:n]), axis=1).max())
                    for stage in self.stages[1:])
        if self.wall_x is not None:  # the walls' rows against where the lists found them
            rows = self.wall_x.numpy() - self._x_walls
            moved = max(moved, float(np.linalg.norm(rows, axis=2).max()))
        if moved > self.solver._list_slack:
            raise RuntimeError(f"a particle moved {moved:.4g} m over the taped run, more than half the neighbour "
                               f"lists' skin ({self.solver._list_slack:.4g} m): run shorter segments or take a larger "
                               "neighbour_skin")

    def _displacement(self, x: np.ndarray) -> np.ndarray:
        d = x - self._x_ref
        c = self.solver.config
        if c.is_periodic:  # the minimum image
            for a in range(c.dim):
                if c.periodic[a]:
                    length = c.box_hi[a] - c.box_lo[a]
                    d[:, a] -= length * np.round(d[:, a] / length)
        return d

    def _launch(self) -> None:
        k, p, dt, dev, s = self.kernels, self.params, self.dt, self.device, self.state
        self._gravity_adjoint = np.zeros(3)
        self._nu_adjoint, self._nu_taped = 0.0, float(p.nu)
        first = self.stages[0]
        if self.previous is None:  # the rates at the start (a continued segment takes the previous one's)
            wp.copy(first.rho_pred, self.rho0)
            wp.launch(k["equation_of_state"], s.n_active, inputs=[0, p, first], device=dev)
            self._rates(first)
        moving = self.wall_x is not None  # the walls drift by the motion's rows, not kick-drift
        for step in range(self.steps):
            before, mid, after = self.stages[step], self._mid[step], self.stages[step + 1]
            wp.launch(k["kick_drift"], s.n_active if moving else s.n, inputs=[0, p, dt, before, mid], device=dev)
            if moving:
                wp.launch(self._motion[1], s.n - s.n_active, inputs=[s.n_active, step, self.wall_x, self.wall_v,
                                                                 self.wall_a, self._pair_views.get(id(mid), mid)],
                          device=dev)
            self._rates(mid)
            wp.launch(k["kick"], s.n_active, inputs=[0, p, dt, mid, after], device=dev)

    def _rates(self, s: ParticleArrays) -> None:
        """The wall state and the force pass at stage ``s`` (its pressures set), and with a body force its
        accelerations the pair sums' plus the field; on a tape, a hook that adds the accelerations' adjoints to the
        uniform body force's (and their products with the laminar accelerations to the viscosity's) before the force
        pass's adjoint takes them."""
        n, n_all, p, lists, dev = self.state.n_active, self.state.n, self.params, self.solver.lists, self.device
        pairs = self._pair_views.get(id(s), s)
        if self.key.walls:
            wp.launch(self.kernels["wall_state"], n_all - n, inputs=[n, p, pairs, lists], device=dev)
            wp.launch(self.kernels["wall_finish"], n_all - n, inputs=[n, p, pairs], device=dev)
        wp.launch(self.kernels["force"], n, inputs=[0, p, pairs, lists], device=dev)
        if self.tape is not None:
            last = s is self._mid[-1]  # the backward pass reaches it first: the sums start there
            laminar = pairs.a_laminar.numpy()[:n].copy() if self.key.laminar else None
            self.tape.record_func(backward=lambda: self._add_uniform_adjoints(pairs, last, laminar), arrays=[pairs.a])
        if pairs is not s:
            wp.launch(self._motion[0], n, inputs=[pairs.a, self.body_force, s.a], device=dev)

    def _add_uniform_adjoints(self, s: ParticleArrays, start: bool, laminar: np.ndarray | None) -> None:
        if start:
            self._gravity_adjoint, self._nu_adjoint = np.zeros(3), 0.0
        grad = s.a.grad.numpy()[: self.state.n_active].astype(np.float64)
        self._gravity_adjoint += grad.sum(axis=0)
        if laminar is not None:
            self._nu_adjoint += float(np.sum(grad * laminar))

    def probe_pressure(self, point, stage: int = -1) -> wp.array:
        """The pressure [Pa] at ``point`` [m] (``dim`` coordinates) at ``stages[stage]``, the Shepard-normalised SPH
        interpolant of the fluid's (:func:`probe_kernels`), as a 1-element array on the tape: launch inside
        ``with run.tape:`` (after :meth:`forward`), a loss of it after, then ``run.tape.backward(loss)``."""
        point = tuple(float(c) for c in point)
        if len(point) != self.solver.config.dim:
            raise ValueError(f"point must have {self.solver.config.dim} coordinates, got {len(point)}")
        gather, finish = probe_kernels(self.key, self.precision)
        scalar = _precision.scalar(self.precision)
        sums = wp.zeros(2, dtype=scalar, device=self.device, requires_grad=True)
        out = wp.zeros(1, dtype=scalar, device=self.device, requires_grad=True)
        point3 = self._vec3(*(point + (0.0,) * (3 - len(point))))
        wp.launch(gather, self.state.n_active, inputs=[self.params, self.stages[stage], point3, sums],
                  device=self.device)
        wp.launch(finish, 1, inputs=[sums, out], device=self.device)
        return out

    def wall_force(self, walls, step: int = -1) -> wp.array:
        """The force [N] (2D: per unit depth, [N/m]) the fluid exerts on the fixed particles marked by ``walls``
        (a boolean per fixed particle, ``n - n_active``; a piston, a gate, a kinematic body's particles) at the
        drifted state of step ``step`` (``-1``: the last), where that step's force pass ran: the sum over them of
        ``-sum_a m_a (dv_a/dt)_w``, the fluid particles' pressure and viscous pair accelerations due to each
        (:func:`wall_force_kernels`, the body force of :mod:`wsph.bodies` with the pressure taken as it stands), as a
        1-element ``wp.vec3`` array (``wp.vec3d`` in float64) on the tape; used as :meth:`probe_pressure`'s."""
        n, n_all = self.state.n_active, self.state.n
        mask = _wall_mask(self, walls)
        per_wall, total = wall_force_kernels(self.key, self.precision)
        base = self._mid[step]
        view = self._stage(base, ())
        body = np.full(n_all, -1, dtype=np.int32)
        body[n:][mask] = 0
        view.body = wp.array(body, dtype=wp.int32, device=self.device)
        scale = _precision.typed(wp.vec2, self.precision)
        view.force_scale = wp.array(np.ones((n_all, 2)), dtype=scale, device=self.device)
        vec3 = self._vec3
        view.f_wall = wp.zeros(n_all, dtype=vec3, device=self.device, requires_grad=True)
        view.f_shear = wp.zeros(n_all, dtype=vec3, device=self.device, requires_grad=True)
        out = wp.zeros(1, dtype=vec3, device=self.device, requires_grad=True)
        wp.launch(per_wall, n_all - n, inputs=[n, self.params, view, self.solver.lists], device=self.device)
        wp.launch(total, n_all - n, inputs=[view, n, out], device=self.device)
        return out

    def gauge_height(self, position, stage: int = -1) -> wp.array:
        """The free surface's height [m] at the horizontal ``position`` [m] at ``stages[stage]``
        (:func:`gauge_height`), as a 1-element array on the tape; used as :meth:`probe_pressure`'s."""
        return gauge_height(self.key, self.params, self.stages[stage], self.state.n_active, position,
                            self.device)

    def backward_from(self, later: TapedRun) -> None:
        """The backward pass of this segment from the gradients that ``later`` (built with ``previous=self``, its
        ``tape.backward`` run) left on its start: ``x0``, ``v0``, ``rho0`` and the rates it took over."""
        if later.previous is not self:
            raise ValueError("backward_from: later must be the segment built with previous=this one")
        self._backward_from_start(later)

    def _backward_from_start(self, later: TapedRun) -> None:
        last, first = self.stages[-1], later.stages[0]
        grads = {getattr(last, name): getattr(first, name).grad for name in CARRIED + ("a", "drho")}
        self.tape.backward(grads={a: g for a, g in grads.items() if g is not None})

    @property
    def allocated_bytes(self) -> int:
        """The bytes the run's stages hold beyond the initial state: their own arrays and the gradient arrays (as
        large) of every array that carries one."""
        own = {id(a): a for s in self.stages + self._mid for a in (getattr(s, f) for f in ParticleArrays.vars)
               if a.requires_grad}
        return 2 * sum(a.capacity for a in own.values())

    def gravity_gradient(self) -> np.ndarray:
        """After ``tape.backward``: ``d loss / d g`` [loss units per m/s^2], the derivative by the uniform body force
        ``config.gravity`` (its ``dim`` components): every stage's accelerations are the pair sums plus g, so it is
        the sum of their adjoints (gathered as the backward pass reaches each force pass). ``ValueError`` with walls
        or delta-SPH (whose terms take g as well)."""
        if self.key.walls or self.key.density_diffusion:
            raise ValueError("gravity_gradient: the walls' pressure and delta-SPH's hydrostatic part depend on "
                             "gravity too; not differentiated (a run without walls and delta = 0 only)")
        return self._gravity_adjoint[: self.solver.config.dim].copy()

    @property
    def nu(self) -> float:
        """The laminar kinematic viscosity [m^2/s] the run's kernels read (``config.nu`` to start). Assign a new
        value, > 0, before :meth:`forward` (not between it and ``backward``: the adjoints read it as it stands);
        ``ValueError`` for a run without laminar viscosity (``config.nu = 0``), whose kernels have no such term."""
        return float(self.params.nu)

    @nu.setter
    def nu(self, value: float) -> None:
        if not self.key.laminar:
            raise ValueError("nu: the run has no laminar viscosity (build it with config.nu > 0)")
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"nu must be a positive, finite kinematic viscosity [m^2/s], got {value!r}")
        self.params.nu = float(value)

    def viscosity_gradient(self) -> float:
        """After ``tape.backward``: ``d loss / d nu`` [loss units per m^2/s], the derivative by the laminar kinematic
        viscosity (Morris, Fox & Zhu 1997, J. Comput. Phys. 136, 214). Every force pass's laminar acceleration is
        ``nu`` times a sum of the pass's state, and ``nu`` enters nowhere else at a fixed step, so the derivative is
        the sum over the passes of their acceleration adjoints dotted with ``a_laminar / nu`` (gathered as the
        backward pass reaches each). This segment's part: over segments (``previous=``), add each one's
        (:func:`checkpointed_backward` adds them). Each force pass's laminar acceleration is kept on the host for it,
        12 bytes per particle and step. ``ValueError`` without laminar viscosity."""
        if not self.key.laminar:
            raise ValueError("viscosity_gradient: the run has no laminar viscosity (build it with config.nu > 0)")
        return self._nu_adjoint / self._nu_taped



def _body_rows(offsets: wp.array(dtype=wp.vec3), marked: wp.array(dtype=int),
               position: wp.array(dtype=wp.vec3), rotation: wp.array(dtype=wp.quat),
               velocity: wp.array(dtype=wp.vec3), angular_velocity: wp.array(dtype=wp.vec3),
               acceleration: wp.array(dtype=wp.vec3), angular_acceleration: wp.array(dtype=wp.vec3),
               wall_x: wp.array2d(dtype=wp.vec3), wall_v: wp.array2d(dtype=wp.vec3),
               wall_a: wp.array2d(dtype=wp.vec3)):
    """Row k of the marked fixed particles (``marked[m]``, their body-frame offsets ``offsets[m]`` [m] from the
    reference point) from a rigid motion: positions [m] ``X_k + R_k r``, velocities [m/s] and accelerations [m/s^2]
    of the rigid point (:func:`wsph.terms.rigid_point_velocity`, :func:`wsph.terms.rigid_point_acceleration`)."""
    k, m = wp.tid()
    j = marked[m]
    r = wp.quat_rotate(rotation[k], offsets[m])
    wall_x[k, j] = position[k] + r
    wall_v[k, j] = rigid_point_velocity(velocity[k], angular_velocity[k], r)
    wall_a[k, j] = rigid_point_acceleration(acceleration[k], angular_acceleration[k], angular_velocity[k], r)


@lru_cache(maxsize=None)
def _body_rows_kernel(precision: str):
    """``_body_rows`` as a kernel in ``precision``, compiled once."""
    return _precision.kernel(_body_rows, precision)


def _wall_mask(run: TapedRun, walls) -> np.ndarray:
    """``walls`` as a boolean per fixed particle of ``run``; ``ValueError`` for another shape or none set."""
    n_fixed = run.state.n - run.state.n_active
    mask = np.asarray(walls, dtype=bool).reshape(-1)
    if mask.shape != (n_fixed,) or not mask.any():
        raise ValueError(f"walls must be a boolean per fixed particle ({n_fixed}) with at least one set, got "
                         f"shape {np.shape(walls)} and {int(mask.sum())} set")
    return mask


class KinematicBody:
    """A rigid motion of some of a taped run's fixed particles (a flap, a paddle, an obstacle moved by the
    pipeline) whose pose and velocities step by step are inputs of the tape.

    The run's fixed particles marked by ``walls`` move as one rigid body about the reference point ``origin``: row
    k (the end of step k, ``t = (k + 1) dt``) of :attr:`TapedRun.wall_x`, ``wall_v`` and ``wall_a`` is written from
    the pose ``position[k]`` (where the reference point is [m]) and ``rotation[k]`` (a quaternion from the start's
    orientation), the reference point's ``velocity[k]`` [m/s] and ``acceleration[k]`` [m/s^2], and the
    ``angular_velocity[k]`` [rad/s] and ``angular_acceleration[k]`` [rad/s^2] (vectors; about z in 2D), by
    :meth:`write`. The arrays are the pipeline's to fill (its kernels on its tape, from its own parameters) and the
    velocities and accelerations must be the pose's derivatives (nothing checks it: the walls' pressure takes
    ``a``, the continuity equation ``v``). A pose and its motion as inputs is what a ``wsph.bodies`` kinematic body
    is on the plain solver; its particles here are the run's own fixed particles.

    Args:
        run: a :class:`TapedRun` built with ``wall_motion=True``.
        walls: a boolean per fixed particle (``n - n_active``), the body's.
        origin: the reference point at the start [m] (``dim`` coordinates; a hinge, a centre), the marked particles'
            centroid by default.

    Attributes:
        position, velocity, acceleration, angular_velocity, angular_acceleration: ``(steps,)`` vector arrays of the
            run's precision with ``requires_grad``; at rest to start (``position`` the origin, the rest 0).
        rotation: ``(steps,)`` quaternions (``wp.quat`` or ``wp.quatd``), the identity to start.
    """

    def __init__(self, run: TapedRun, walls, origin=None):
        if run.wall_x is None:
            raise ValueError("KinematicBody: the run must be built with wall_motion=True")
        n, dim = run.state.n_active, run.solver.config.dim
        mask = _wall_mask(run, walls)
        x = run._initial.x.numpy()[n:].astype(np.float64)
        if origin is None:
            point = x[mask].mean(axis=0)
        else:
            point = np.zeros(3)
            given = np.asarray(origin, dtype=np.float64).reshape(-1)
            if given.shape != (dim,) or not np.all(np.isfinite(given)):
                raise ValueError(f"origin must be {dim} finite coordinates [m], got {origin!r}")
            point[:dim] = given
        self.run, self.steps = run, run.steps
        vec3, dev = run._vec3, run.device
        self._marked = wp.array(np.nonzero(mask)[0].astype(np.int32), dtype=int, device=dev)
        self._offsets = wp.array(x[mask] - point, dtype=vec3, device=dev)

        def rows(values):
            return wp.array(np.tile(values, (self.steps, 1)), dtype=vec3, device=dev, requires_grad=True)

        self.position = rows(point)
        self.velocity, self.acceleration = rows(np.zeros(3)), rows(np.zeros(3))
        self.angular_velocity, self.angular_acceleration = rows(np.zeros(3)), rows(np.zeros(3))
        self.rotation = wp.array(np.tile([0.0, 0.0, 0.0, 1.0], (self.steps, 1)),
                                 dtype=_precision.typed(wp.quat, run.precision), device=dev, requires_grad=True)

    def write(self) -> None:
        """Write the marked particles' rows of the run's ``wall_x``, ``wall_v`` and ``wall_a`` from the pose arrays
        (launch it on the pipeline's tape, after its kernels that fill them and before ``run.forward(tape=...)``)."""
        run = self.run
        wp.launch(_body_rows_kernel(run.precision), (self.steps, self._marked.shape[0]),
                  inputs=[self._offsets, self._marked, self.position, self.rotation, self.velocity,
                          self.angular_velocity, self.acceleration, self.angular_acceleration, run.wall_x,
                          run.wall_v, run.wall_a], device=run.device)


def checkpointed_backward(config: SolverConfig, state: ParticleState, dt: float, steps: int, loss,
                          segment_steps: int | None = None, precision: str = "float32") -> tuple[TapedRun, float]:
    """``steps`` fixed steps of ``dt`` [s] in segments of ``segment_steps`` (default ``round(sqrt(steps))``), of which
    only each segment's start is kept: the backward pass runs each segment's forward again, on a tape, from the
    last segment to the first (checkpointing, Griewank & Walther 2008, ch. 12; Warp's ``example_fluid_checkpoint``
    does the same), so the memory is one segment's stages and a start per segment, about ``2 sqrt(steps)``
    states, for twice the forward work. ``loss(run) -> wp.array`` (one element) records the scalar on the last
    segment's tape, from its :attr:`TapedRun.stages`. Returns the first segment, whose ``x0.grad``, ``v0.grad`` and
    ``rho0.grad`` hold the loss's gradients (its :meth:`~TapedRun.gravity_gradient` and
    :meth:`~TapedRun.viscosity_gradient` the whole run's, every segment's part added), and the loss's value.
    ``state`` ends at the run's start. ``precision``: every segment's (:class:`TapedRun`'s ``precision``; the loss
    kernel takes its arrays)."""
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    k = max(1, round(math.sqrt(steps))) if segment_steps is None else segment_steps
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 1 <= k <= steps:
        raise ValueError(f"segment_steps must be an integer in [1, {steps}], got {segment_steps!r}")
    lengths = [k] * (steps // k) + ([steps % k] if steps % k else [])
    initial = {name: wp.clone(getattr(state, name)) for name in CARRIED}
    starts = [None]
    run = TapedRun(config, state, dt, lengths[0], precision=precision)
    run.forward(record=False)
    for length in lengths[1:]:
        starts.append(SegmentStart(run))
        run = TapedRun(config, state, dt, length, previous=starts[-1], precision=precision)
        run.forward(record=False)
    later, value = None, math.nan
    gravity, nu = np.zeros(3), 0.0  # the segments' parts of the uniform inputs' derivatives
    for j in reversed(range(len(lengths))):
        if j == 0:
            for name, values in initial.items():
                wp.copy(getattr(state, name), values)
        run = TapedRun(config, state, dt, lengths[j], previous=starts[j], precision=precision)
        run.forward()
        if later is None:
            with run.tape:
                out = loss(run)
            run.tape.backward(out)
            value = float(out.numpy()[0])
        else:
            run._backward_from_start(later)
        gravity, nu = gravity + run._gravity_adjoint, nu + run._nu_adjoint
        later = run
    later._gravity_adjoint, later._nu_adjoint = gravity, nu
    return later, value
