"""Open boundaries: fluid that flows in at one end of the domain and out at the other (along x).

The active particles of a state with open boundaries carry a ``kind`` (``state.kind``):

* ``FLUID``: evolves under the fluid's equations;
* ``INLET``: a buffer particle upstream of the inlet plane ``x = inlet_x``, in ``[inlet_x - L, inlet_x)``
  (``L = buffer_length``, at least a kernel support): it moves at the inflow velocity ``u(x, t)`` (a Warp
  function of the configuration, e.g. :func:`parabolic`) and takes the pressure extrapolated from the fluid at
  its mirror image across the plane (zeroth-order Shepard interpolation; Tafuni, Domínguez, Vacondio &
  Crespo 2018, CMAME 342, 604). When it crosses the plane it becomes fluid, and a new buffer particle, a copy
  of it, starts ``L`` behind it with a new id;
* ``OUTLET``: a particle past the outlet plane ``x = outlet_x``, in ``[outlet_x, outlet_x + L)``: it drifts along
  the channel at the x-velocity it crossed with (each particle its own, so a steady profile leaves as it came)
  plus the change since of the fluid's x-velocity there (the inflow's plus the fluid's departure from it,
  Shepard-interpolated around its mirror point across the plane; the change only: the interpolation's bias by a
  wall cancels; a profile still developing along the channel drifts off by a few % of its speed, its mirror point
  moving upstream), each step, so the buffer follows the flow as it changes (a channel started from rest fills;
  with each particle's velocity frozen as it crossed, those that crossed at rest never left and the fluid piled
  up behind them); with the characteristic outlet less the sound wave's velocity; at least half its crossing
  velocity, so the buffer drains where the flow turns back; its other
  components dropped, since the buffer's walls do not act on it; past
  ``outlet_x + L`` it leaves the state: its slot is freed (``DEAD``). With the default characteristic outlet
  (``SolverConfig.outlet``) its pressure and velocity perturbation are the outgoing characteristic's alone
  (Lastiwka, Basa & Quinlan 2009; Negi, Ramachandran & Haftu 2020; :mod:`wsph._solver_kernels.open`): sound
  waves leave (about 9% of a pressure pulse comes back) and the steady pressure relaxes to ``outlet_pressure``.
  A pressure outlet (``outlet="pressure"``) holds ``outlet_pressure``, and reflects sound waves, inverted;
* ``DEAD``: a free slot, parked far outside the domain, isolated (no neighbours), frozen, skipped by the time
  step and health checks and by the outputs; a new inflow particle takes it.

The state is allocated with its capacity up front: the live particles plus free slots (:class:`OpenFlow`
reports them; an inflow that finds no free slot stops the run with an error that says so). Ids are never
reused: a new particle takes the next id after the largest given. The slots are assigned in one thread, in
index order, so a run is bit-identical for any thread count.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import warp as wp

__all__ = ["FLUID", "INLET", "OUTLET", "DEAD", "KINDS", "uniform", "parabolic", "inflow_velocity", "OpenFlow",
           "CapacityExhausted"]

FLUID, INLET, OUTLET, DEAD = 0, 1, 2, 3
KINDS = {"fluid": FLUID, "inlet": INLET, "outlet": OUTLET, "dead": DEAD}


class CapacityExhausted(RuntimeError):
    """An inflow particle found no free slot: the state's capacity is too small for the run."""


def uniform(u: float):
    """The inflow velocity ``(u, 0, 0)`` [m/s] everywhere, as a Warp function ``(x, t) -> v``."""
    u = float(u)

    @wp.func
    def inflow_uniform(x: wp.vec3, t: float) -> wp.vec3:
        return wp.vec3(u, 0.0, 0.0)

    return inflow_uniform


def parabolic(u_max: float, y_lo: float, y_hi: float):
    """The plane Poiseuille profile ``u = 4 u_max (y - y_lo)(y_hi - y) / (y_hi - y_lo)^2`` [m/s] along x, as a
    Warp function ``(x, t) -> v`` (mean speed ``2 u_max / 3``; 0 outside the walls)."""
    u_max, y_lo, y_hi = float(u_max), float(y_lo), float(y_hi)
    if not y_hi > y_lo:
        raise ValueError(f"parabolic: y_hi must exceed y_lo, got {y_lo}, {y_hi}")
    scale = 4.0 * u_max / (y_hi - y_lo) ** 2

    @wp.func
    def inflow_parabolic(x: wp.vec3, t: float) -> wp.vec3:
        s = wp.max((x[1] - y_lo) * (y_hi - x[1]), 0.0)
        return wp.vec3(scale * s, 0.0, 0.0)

    return inflow_parabolic


def inflow_velocity(inflow, points, t: float, device=None) -> np.ndarray:
    """An inflow's velocity ``inflow(x, t)`` [m/s] at ``points`` (k, 1..3) [m, the missing coordinates 0] at time
    ``t`` [s], as (k, 3) float64, evaluated by a Warp kernel on ``device`` (one per inflow function, compiled on
    its first use): the velocity a scene starts its fluid with, and a user's check of the function."""
    if not isinstance(inflow, wp.Function):
        raise TypeError(f"inflow must be a Warp function (x: wp.vec3, t: float) -> wp.vec3, got "
                        f"{type(inflow).__name__}")
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or not 1 <= points.shape[1] <= 3:
        raise ValueError(f"points must be (k, 1..3) coordinates [m], got shape {points.shape}")
    points = np.pad(points, ((0, 0), (0, 3 - points.shape[1])))
    if not np.isfinite(t):
        raise ValueError(f"t must be a finite time [s], got {t!r}")
    out = wp.zeros(len(points), dtype=wp.vec3, device=device)
    if len(points):
        wp.launch(_inflow_kernel(inflow), len(points), inputs=[wp.array(points, dtype=wp.vec3, device=device),
                                                              float(t), out], device=device)
    return out.numpy().astype(np.float64)


@lru_cache(maxsize=None)
def _inflow_kernel(inflow):
    def evaluate_inflow(points: wp.array(dtype=wp.vec3), t: float, out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        out[i] = inflow(points[i], t)

    return wp.kernel(evaluate_inflow, enable_backward=False, module="unique")


class OpenFlow:
    """The bookkeeping of a state with open boundaries, as Warp arrays on its device.

    Attributes:
        free: (capacity,) int32: the free slots (``DEAD`` particles) in ``free[:count[0]]``.
        count: (4,) int32: free slots, the next id, particles created in the last step, an inflow that found
            no slot (1).
        flow: (2,) float64: the mass that has crossed the inlet plane into the fluid and the outlet plane out of
            it [kg] (2D: per unit depth [kg/m]) since the start, each net of what flowed back (fluid that left
            through the far end of the inlet buffer, an outlet particle back in the domain), so that the fluid's
            mass is its start plus ``flow[0] - flow[1]``.
        outlet: (3,) float64, the characteristic outlet's: the outlet section's velocity perturbation [m/s] at the
            last transfer (the weighted mean x-velocity less the inflow's of the fluid within a buffer length of
            the plane, less that mean's exponential average), the average [m/s], 1 once set.
        capacity: the number of active slots (live particles plus free ones).
    """

    def __init__(self, state):
        self.state = state
        self.device = state.device
        self.capacity = state.n_active
        d = self.device
        self.free = wp.zeros(self.capacity, dtype=wp.int32, device=d)
        self.count = wp.zeros(4, dtype=wp.int32, device=d)
        self.flow = wp.zeros(2, dtype=wp.float64, device=d)
        self.outlet = wp.zeros(3, dtype=wp.float64, device=d)
        self.recount(next_id=int(state.ids.numpy().max()) + 1)

    def recount(self, next_id: int | None = None) -> None:
        """List the free slots again from ``state.kind`` (after a reordering of the particles)."""
        kind = self.state.kind.numpy()[: self.capacity]
        free = np.flatnonzero(kind == DEAD).astype(np.int32)
        counts = self.count.numpy()
        counts[0] = len(free)
        if next_id is not None:
            counts[1] = next_id
        padded = np.zeros(self.capacity, dtype=np.int32)
        padded[: len(free)] = free
        self.free.assign(padded)
        self.count.assign(counts)

    def live(self) -> np.ndarray:
        """Indices of the live active particles (fluid and buffers), in index order."""
        return np.flatnonzero(self.state.kind.numpy()[: self.capacity] != DEAD)

    def report(self) -> dict:
        """Mass in and out [kg] (2D: per unit depth), the fluid's mass now, the live and free counts."""
        kind = self.state.kind.numpy()[: self.capacity]
        m = self.state.m.numpy()[: self.capacity].astype(np.float64)
        flow = self.flow.numpy()
        return {"mass_in": float(flow[0]), "mass_out": float(flow[1]), "mass_inside": float(m[kind == FLUID].sum()),
                "live": int(np.count_nonzero(kind != DEAD)), "free": int(self.count.numpy()[0])}

