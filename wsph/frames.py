"""Frames of a solver's state to USD: the stage ``wsph run`` writes, from a script's own time loop.

:class:`wsph.usd.UsdWriter` takes plain arrays and knows no solver; :class:`StageWriter` is the layer above it
that knows what a solver's state holds (fluid, walls, rigid bodies, open boundaries) and turns it into
:mod:`wsph.usd`'s prims and primvars, one frame per :meth:`StageWriter.write`. :func:`wsph.simulation.run_scene`
(``wsph run``) writes its frames with it, so a script that steps a :class:`~wsph.solver.Solver` itself gets the
same stage.

Order: the solver reorders its particle arrays every ``config.sort_every`` steps (:meth:`wsph.solver.Solver.sort`,
for memory locality) and ``state.ids`` follows each particle, so the arrays as they stand are in no fixed order.
Every prim here is written in id order: particle k of one frame is particle k of the next (with open boundaries,
where particles come and go, the ``ids`` of each frame say which is which).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from . import __version__
from .eos import temperature
from .open_boundaries import DEAD
from .surface import as_reconstruction
from .usd import UsdWriter

__all__ = ["StageWriter", "FRAMES_PER_CHUNK"]

FRAMES_PER_CHUNK = 50  # frames per USD chunk layer: bounds the writer's memory on long runs


class StageWriter:
    """Writes frames of a solver's state to a USD stage, with exactly the prims and primvars ``wsph run`` writes.

    The stage (layout in :mod:`wsph.usd`): ``/World/fluid``, the active particles (with open boundaries the live
    ones, buffers included, not the free slots: the count varies, and ``ids`` and the ``mass`` primvar are
    time-sampled), with ``points`` [m], ``velocities`` [m/s], ``widths`` ``(m/rho)^(1/dim)`` [m], ``ids``,
    ``extent`` and the ``density`` [kg/m^dim] and ``pressure`` [Pa] primvars, plus ``internalEnergy`` [J/kg] and
    ``temperature`` [K] with an energy equation; ``/World/boundary``, the fixed particles outside bodies (walls,
    ghosts), where there are any; ``/World/bodies/<name>``, each rigid body's pose over its wall particles in
    the body frame; ``/World/probes``, the probes' and gauges' readings, where ``probes`` are given;
    ``/World/surface``, the liquid's free surface as a triangle Mesh reconstructed from the fluid's particles (not
    the walls' or the bodies') every frame, where ``surface`` is given. Every particle prim is in id order (module
    docstring).

    Use it as a context manager, or call :meth:`close` (an interrupted loop then still leaves a stage holding
    every frame written).

    Args:
        solver: the :class:`~wsph.solver.Solver` whose state (``solver.state``) the frames show.
        path: ``.usd``, ``.usdc`` or ``.usda`` file; its folder must exist.
        fps: frames per second of simulation time (> 0): the stage's ``timeCodesPerSecond``; a frame at time t
            [s] has time code ``t * fps``.
        probes: a :class:`wsph.probes.Probes` over the same state, read at every frame (``/World/probes``), or
            None.
        metadata: the layer's ``customLayerData``; its ``"wsph"`` entry is laid over the writer's own (``kernel``,
            ``fps``, ``wsph_version``, ``warp_version``), other entries are kept as given.
        frames_per_chunk: frames per chunk layer (bounded memory, :mod:`wsph.usd`), or None for one layer.
        mu: the mean molecular weight [-] for the ``temperature`` primvar (with an energy equation;
            :func:`wsph.eos.temperature`).
        flush_seconds: save the stage at least this often [s of wall time].
        resume: ``(frames, t)``: continue the stage at ``path`` after its first ``frames`` frames, the last at time
            ``t`` [s] (a run restarted from a checkpoint, :class:`wsph.usd.UsdWriter`'s ``resume``), or None.
        surface: reconstruct the free surface every frame (3D scenes only; needs pysplashsurf, ``pip install
            'wsph[surface]'``): True for :class:`wsph.surface.SurfaceReconstruction`'s defaults, or one of them
            with parameters of its own; its ``particle_radius`` None is set to half the fluid's particle spacing at
            rest, ``0.5 (m / rho0)^(1/3)`` [m] (the median over the fluid; the same on a restart). None or False: no
            surface. Refused (ValueError: not 3D, or a gas; ImportError where pysplashsurf is missing) before the
            file is made.

    Attributes:
        solver, probes: as given.
        surface: the :class:`~wsph.surface.SurfaceReconstruction` it applies (its radius set), or None.
        writer: the :class:`~wsph.usd.UsdWriter` it writes through.
    """

    def __init__(self, solver, path, fps: float, probes=None, metadata=None,
                 frames_per_chunk: int | None = FRAMES_PER_CHUNK, mu: float = 1.0, flush_seconds: float = 5.0,
                 resume=None, surface=None):
        state = solver.state
        if probes is not None and probes.state is not state:
            raise ValueError("probes must be over the solver's state (Probes(solver.state, ...))")
        self.solver = solver
        self.probes = probes
        self.mu = float(mu)
        self.surface = self._reconstruction(surface)  # (refused before the file is made)
        cfg = solver.config
        meta = dict(metadata or {})
        meta["wsph"] = {"kernel": cfg.kernel, "fps": float(fps), "wsph_version": __version__,
                        "warp_version": wp.config.version, **meta.get("wsph", {})}
        if self.surface is not None:
            meta["wsph"]["surface"] = self.surface.parameters()
        self._varying = solver.open is not None  # open boundaries: the fluid's count changes
        ids, m = state.ids.numpy(), state.m.numpy()
        fluid, boundary = self._members("fluid"), self._members("boundary")
        shapes = None
        if state.bodies is not None:
            x_body = state.x_body.numpy()
            shapes = {name: (x_body[self._members(name)], self._frame(name)["widths"]) for name in state.bodies.names}
        fields = list(self._frame("fluid")["fields"])
        self.writer = UsdWriter(path, fps, None if self._varying else m[fluid], fields=fields,
                                ids=None if self._varying else ids[fluid],
                                boundary_masses=m[boundary] if len(boundary) else None, boundary_ids=ids[boundary],
                                metadata=meta, flush_seconds=flush_seconds, frames_per_chunk=frames_per_chunk,
                                probes=probes.names if probes is not None else None, bodies=shapes,
                                varying=self._varying, resume=resume, surface=self.surface is not None,
                                surface_normals=self.surface is not None and self.surface.normals)

    def _reconstruction(self, surface):
        """``surface`` checked and made a :class:`~wsph.surface.SurfaceReconstruction` with its radius, or None."""
        cfg = self.solver.config
        surface = as_reconstruction(surface, cfg.dim, cfg.eos.rho0)
        if surface is not None and surface.particle_radius is None:  # (the same on a restart: m and rho0 are)
            state = self.solver.state
            idx = self._members("fluid")
            if not len(idx):  # no fluid yet (an inflow that fills the tank): the spacing of every particle
                idx = np.arange(state.n)
            spacing = (state.m.numpy()[idx] / cfg.eos.rho0) ** (1.0 / 3.0)
            surface = dataclasses.replace(surface, particle_radius=0.5 * float(np.median(spacing)))
        return surface

    @property
    def stage(self):
        """The ``Usd.Stage`` being written (None once closed): for extra prims of the caller's own, such as a USD
        scene's reference to its input (``add_to_stage``)."""
        return self.writer.stage

    @property
    def path(self) -> str:
        return self.writer.path

    @property
    def frames(self) -> int:
        """The number of frames written."""
        return self.writer.frames

    def _members(self, part: str) -> np.ndarray:
        """Indices of the fluid particles (``part`` "fluid": the live active ones, buffers included), the fixed ones
        outside bodies ("boundary") or a body's wall particles (its name), in id order."""
        state = self.solver.state
        index = np.arange(state.n)
        if part == "fluid":
            sel = index < state.n_active
            if state.kind.shape[0] == state.n:  # open boundaries: not the free slots
                sel &= state.kind.numpy() != DEAD
        else:
            body = state.body.numpy() if state.bodies is not None else np.full(state.n, -1)
            k = -1 if part == "boundary" else state.bodies.index(part)
            sel = (index >= state.n_active) & (body == k)
        return state.id_order(sel)

    def _frame(self, part: str) -> dict:
        """Positions, velocities, widths, fields, ids and masses of the fluid, boundary or a body's particles, in
        id order."""
        s = self.solver.state
        idx = self._members(part)
        rho = s.rho.numpy()[idx]
        fields = {"density": rho, "pressure": s.p.numpy()[idx]}
        if s.has_energy:
            u = s.u.numpy()[idx]
            fields["internalEnergy"] = u
            fields["temperature"] = temperature(u, self.solver.config.eos.gamma, self.mu).astype(np.float32)
        m = s.m.numpy()[idx]
        widths = (m / rho) ** (1.0 / self.solver.config.dim)
        return {"positions": s.x.numpy()[idx], "velocities": s.v.numpy()[idx], "widths": widths, "fields": fields,
                "ids": s.ids.numpy()[idx], "masses": m}

    def write(self, t: float | None = None, readings=None) -> None:
        """Write one frame of the solver's state as it is now, at simulation time ``t`` [s] (default
        ``solver.time``).

        ``readings``: the probes' row at ``t`` where the caller has recorded it already (e.g. after every step);
        by default the writer records one (``probes.record(t)``, so ``probes.rows`` holds a row per frame).
        """
        if self.writer.stage is None:
            raise RuntimeError("the stage is closed")
        t = self.solver.time if t is None else float(t)
        state = self.solver.state
        probed = None
        if self.probes is not None:
            readings = self.probes.record(t) if readings is None else readings
            probed = (self.probes.points(readings), readings)
        fluid = self._frame("fluid")
        boundary = self._frame("boundary") if self.writer.has_boundary else None
        poses = None
        if state.bodies is not None:
            x, q = state.bodies.position.numpy(), state.bodies.orientation.numpy()
            poses = {name: (x[k], q[k]) for k, name in enumerate(state.bodies.names)}
        counted = {"ids": fluid["ids"], "masses": fluid["masses"]} if self._varying else {}
        mesh = self.surface(fluid["positions"]) if self.surface is not None else None
        self.writer.write_frame(t, fluid["positions"], fluid["velocities"], fluid["widths"], fluid["fields"],
                                boundary, probed, poses, surface=mesh, **counted)

    def close(self) -> None:
        """Save and release the stage (a second call does nothing)."""
        self.writer.close()

    def flatten(self) -> None:
        """After :meth:`close`: rewrite the file as one layer holding every frame
        (:meth:`wsph.usd.UsdWriter.flatten`)."""
        self.writer.flatten()

    def __enter__(self) -> StageWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
