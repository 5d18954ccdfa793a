"""Run a scene: solver, frames to USD, progress, and a summary scored against the scene's reference."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import signal
import sys
import threading
import time

import numpy as np

from .bodies import BodyLog
from .checkpoint import CheckpointError, as_json, checkpoint_path, load
from .checkpoint import write as write_checkpoint
from .frames import FRAMES_PER_CHUNK, StageWriter
from .probes import PROBE_FITS, Probes
from .solver import Solver
from .surface import SurfaceReconstruction, as_reconstruction
from .usd import check_output_path

__all__ = ["run_scene", "RunResult", "FRAMES_PER_CHUNK", "probes_csv_path", "bodies_csv_path", "checkpoint_path"]


@dataclasses.dataclass
class RunResult:
    """What a run did: steps (after a restart: those since), wall time [s], particles, final time [s], score, frames
    written, and the probes (:class:`wsph.probes.Probes` with their recorded rows) and the CSV they went to, where
    the run had any, and
    the bodies' log (:class:`wsph.bodies.BodyLog`, a row per frame) and its CSV, where it had bodies; with an energy
    equation the energy clamp events (:attr:`wsph.solver.Solver.clamp_events`), else None. ``score_units``: the
    unit of each score that has one (the scene's ``SCORE_UNITS``); ``score_note``: why the score means nothing
    yet, where the run was too short for it (the scene's ``score_note(t)``; the summary then gives no score), else
    None. A run split over ranks: ``ranks``, ``imbalance`` (the busiest rank's work over the mean at the end,
    :meth:`wsph.distributed.DistributedRun.work_imbalance`) and ``rebalances`` (the migrations that moved the
    cuts); None (one process).
    """

    steps: int
    wall_time: float
    particles: int
    time: float
    score: dict
    frames: int
    probes: Probes | None = None
    probes_csv: str | None = None
    bodies: BodyLog | None = None
    bodies_csv: str | None = None
    clamp_events: int | None = None
    score_units: dict = dataclasses.field(default_factory=dict)
    score_note: str | None = None
    ranks: int | None = None
    imbalance: float | None = None
    rebalances: int | None = None

    def summary(self) -> str:
        """Steps, wall time, particles and throughput, then the score with units (or why there is none)."""
        rate = self.particles * self.steps / max(self.wall_time, 1e-12)
        parts = [f"{self.steps} steps", f"{self.wall_time:.2f} s wall", f"{self.particles} particles",
                 f"{rate:.3g} particle-steps/s"]
        if self.ranks is not None:
            parts.append(f"{self.ranks} ranks, work imbalance {self.imbalance:.3f} (busiest over mean), "
                         f"{self.rebalances} re-balances")
        if self.clamp_events is not None:
            parts.append(f"energy clamps {self.clamp_events}")
        if self.score and self.score_note:
            parts.append(f"no score: {self.score_note}")
        else:
            parts += [f"{k} {v:.4g}" + (f" {self.score_units[k]}" if k in self.score_units else "")
                      for k, v in self.score.items()]
        return ", ".join(parts)


@contextlib.contextmanager
def _interrupt_between_steps(enabled: bool):
    """Hold a Ctrl-C (SIGINT) until the step in flight has finished; yields the check to call between steps.

    A KeyboardInterrupt raised at an arbitrary point can land inside the worker threads' locks of
    :mod:`wsph.parallel` (or Warp's) and leave a lock held, so that the run hangs instead of stopping. With
    this, the first Ctrl-C raises KeyboardInterrupt at the next check, between steps, where no launch is in
    flight; a second one raises at once. Only in the main thread (signal handlers live there).
    """
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    pending = []

    def hold(signum, frame):
        if pending:
            raise KeyboardInterrupt
        pending.append(signum)

    def check():
        if pending:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield check
    finally:
        signal.signal(signal.SIGINT, previous)


def probes_csv_path(out: str) -> str:
    """``DIR/STEM.probes.csv`` for the output ``DIR/STEM.usdc``."""
    return os.path.splitext(out)[0] + ".probes.csv"


def bodies_csv_path(out: str) -> str:
    """``DIR/STEM.bodies.csv`` for the output ``DIR/STEM.usdc``."""
    return os.path.splitext(out)[0] + ".bodies.csv"


class _Whole:
    """A split run's whole state on rank 0, as the frame writer reads a solver: ``state``, ``config``, ``open`` and
    ``time``."""

    open = None

    def __init__(self, state, config, run):
        self.state, self.config, self._run = state, config, run

    @property
    def time(self) -> float:
        return self._run.time


def _collective(comm, make):
    """``make()`` on every rank (``comm``, or one process where None); a failure on any rank raised on all alike, a
    :class:`~wsph.checkpoint.CheckpointError` as such (one line on the command line)."""
    if comm is None:
        return make()
    failure, made = None, None
    try:
        made = make()
    except Exception as exc:  # noqa: BLE001 - raised again on every rank below
        failure = (isinstance(exc, CheckpointError), f"{exc}" if isinstance(exc, CheckpointError) else
                   f"{type(exc).__name__}: {exc}")
    failures = [(q, f) for q, f in enumerate(comm.allgather(failure)) if f is not None]
    if failures:
        q, (checkpoint, message) = failures[0]
        raise CheckpointError(message) if checkpoint else RuntimeError(f"rank {q}: {message}")
    return made


def _read_restart(path, name: str, params: dict, options: dict, out) -> tuple[str, dict, dict]:
    """(the path read, meta, arrays) of the checkpoint to restart from, refused (CheckpointError, one line) where
    it is of another scene, other parameters or other run options, or where the stage it continues is missing."""
    read, meta, arrays = load(path)
    if meta.get("scene") != name:
        raise CheckpointError(f"checkpoint {read} is of scene {meta.get('scene')!r}, not {name!r}")
    for what, theirs, ours in (("parameter", meta.get("parameters", {}), as_json(params)),
                               ("run option", meta.get("options", {}), options)):
        for key in sorted(set(theirs) | set(ours)):
            if theirs.get(key) != ours.get(key):
                raise CheckpointError(f"checkpoint {read} is of another run of {name}: its {what} {key} is "
                                      f"{theirs.get(key)!r}, this run's {ours.get(key)!r}")
    if out is not None and not meta.get("frames", 0):
        raise CheckpointError(f"checkpoint {read} is of a run without a stage: restart it without out")
    if out is not None and not os.path.isfile(out):
        raise CheckpointError(f"checkpoint {read}: the stage it continues, {out}, is not there")
    if out is None and meta.get("frames", 0):
        raise CheckpointError(f"checkpoint {read} is of a run that wrote a stage: restart it with out, the stage")
    return read, meta, arrays


def _restore_state(state, resumed, split: bool) -> None:
    """The checkpoint's particles into ``state``, in their order (``split``: for a run split over ranks, which warns
    where the checkpoint's run was not); CheckpointError where they do not fit the scene's."""
    import warp as wp

    from .distributed import per_particle_arrays
    from .state import OPTIONAL

    read, meta, arrays = resumed
    names = per_particle_arrays(state)
    stored = {key[len("state/"):]: values for key, values in arrays.items() if key.startswith("state/")}
    fits = set(names) <= set(stored) <= set(names) | set(OPTIONAL)  # a solver's scratch arrays as well
    if not fits or any(stored[n].shape != getattr(state, n).numpy().shape for n in names):
        raise CheckpointError(f"checkpoint {read}: its particles do not fit the scene's ({len(stored.get('x', []))} "
                              f"for {state.n}, or other arrays)")
    for n in set(stored) - set(names):  # allocated by the solver that wrote it (e.g. the half lists' scratch)
        setattr(state, n, wp.zeros(state.n, dtype=OPTIONAL[n], device=state.device))
    if split and not meta.get("split"):
        import warnings

        warnings.warn(f"checkpoint {read} is of a one-process run (half lists, re-sorting): split over ranks it "
                      "continues to round-off, not bit for bit", stacklevel=3)
    for n in sorted(stored):  # in the order it was stored: a split run's slots are the one-process run's indices
        getattr(state, n).assign(stored[n])


def _records(scene) -> dict:
    """What a scene's ``monitor`` has recorded for its score: its lists that are no parameter (``front``,
    ``history``, ...), and the readings of the probes it keeps (``{"times": ..., "rows": ...}`` for each)."""
    out = {}
    for f in dataclasses.fields(scene):
        value = getattr(scene, f.name)
        if f.init or not isinstance(value, list):
            continue
        if value and all(isinstance(v, Probes) for v in value):
            out[f.name] = [{"times": list(p.times), "rows": [[float(v) for v in row] for row in p.rows]}
                           for p in value]
        elif not f.name.startswith("_"):
            out[f.name] = value
    return out


def _restore_logs(resumed, probes, bodies, scene) -> None:
    """The probes' readings, the bodies' rows and the scene's records up to the checkpoint."""
    meta, arrays = resumed[1], resumed[2]
    saved = meta.get("records", {})
    for name, rows in _records(scene).items():
        if rows and isinstance(rows[0], dict):  # the scene's probes
            for kept, record in zip(getattr(scene, name), saved.get(name, []), strict=False):
                kept.times = [float(t) for t in record["times"]]
                kept.rows = [np.array(row, dtype=np.float64) for row in record["rows"]]
            continue
        rows[:] = [tuple(row) if isinstance(row, list) else row for row in saved.get(name, [])]
    if probes is not None and "log/probe_times" in arrays:
        probes.times = [float(t) for t in arrays["log/probe_times"]]
        probes.rows = list(arrays["log/probe_rows"])
    if bodies is not None and "bodies_log" in meta:
        bodies.times = [float(t) for t in meta["bodies_log"]["times"]]
        bodies.rows = [dict(row) for row in meta["bodies_log"]["rows"]]


def _checkpoint_of(snap, solver, state, comm, scene, name, params, options, writer, probes, bodies, extra, cfg):
    """(meta, arrays) of a checkpoint of the run as it stands from the solver's ``snap`` (:meth:`Solver.snapshot`,
    or a split run's on the process that writes). A split run's ``state`` is its whole state, just refreshed."""
    from .distributed import per_particle_arrays

    values, arrays = snap
    arrays = dict(arrays) | {f"state/{n}": getattr(state, n).numpy() for n in per_particle_arrays(state)}
    meta = {"scene": name, "parameters": as_json(params), "options": options, "time": solver.time,
            "steps": solver.steps, "frames": writer.frames if writer is not None else 0, "solver": values,
            "split": cfg.half_list is False and cfg.sort_every == 0, "ranks": 1 if comm is None else comm.size,
            "extra": as_json(extra or {}), "records": as_json(_records(scene))}
    if probes is not None:
        arrays["log/probe_times"], arrays["log/probe_rows"] = probes.table()
    if bodies is not None:
        meta["bodies_log"] = {"times": bodies.times, "rows": bodies.rows}
    return meta, arrays


def run_scene(scene, name: str, out=None, fps: float = 50.0, device=None, progress: bool | None = None,
              extra_metadata=None, interrupt_between_steps: bool = False, measures=(),
              probes_every_step: bool = False, probe_fit: str = "shepard", single_file: bool = False,
              built=None, progress_every: float | None = None, comm=None, checkpoint_every: float | None = None,
              checkpoint=None, restart=None, surface=None) -> RunResult:
    """Run ``scene`` to its ``t_end``, writing frames every 1/fps [s] of simulation time to ``out``.

    ``progress``: show a tqdm bar (default: when stderr is a terminal). ``progress_every``: where no bar is
    shown, a progress line to stderr every this many seconds of wall time (simulated time, steps, particles, wall
    time and an estimate of the time left; for logs and cluster jobs), or None for none.
    ``interrupt_between_steps``: hold a Ctrl-C until the current step ends, then raise KeyboardInterrupt (for
    applications such as the command line; a library caller keeps its own SIGINT handling). Either way the
    frames written so far are saved.

    ``measures``: pressure probes and wave gauges, ``(kind, name, coordinates)`` as :class:`wsph.probes.Probes`
    takes them (scenes with a ``probe_domain()``, the liquid ones); sampled at every frame (and after every step
    with ``probes_every_step``), in ``result.probes``, and with ``out`` written to ``DIR/STEM.probes.csv`` and
    to the stage's ``/World/probes``; ``probe_fit``: how the probes read the pressure (``Probes``' ``fit``). A
    probe outside the tank, or an unknown fit, is refused before anything is written.

    ``single_file``: at the end (or on an error), rewrite ``out`` as one flattened layer holding every frame, for
    USD readers that ignore value clips (:meth:`wsph.usd.UsdWriter.flatten`); with checkpoints, only at the end
    (a run stopped before it keeps its chunks, for a restart to continue).

    ``built``: the scene's ``(config, state)`` where the caller has built it already (the command line does, to
    refuse a geometry that cannot be sampled before anything is written), else built here.

    A scene with rigid bodies (``state.bodies``) logs their pose, velocity, force and torque at every frame, in
    ``result.bodies`` and with ``out`` in ``DIR/STEM.bodies.csv`` and the stage's ``/World/bodies``.

    ``comm``: an mpi4py communicator to split the run over its ranks (:class:`wsph.distributed.DistributedRun`,
    which sets what it needs of the configuration); every rank calls this alike, rank 0 writes the frames (the
    particles the ranks own, gathered), reads the probes and gauges from them and scores the run; the others
    return the same result without the score or the probes.

    ``checkpoint_every``: write a checkpoint (:mod:`wsph.checkpoint`: the run's complete state, atomically, the one
    before kept) at the first frame at or after every multiple of this many seconds [s] of simulation time, to
    ``checkpoint`` (default ``DIR/STEM.checkpoint.npz`` beside ``out``); None: none. ``restart``: a checkpoint to
    continue from, written by a run of the same scene, parameters, frame rate and probes (refused in one line
    otherwise, and where it is of another wsph version; a corrupt or truncated one gives way to the one before it,
    with a warning): the run goes on from its time, the stage at ``out`` continues after the checkpoint's frame
    (the frames before it are not rewritten), and every later frame, probe reading and body row equals the
    uninterrupted run's bit for bit on the CPU — with any number of threads, and on any number of ranks where the
    checkpoint's run was split over ranks (their configuration: full lists, no re-sorting; a one-process run's
    checkpoint continues on ranks to round-off).

    ``surface``: with ``out``, a ``/World/surface`` Mesh of the liquid's free surface every frame, reconstructed
    from the fluid's particles (:class:`wsph.frames.StageWriter`'s ``surface``: True for
    :class:`wsph.surface.SurfaceReconstruction`'s defaults, or one of them); 3D scenes only, and it needs
    pysplashsurf: refused (ValueError, ImportError) on every rank before anything is written; a restart's surface
    equals the uninterrupted run's to round-off, not bit for bit (:mod:`wsph.surface`). None: none.
    """
    if probe_fit not in PROBE_FITS:
        raise ValueError(f"probe_fit must be one of {', '.join(PROBE_FITS)}, got {probe_fit!r}")
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0.0):
        raise ValueError(f"fps must be positive and finite, got {fps!r}")
    if out is not None:
        out = check_output_path(out)
    if checkpoint_every is not None:
        checkpoint_every = float(checkpoint_every)
        if not (math.isfinite(checkpoint_every) and checkpoint_every > 0.0):
            raise ValueError(f"checkpoint_every must be a positive, finite time [s], got {checkpoint_every!r}")
        if checkpoint is None and out is None:
            raise ValueError("checkpoint_every needs a checkpoint path or an out to put it beside")
    checkpoint = None if checkpoint_every is None else os.fspath(checkpoint or checkpoint_path(out))
    lead = comm is None or comm.rank == 0  # the process that writes, shows progress and scores
    params = {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene) if f.init}
    measures = list(measures) + list(scene.measures() if hasattr(scene, "measures") else [])
    surfaced = SurfaceReconstruction() if surface is True else surface  # a restart's must equal its run's
    options = as_json({"fps": fps, "measures": measures, "probe_fit": probe_fit,
                       "probes_every_step": probes_every_step,
                       "surface": surfaced.parameters() if isinstance(surfaced, SurfaceReconstruction) else None})
    resumed = None
    if restart is not None:  # read and checked (rank 0) before anything is built or written; the others read the
        resumed = _collective(comm, lambda: _read_restart(restart, name, params, options, out) if lead else None)
        if comm is not None:  # file it chose
            chosen, mine = comm.bcast(resumed[0] if lead else None, root=0), resumed
            resumed = _collective(comm, lambda: mine if lead else load(chosen, fall_back=False))
        fell_back = resumed[0] != os.fspath(restart)
        if lead and fell_back and checkpoint and os.path.abspath(restart) == os.path.abspath(checkpoint):
            os.replace(restart, f"{restart}.broken")  # the next checkpoint keeps the good one before it
    cfg, state = scene.build(device) if built is None else built
    as_reconstruction(surface, cfg.dim, cfg.eos.rho0)  # refused on every rank alike (the StageWriter sets its radius)
    probes = None
    if comm is not None:
        from .distributed import DistributedRun, distributed_config

        cfg = distributed_config(cfg)
    elif resumed is not None and resumed[1]["split"]:  # the ranks' configuration, as the run that wrote it
        cfg = dataclasses.replace(cfg, half_list=False, sort_every=0)
    if measures:  # (from the scene's first state, as the run that wrote a checkpoint built them)
        if not hasattr(scene, "probe_domain"):
            raise ValueError(f"scene {name!r} has no probes or gauges (only the liquid scenes with a tank do)")
        probes = Probes(state, cfg.kernel, float(np.median(state.h.numpy()[: state.n_active])), cfg.dim, measures,
                        scene.probe_domain(), gravity=cfg.gravity, fit=probe_fit, device=device)
    if resumed is not None:
        _restore_state(state, resumed, split=comm is not None)
    if resumed is None:
        solver = Solver(cfg, state) if comm is None else DistributedRun(comm, cfg, state)
    else:
        values = resumed[1]["solver"]
        if comm is None:
            solver = Solver(cfg, state, time=values["time"], h_range=values["h_range"])
            solver.restore(values, resumed[2])
        else:
            solver = DistributedRun(comm, cfg, state, resume=(values, resumed[2]))
    view = solver if comm is None else _Whole(state, cfg, solver)  # what the writer and the scene read
    if comm is not None:
        view.open = solver.open_flow  # the whole run's open boundaries, or None
    bodies = BodyLog(state.bodies) if state.bodies is not None else None
    writer = None
    if resumed is not None:
        _restore_logs(resumed, probes, bodies, scene)

    def open_stage():
        meta = {"wsph": {"scene": name, "parameters": params}}
        if probes is not None:
            meta["wsph"]["probe_fit"] = probe_fit
        if extra_metadata:
            meta["wsph"].update(extra_metadata)
        resume = None if resumed is None else (resumed[1]["frames"], resumed[1]["solver"]["time"])
        try:
            made = StageWriter(view, out, fps, probes=probes, metadata=meta, frames_per_chunk=FRAMES_PER_CHUNK,
                               mu=getattr(scene, "mu", 1.0), resume=resume, surface=surface)
        except ValueError as exc:
            if resume is None:
                raise
            raise CheckpointError(f"checkpoint {resumed[0]}: {exc}") from None
        if hasattr(scene, "add_to_stage") and resume is None:  # e.g. the geometry of a scene authored in USD
            scene.add_to_stage(made.stage, out)
        return made

    if out is not None:  # a stage that cannot be continued refused on every rank alike
        writer = _collective(comm if resumed is not None else None, open_stage if lead else lambda: None)

    def write(t):
        if comm is not None:
            solver.refresh(state if lead else None)
        readings = None
        if probes is not None and lead:  # with probes_every_step the step that ended at t recorded it already
            recorded = probes_every_step and probes.times and probes.times[-1] == t
            readings = probes.rows[-1] if recorded else probes.record(t)
        if bodies is not None:
            bodies.record(t)
        if writer is not None:
            writer.write(t, readings)

    n_frames = int(math.floor(scene.t_end * fps + 1e-9))
    frame_times = [k / fps for k in range(1, n_frames + 1)]
    if not frame_times or frame_times[-1] < scene.t_end * (1 - 1e-9):
        frame_times.append(scene.t_end)
    t0, steps0 = solver.time, solver.steps  # a restart's
    frame_times = [t for t in frame_times if t > t0 * (1 + 1e-12)]  # a restart goes on after its frame
    next_checkpoint = [math.inf if checkpoint_every is None else checkpoint_every * (math.floor(t0 / checkpoint_every
                                                                                                + 1e-9) + 1)]

    def take_checkpoint(t):
        if t < next_checkpoint[0] * (1 - 1e-12) or t >= scene.t_end * (1 - 1e-12):
            return
        next_checkpoint[0] = checkpoint_every * (math.floor(t / checkpoint_every + 1e-9) + 1)
        snap = solver.snapshot()  # (collective: None on the ranks that do not write)

        def save():
            if writer is not None:
                writer.writer.save()  # the frames up to the checkpoint on the disk first
            write_checkpoint(checkpoint, *_checkpoint_of(snap, solver, state, comm, scene, name, params, options,
                                                         writer, probes, bodies, extra_metadata, cfg))

        _collective(comm, save if lead else lambda: None)
    show = lead and (sys.stderr.isatty() if progress is None else progress)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=scene.t_end, initial=t0, unit="s(sim)", bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s "
                   "[{elapsed}<{remaining}] {postfix}", file=sys.stderr)
    start = time.perf_counter()
    monitor = getattr(scene, "monitor", None)
    logged = [start]

    def log(so):
        now = time.perf_counter()
        if bar is not None or progress_every is None or not lead or now - logged[0] < progress_every:
            return
        logged[0] = now
        left = (now - start) * (scene.t_end - so.time) / max(so.time - t0, 1e-30)
        print(f"{name}: t = {so.time:.4g} of {scene.t_end:g} s, {so.steps} steps, {state.n_active} particles, "
              f"{now - start:.0f} s wall, about {left:.0f} s left", file=sys.stderr, flush=True)
    with _interrupt_between_steps(interrupt_between_steps) as between_steps:

        def callback(so):
            between_steps()
            log(so)
            sampled = probes is not None and probes_every_step
            if comm is not None and (monitor is not None or sampled):  # they read the whole state
                so.refresh(state if lead else None)
            if monitor is not None and lead:
                monitor(state, so.time)
            if sampled and lead:
                probes.record(so.time)

        finished = False
        try:
            if resumed is None:
                write(0.0)
            for k, t_frame in enumerate(frame_times):
                solver.advance_to(t_frame, callback=callback)
                write(solver.time)
                take_checkpoint(solver.time)
                if bar is not None:
                    bar.update(solver.time - bar.n)
                    rate = (solver.steps - steps0) / max(time.perf_counter() - start, 1e-9)
                    bar.set_postfix_str(f"frames {k + 2}, {rate:.0f} steps/s")
            finished = True
        finally:  # the frames so far are saved on an error or an interrupt too
            if writer is not None:
                writer.close()
                if single_file and (finished or checkpoint is None):  # (a stage of chunks a restart continues)
                    writer.flatten()
            if probes is not None and out is not None and lead:
                probes.write_csv(probes_csv_path(out))
            if bodies is not None and out is not None and lead:
                bodies.write_csv(bodies_csv_path(out))
            if bar is not None:
                bar.close()
    wall = time.perf_counter() - start
    clamps = solver.clamp_events if solver.key.energy else None
    score = scene.score(state, solver.time) if hasattr(scene, "score") and lead else {}
    probes = probes if lead else None  # the whole state, and so the readings, are rank 0's
    return RunResult(solver.steps - steps0, wall, state.n_active, solver.time, score,
                     writer.frames if writer is not None else 0, probes,
                     probes_csv_path(out) if probes is not None and out is not None else None, bodies,
                     bodies_csv_path(out) if bodies is not None and out is not None else None,
                     clamps, dict(getattr(scene, "SCORE_UNITS", {})),
                     scene.score_note(solver.time) if hasattr(scene, "score_note") else None,
                     *((comm.size, solver.work_imbalance(), solver.rebalances) if comm is not None else ()))
