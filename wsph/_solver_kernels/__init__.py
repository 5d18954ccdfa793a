"""Warp kernels of the SPH solver, generated once per physics configuration (internal to :mod:`wsph.solver`).

:func:`build` specialises every kernel on a :class:`KernelKey` — dimension, smoothing kernel, EOS, and the
optional terms of :data:`wsph.terms.OPTIONS` that are on — so a term a scene does not model is not compiled
and costs nothing at run time. One factory per kernel (``create_<kernel>(spec)``, a module per pass) turns
the key's flags into ``wp.static`` branches and calls the physics of :mod:`wsph.terms`, :mod:`wsph.eos` and
:mod:`wsph.kernels`; every pair pass is a :class:`~.pairs.PairPass` whose neighbour loop is the one template of
:mod:`.pairs`. Every per-particle kernel takes ``offset`` first (:func:`wsph.parallel.launch`), then the
:class:`SphParams` (then ``dt`` for the kicks), then the :class:`~wsph.state.ParticleArrays` of the state, then
(pair passes) the :class:`NeighbourLists`. Kernels
are cached per key for the life of the process and Warp's kernel cache keeps the compiled code across runs.
"""

from __future__ import annotations

from functools import lru_cache

from .bodies import create_body_drift, create_body_force, create_body_kick, create_body_sum, create_place_walls
from .density import MAX_H_ITERATIONS, create_density, create_equation_of_state
from .density_gradient import create_density_gradient, create_density_gradient_finish
from .force import create_force, create_force_finish, create_list_record
from .integrate import create_kick, create_kick_drift
from .key import FLAGS, GRID, LISTED, MODE_NAMES, RECORD, KernelKey, NeighbourLists, Spec, SphParams
from .open import create_open_state, create_open_transfer
from .reductions import HEALTH_CAUSES, REDUCE_BLOCKS, create_health, create_list_status, create_min_dt
from .walls import create_wall_record, create_wall_state

__all__ = ["build", "KernelKey", "SphParams", "NeighbourLists", "FLAGS", "HEALTH_CAUSES", "REDUCE_BLOCKS",
           "MAX_H_ITERATIONS", "GRID", "RECORD", "LISTED", "MODE_NAMES", "open_kernels"]


@lru_cache(maxsize=None)
def build(key: KernelKey) -> dict:
    """The kernels ``key`` needs, by name: kick_drift, equation_of_state, kick, min_dt, health, density
    (summation), and force and (walls) wall_state per neighbour mode: ``force`` for ``GRID``; with neighbour
    lists ``force_record`` and ``force_listed`` (:data:`MODE_NAMES`), list_status, list_record and wall_record
    (and force_finish with half lists); where an option adds the density-gradient pass (renormalised
    delta-SPH) density_gradient (and density_gradient_listed with lists) and density_gradient_finish; with bodies
    body_drift, place_walls, body_force (``body_force_listed`` with lists), body_sum and body_kick."""
    spec = Spec.of(key)
    kernels = {"kick_drift": create_kick_drift(spec), "equation_of_state": create_equation_of_state(spec),
               "kick": create_kick(spec), "min_dt": create_min_dt(spec), "health": create_health(spec)}
    if not key.continuity:
        kernels["density"] = create_density(spec)
    for mode in (RECORD, LISTED) if key.neighbour_list else (GRID,):
        kernels["force" + MODE_NAMES[mode]] = create_force(spec, mode)
        if key.walls:
            kernels["wall_state" + MODE_NAMES[mode]] = create_wall_state(spec, mode)
    if "density_gradient" in key.passes:  # a grid query where the force pass records the lists
        for mode in (GRID, LISTED) if key.neighbour_list else (GRID,):
            kernels["density_gradient" + MODE_NAMES[mode]] = create_density_gradient(spec, mode)
        kernels["density_gradient_finish"] = create_density_gradient_finish(spec)
    if key.neighbour_list:
        kernels["list_status"] = create_list_status(spec)
        kernels["list_record"] = create_list_record(spec)
        if key.walls:
            kernels["wall_record"] = create_wall_record(spec)
    if key.half_list:
        kernels["force_finish"] = create_force_finish(spec)
    if key.bodies:
        kernels.update(body_drift=create_body_drift(spec), place_walls=create_place_walls(spec),
                       body_sum=create_body_sum(spec), body_kick=create_body_kick(spec))
        mode = LISTED if key.neighbour_list else GRID
        kernels["body_force" + MODE_NAMES[mode]] = create_body_force(spec, mode)
    return kernels


@lru_cache(maxsize=None)
def open_kernels(key: KernelKey, inflow) -> dict:
    """The open boundaries' kernels (:mod:`wsph.open_boundaries`): open_state and open_transfer, specialised on the
    inflow's Warp function as well as the key."""
    spec = Spec.of(key)
    return {"open_state": create_open_state(spec, inflow), "open_transfer": create_open_transfer(spec, inflow)}
