"""The ``wsph`` command line: ``wsph run``, ``wsph scenes``, ``wsph kernels``, ``wsph --version``."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import sys
import warnings

from . import __version__

__all__ = ["main", "build_parser", "UsageError"]


class UsageError(Exception):
    """Bad input from the command line: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors in one line (``wsph run: error: ...``, exit status 2) as the commands' own are,
    not after the full usage; ``--help`` still prints it."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, allow_abbrev=False, **kwargs)  # options as written: a scene has many of them

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _cmd_kernels(args) -> int:
    from . import kernels

    print(f"{'name':<16} {'support':>8}  {'sigma 1D':>10} {'sigma 2D':>10} {'sigma 3D':>10}  description")
    for name in kernels.names():
        k = kernels.get(name)
        sig = " ".join(f"{s:10.6f}" for s in k.sigma)
        print(f"{name:<16} {k.support:>6g} h  {sig}  {k.description}")
    return 0


def _cmd_scenes(args) -> int:
    import textwrap

    from . import scenes
    from .probes import PROBE_FITS
    from .terms import OPTIONS

    try:
        names = [scenes.get(args.scene) and args.scene] if args.scene else scenes.names()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name in names:
        cls = scenes.get(name)
        print(f"{name}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        key = cls().config().kernel_key()
        fields = {f.name: f for f in _scene_fields(cls)}
        dims = "2 or 3 (--dim)" if "dim" in fields else getattr(cls, "DIMENSIONS", key.dim)
        print(f"  dimensions: {dims}")
        physics = [f"kernel {key.kernel}", f"EOS {key.eos}"] + [o.label for o in OPTIONS if getattr(key, o.flag)]
        print(f"  physics: {', '.join(physics)}")
        if not args.scene:
            continue
        rows = [(f"{_flag(f)} {scenes.option_metavar(f, cls) or f.name.upper()}", scenes.option_help(cls, f))
                for f in fields.values()]
        if hasattr(cls, "probe_domain"):
            rows += [(f"--probe {PROBE_FORM}", PROBE_HELP), (f"--gauge {GAUGE_FORM}", GAUGE_HELP),
                     (f"--probe-fit {'|'.join(PROBE_FITS)}", PROBE_FIT_HELP), ("--probe-every-step", EVERY_STEP_HELP)]
            if not hasattr(cls, "from_stage"):
                rows.insert(-2, (f"--sensor {SENSOR_FORM}", SENSOR_HELP))
        for flag, text in rows:
            print(textwrap.fill(text, 116, initial_indent=f"  {flag:<30} ", subsequent_indent=" " * 33))
    if not args.scene:
        print("`wsph scenes SCENE` lists a scene's options, their units and ranges")
    return 0


PROBE_FORM, GAUGE_FORM = "NAME:x,y[,z]", "NAME:x[,z]"
PROBE_FIT_HELP = ("how the probes read the pressure: shepard (the kernel-weighted mean, the hydrostatic part "
                  "extrapolated; default) or linear (the value of a weighted least-squares plane: first-order on a "
                  "wall, where a flow's pressure rises or falls towards it)")
PROBE_HELP = "a pressure probe at a point [m], inside the tank; repeatable; readings [Pa] to STEM.probes.csv"
SENSOR_FORM = "NAME:x0,y0[,z0]:x1,y1[,z1]"
SENSOR_HELP = ("a pressure sensor over a face [m] (its lower and upper corners, inside the tank: a segment of a wall "
               "in 2D, a rectangle in 3D), reading the mean over the face of the pressure a probe reads; repeatable; "
               "readings [Pa] to STEM.probes.csv")
EVERY_STEP_HELP = ("record the probes, sensors and gauges after every time step as well as at every frame (a record "
                   "fine enough for an impact's peak, without writing more frames)")
GAUGE_HELP = ("a wave gauge at a horizontal position [m], over the tank; repeatable; the free-surface height [m] "
              "to STEM.probes.csv")
STAGE_PROBE_HELP = ("a pressure probe at a point in the stage's units and axes, inside the tank; repeatable; readings "
                    "[Pa] to STEM.probes.csv")
STAGE_GAUGE_HELP = ("a wave gauge at a horizontal position in the stage's units and axes (x,z on a Y-up stage, x,y on "
                    "a Z-up one), over the tank; repeatable; the free-surface height above the stage's origin along "
                    "its up axis [m] to STEM.probes.csv")


def _repeatable(f) -> bool:
    return str(f.type).startswith(("Boxes", "Paths"))


def _flag(f) -> str:
    """A scene field's option: ``--kebab-name``, in the singular for a repeatable one (``--obstacle``,
    ``--obstacle-mesh``)."""
    name = f.name
    if _repeatable(f):
        name = name[:-2] if name.endswith(("shes", "xes")) else name.removesuffix("s")
    return "--" + name.replace("_", "-")


def _converter(type_name: str, flag: str):
    """An argparse ``type`` for a scene field annotated ``type_name``; errors name the flag."""
    from .scenes import parse_value

    def convert(text):
        try:
            return parse_value(type_name, text, flag)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return convert


def _scene_fields(cls):
    from .scenes import fields

    return fields(cls)


def _scene_kwargs(args, cls) -> dict:
    kwargs = {f.name: getattr(args, f.name) for f in _scene_fields(cls) if getattr(args, f.name) is not None}
    if "path" in {f.name for f in dataclasses.fields(cls)}:  # a scene read from a file: its name is the path
        kwargs["path"] = args.scene
    for f in _scene_fields(cls):
        if _repeatable(f) and f.name in kwargs:  # repeated options: one tuple of boxes
            kwargs[f.name] = tuple(box for boxes in kwargs[f.name] for box in boxes)
    return kwargs


def _measures(args, scene) -> list:
    """The --probe and --gauge options, parsed for the scene's dimension and checked against its tank; a scene
    authored in USD takes them in the stage's units and axes (``from_stage``) and they are checked there."""
    from .probes import check_measures, parse_measure

    given = getattr(args, "measures", None) or []
    staged = hasattr(scene, "from_stage")
    try:
        measures = [parse_measure(kind, text, scene.dim, up=scene.up_index if staged else 1) for kind, text in given]
        if staged:  # the options and the stage's own, in the stage's units and axes
            check_measures(measures + scene.stage_measures(), scene.stage_domain(), scene.dim, up=scene.up_index,
                           unit="stage units")
            measures = [scene.from_stage(*m) for m in measures]
        everything = measures + list(scene.measures() if hasattr(scene, "measures") else [])  # a stage's own too
        if everything:
            check_measures(everything, scene.probe_domain(), scene.dim)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return measures


def _as_typed(message: str, cls, sources=None) -> str:
    """A scene's error in the words of the command line: a message that starts with an option's Python name
    (``t_end must be ...``) starts with the option (``--t-end must be ...``), or with the stage attribute that gave
    it (``/wsph.wsph:t_end must be ...``; ``sources`` as ``args.option_sources``)."""
    from . import scenes

    for f in scenes.fields(cls):
        if message.startswith(f.name + " ") or message.startswith(f.name + ":"):
            source = (sources or {}).get(f.name, "default")
            given = ("--" + f.name.replace("_", "-") if source in ("command line", "default")
                     else f"{source}.wsph:{f.name}")
            return given + message[len(f.name):]
    return message


def _scene_and_threads(args):
    """The scene the options describe, with --threads and --device checked; raises UsageError."""
    import warp as wp

    from . import parallel, scenes

    try:
        cls = scenes.get(args.scene)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        kwargs = _scene_kwargs(args, cls)
        if args.command == "run":
            kwargs = _with_stage_options(args, cls, kwargs)
        scene = cls(**kwargs)
        if args.threads is not None:
            parallel.set_num_threads(args.threads)
        devices = [str(d) for d in wp.get_devices()]
        if wp.get_cuda_device_count():
            devices.append("cuda")  # the default GPU; split over ranks, each rank's (distributed.rank_device)
        if args.device not in devices:
            raise ValueError(f"--device must be one of {', '.join(devices)}, got {args.device!r}")
    except (ValueError, TypeError) as exc:
        raise UsageError(_as_typed(str(exc), cls, getattr(args, "option_sources", None))) from None
    return scene


def _check_run_option(name: str, value) -> None:
    """``wsph run``'s own options that a stage may carry too, in their ranges (ValueError without the name)."""
    from .probes import PROBE_FITS

    if name == "fps" and not (math.isfinite(value) and value > 0):
        raise ValueError(f"must be positive and finite [1/s], got {value:g}")
    if name == "probe_fit" and value not in PROBE_FITS:
        raise ValueError(f"must be one of {', '.join(PROBE_FITS)}, got {value!r}")


def _with_stage_options(args, cls, given: dict) -> dict:
    """The scene's options: those given on the command line, then a USD stage's own (``wsph:NAME`` attributes,
    :func:`wsph.scenes.usd_scene.stage_options`), then the defaults; sets ``wsph run``'s own options the same way
    (:data:`wsph.scenes.usd_scene.RUN_OPTIONS`) and ``args.option_sources``, where each came from."""
    from . import scenes
    from .scenes.usd_scene import RUN_OPTIONS, stage_options

    staged = stage_options(args.scene) if cls is scenes.UsdScene else {}
    sources = {}
    kwargs = dict(given)
    for f in scenes.fields(cls):
        if f.name in given:
            sources[f.name] = "command line"
        elif f.name in staged:
            kwargs[f.name], sources[f.name] = staged[f.name]
        else:
            sources[f.name] = "default"
    for name, (_, default) in RUN_OPTIONS.items():
        if getattr(args, name, None) is not None:
            sources[name] = "command line"
        elif name in staged:
            setattr(args, name, staged[name][0])
            sources[name] = staged[name][1]
        else:
            setattr(args, name, default)
            sources[name] = "default"
        try:
            _check_run_option(name, getattr(args, name))
        except ValueError as exc:
            named = "--" + name.replace("_", "-") if sources[name] == "command line" else f"{sources[name]}.wsph:{name}"
            raise ValueError(f"{named} {exc}") from None
    args.option_sources = sources
    return kwargs


def _built(scene, args):
    """The scene's ``(config, state)``: its particles sampled and its configuration checked, before any file is
    written; a geometry that cannot be sampled (a region outside the tank, a shape too thin for the spacing, a
    body that overlaps an obstacle, ...) raises UsageError naming the prim or option."""
    try:
        return scene.build(args.device)
    except ValueError as exc:
        raise UsageError(_as_typed(str(exc), type(scene), getattr(args, "option_sources", None))) from None


def _output(args) -> str:
    """The output path: ``--out``, or ``SCENE.usdc`` in the current folder (a USD scene's stem; ``STEM.out.usdc``
    where that is the scene file itself)."""
    from .usd import check_output_path

    stem = os.path.splitext(os.path.basename(args.scene))[0]  # a scene's name, or a USD file's stem
    out = args.out or f"{stem}.usdc"
    if os.path.exists(args.scene) and os.path.abspath(out) == os.path.abspath(args.scene):
        if args.out:
            raise ValueError(f"--out {out} is the scene file itself: give another --out")
        out = f"{stem}.out.usdc"
    return check_output_path(out, missing_folder_ok=True)


def _ranks():
    """The MPI communicator of a run started by ``mpiexec -n N`` (N > 1), or None; UsageError without mpi4py."""
    if _launched_as_ranks()[0] == 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise UsageError("a run under mpiexec needs mpi4py: pip install 'wsph[mpi]'") from None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


def _abort_ranks(comm, command: str, message: str, status: int):
    """One rank's unforeseen failure ends every rank (the others would wait for it at the next exchange); this
    process ends here whether or not ``Abort`` returns."""
    print(f"wsph {command}: {message}", file=sys.stderr, flush=True)
    comm.Abort(status)
    os._exit(status)


# a restart's own choices (--out: where the run's stage is now, where it was moved); the rest is the checkpoint's
RESTART_OWN = ("--threads", "--device", "--progress-every", "--out")


def _options(argv: list[str], names) -> tuple[list[str], list[str]]:
    """``argv`` split into the options ``names`` with their values (``--name value``, ``--name=value`` as the
    two), and the rest."""
    picked, rest, k = [], [], 0
    while k < len(argv):
        name, eq, value = argv[k].partition("=")
        if name not in names:
            rest.append(argv[k])
            k += 1
        elif eq:
            picked += [name, value]
            k += 1
        else:
            picked += argv[k: k + 2]
            k += 2
    return picked, rest


def _restart_argv(argv: list[str]) -> list[str]:
    """``wsph run --restart CHECKPOINT [own options]`` as the command line of the run the checkpoint holds, with the
    restart's own options (RESTART_OWN) in place of its; UsageError where other options come with it."""
    from .checkpoint import CheckpointError, read_meta

    k = argv.index("run")
    restart, rest = _options(argv[k + 1:], ("--restart",))
    own, other = _options(rest, RESTART_OWN)
    if len(restart) != 2:
        raise UsageError("--restart takes one checkpoint: --restart CHECKPOINT")
    if other:
        raise UsageError(f"--restart continues the checkpoint's run with its scene, options and output: give only "
                         f"{', '.join(RESTART_OWN)} with it, got {other[0]}")
    try:
        meta = read_meta(restart[1], fall_back=True)  # run_scene says so where it falls back
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None
    command = meta.get("extra", {}).get("command")
    if not isinstance(command, list):
        raise UsageError(f"checkpoint {restart[1]} was not written by wsph run: continue it from Python, "
                         "wsph.simulation.run_scene(..., restart=CHECKPOINT)")
    kept = _options(command, RESTART_OWN[:-1])[1]  # the run's --out, unless the restart gives its own
    if "--out" in own:
        kept = _options(kept, ("--out",))[1]
    return argv[:k] + ["run", *kept, *own, *restart]


def _cmd_run(args) -> int:
    from .simulation import run_scene

    comm = _ranks()
    scene = _scene_and_threads(args)
    if comm is not None:  # --device cuda: a GPU per rank
        from .distributed import rank_device

        args.device = rank_device(comm, args.device)
    measures = _measures(args, scene)
    try:
        out = _output(args)
        if not args.progress_every >= 0:
            raise ValueError(f"--progress-every must be >= 0 [s], got {args.progress_every}")
        if args.vtk is not None:
            from .vtk import check_vtk_dir

            try:
                check_vtk_dir(args.vtk)
            except ValueError as exc:
                raise ValueError(str(exc).replace("out_dir: ", "--vtk ", 1)) from None
            if os.path.abspath(args.vtk) == os.path.abspath(out):
                raise ValueError(f"--vtk {args.vtk} is the output stage itself: give a folder for the VTK files")
        if args.checkpoint_every is not None and not (math.isfinite(args.checkpoint_every)
                                                      and args.checkpoint_every > 0):
            raise ValueError(f"--checkpoint-every must be a positive, finite time [s], got {args.checkpoint_every}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    built = _built(scene, args)
    if args.surface:  # a 2D or gas scene, or no pysplashsurf: refused before anything is written
        from .surface import as_reconstruction

        try:
            as_reconstruction(True, built[0].dim, built[0].eos.rho0)
        except (ValueError, ImportError) as exc:
            raise UsageError(f"--surface: {str(exc).removeprefix('surface: ')}") from None
    if comm is not None:
        from .distributed import distributed_config

        try:
            built = (distributed_config(built[0]), built[1])
        except ValueError as exc:
            raise UsageError(f"{args.scene}: {exc}") from None
    lead = comm is None or comm.rank == 0
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)  # every rank: each checks the path
    from .checkpoint import CheckpointError
    from .open_boundaries import CapacityExhausted
    from .solver import SimulationDiverged

    try:
        result = run_scene(scene, args.scene, out=out, fps=args.fps, device=args.device,
                           interrupt_between_steps=comm is None, measures=measures,
                           probe_fit=args.probe_fit, probes_every_step=args.probe_every_step,
                           single_file=args.single_file, built=built, surface=True if args.surface else None,
                           progress_every=args.progress_every or None, comm=comm,
                           checkpoint_every=args.checkpoint_every, restart=args.restart,
                           extra_metadata={"command": _command(args.argv, out, type(scene)),
                                           "option_sources": args.option_sources})
    except CheckpointError as exc:  # refused on every rank alike, before any step
        if lead:
            print(f"wsph run: error: {exc}", file=sys.stderr)
        return 2
    except (SimulationDiverged, CapacityExhausted) as exc:  # raised on every rank alike (DistributedRun): the frames
        if lead:  # are saved, and it is said once
            print(f"wsph run: {exc}; {out} holds the frames written before it", file=sys.stderr)
            if args.vtk is not None:
                _export_vtk(out, args.vtk)
        return 1
    except BaseException as exc:
        if comm is None:
            raise
        status = 130 if isinstance(exc, KeyboardInterrupt) else 1
        _abort_ranks(comm, "run", "interrupted" if status == 130 else f"error: {type(exc).__name__}: {exc}", status)
    if not lead:
        return 0
    chunks = os.path.splitext(out)[0] + ".frames"
    layers = f" (and its chunk layers in {chunks}{os.sep})" if os.path.isdir(chunks) else ""
    print(f"wrote {out}{layers}: {result.frames} frames; {result.summary()}")
    if args.vtk is not None:
        _export_vtk(out, args.vtk)
    if result.probes_csv:
        print(f"wrote {result.probes_csv}: {', '.join(result.probes.names)} at {len(result.probes.times)} times")
    if result.bodies_csv:
        names = ", ".join(result.bodies.bodies.names)
        print(f"wrote {result.bodies_csv}: the pose, velocity, force and torque of {names} at "
              f"{len(result.bodies.times)} times")
    return 0


def _export_vtk(stage: str, folder: str) -> None:
    """``stage`` as VTK files and a .pvd collection in ``folder`` (:func:`wsph.vtk.export_vtk`), said in one line;
    UsageError in the command line's words where it cannot be done (every check before any file is written)."""
    from .vtk import export_vtk

    try:
        written = export_vtk(stage, folder)
    except ValueError as exc:
        raise UsageError(str(exc).replace("usd_path: ", "FILE: ", 1).replace("out_dir: ", "--vtk ", 1)) from None
    except OSError as exc:  # a folder the checks let through that cannot be made or written after all
        raise UsageError(f"--vtk {folder}: {exc.strerror or exc}") from None
    print(f"wrote {written[-1]}: {len(written) - 1} VTK files for ParaView")


def _cmd_export(args) -> int:
    _export_vtk(args.file, args.vtk)
    return 0


def _command(argv: list[str], out: str, cls) -> list[str]:
    """The options of ``wsph run`` as given, the files they name (a scene file, the scene's FILE options,
    ``--vtk``) and the output as absolute paths and no ``--restart``: what a restart from the run's checkpoint runs
    again, from any folder."""
    from . import scenes

    k = argv.index("run")
    rest = _options(argv[k + 1:], ("--out", "--restart"))[1]
    files = {_flag(f) for f in scenes.fields(cls) if str(f.type).startswith("Path")} | {"--vtk"}
    named, rest = _options(rest, files)
    named = [value if j % 2 == 0 else os.path.abspath(value) for j, value in enumerate(named)]
    if rest and not rest[0].startswith("-") and os.path.exists(rest[0]):  # a scene file
        rest[0] = os.path.abspath(rest[0])
    return [*rest, *named, "--out", os.path.abspath(out)]


def _cmd_bench(args) -> int:
    import json

    from .bench import benchmark

    scene = _scene_and_threads(args)
    if args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    result = benchmark(scene, steps=args.steps, device=args.device, name=args.scene, built=_built(scene, args))
    if args.json:
        print(json.dumps(result, default=str))
    else:
        for key, value in result.items():
            print(f"{key:>24}: {value}")
    return 0


def _cmd_view(args) -> int:
    from .view import ViewError, view

    try:
        out = view(args.file, args.out, frame=args.frame, time=args.time, field=args.field)
    except ViewError as exc:
        raise UsageError(str(exc)) from None
    except ImportError:
        raise UsageError("wsph view needs matplotlib: pip install 'wsph[plot]'") from None
    print(f"wrote {out}")
    return 0


def _cmd_chart(args) -> int:
    from . import charts

    if not os.path.isdir(args.out_dir):
        raise UsageError(f"--out-dir {args.out_dir!r} is not a folder")
    if args.which == "stability":
        for name in charts.stability_figures(args.out_dir):
            print(f"wrote {os.path.join(args.out_dir, name)}")
        return 0
    if args.which == "dam-break-reference":
        if args.particles is not None and args.particles < 50:
            raise UsageError(f"--particles must be >= 50, got {args.particles}")
        path = os.path.join(args.out_dir, charts.REFERENCE_FRONT)
        charts.dam_break_reference(path, **({"particles": args.particles} if args.particles else {}))
        print(f"wrote {path} (wsph/data/{charts.REFERENCE_FRONT} is the one the charts read)")
        return 0
    from tqdm import tqdm

    bar = tqdm(total=None, unit="run", disable=not sys.stderr.isatty())

    def progress(done, total, row):
        bar.total = total
        bar.update(1)
        bar.set_postfix_str(f"{row['scene']} {row['kernel']} N={row['particles']}")

    grid = charts.QUICK if args.quick else charts.FULL
    unknown = sorted(set(args.scene or ()) - set(grid))
    if unknown:
        raise UsageError(f"--scene {unknown[0]!r} is not on the charts; they are {', '.join(grid)}")
    rows = charts.speed_accuracy(args.out_dir, quick=args.quick, progress=progress, scenes=args.scene)
    bar.close()
    print(f"wrote {os.path.join(args.out_dir, 'speed_accuracy.csv')} ({len(rows)} runs) and its charts")
    for (scene, kernel, hf), order in sorted(charts.convergence_orders(rows).items()):
        print(f"  {scene:<11} {kernel:<15} h = {hf:<5g} dx  order {order:5.2f}")
    return 0


def build_parser(scene_name: str | None = None) -> argparse.ArgumentParser:
    """The parser; ``wsph run`` gets the options of ``scene_name`` (each field of the scene's dataclass)."""
    from . import scenes

    parser = _Parser(prog="wsph", description="Smoothed particle hydrodynamics on NVIDIA Warp.")
    parser.add_argument("--version", action="version", version=f"wsph {__version__}")
    parser.add_argument("--verbose", action="store_true", help="show Warp's initialisation and compile messages")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("kernels", help="list the smoothing kernels")
    p.set_defaults(func=_cmd_kernels)
    p = sub.add_parser("scenes", help="list the scenes and the physics they model; one scene's options in full")
    p.add_argument("scene", nargs="?", help="a scene: its options with their units, ranges and defaults")
    p.set_defaults(func=_cmd_scenes)
    p = sub.add_parser("run", help="run a scene and write its frames to USD",
                       description="Run a scene; `wsph run SCENE --help` lists that scene's own options.")
    p.add_argument("scene", nargs="?", default=scenes.DEFAULT, help=f"scene name (default {scenes.DEFAULT})")
    p.add_argument("--fps", type=float, help="frames per second of simulation time (default 50, or a USD scene's "
                   "wsph:fps)")
    p.add_argument("--out", help="output .usdc/.usda/.usd, its folder made if missing (default SCENE.usdc in the "
                   "current folder; for a USD scene STEM.usdc, or STEM.out.usdc where that is the scene file)")
    p.add_argument("--single-file", action=argparse.BooleanOptionalAction,
                   help="end with one flattened file holding every frame (no chunk folder; for readers that "
                        "ignore value clips)")
    p.add_argument("--threads", type=int, help="CPU threads for every launch (default: each launch on as many "
                   "cores as its work repays)")
    p.add_argument("--device", default="cpu", help="Warp device (default cpu; cuda:N, or cuda: under mpiexec a GPU "
                   "per rank, cuda:<local rank mod the node's GPUs>)")
    p.add_argument("--progress-every", type=float, default=30.0, metavar="SECONDS",
                   help="where stderr is no terminal (a log file, a cluster job), a progress line every SECONDS of "
                        "wall time (default 30; 0 for none); on a terminal a progress bar")
    p.add_argument("--checkpoint-every", type=float, metavar="SECONDS",
                   help="write the run's complete state to STEM.checkpoint.npz beside --out at the first frame at "
                        "or after every SECONDS of simulation time (atomically; the one before kept as "
                        "STEM.checkpoint.previous.npz)")
    p.add_argument("--restart", metavar="CHECKPOINT",
                   help="continue the run a checkpoint holds, with its scene, options and output (given alone, or "
                        f"with {', '.join(RESTART_OWN[:-1])}, and --out where the stage was moved): the stage goes on "
                        "after the checkpoint's frame, every later "
                        "frame as the uninterrupted run's, on any number of threads (and of ranks, for a run split "
                        "over ranks)")
    p.add_argument("--vtk", metavar="DIR", help="after the run (one that diverged too), write it as VTK files and a "
                   ".pvd collection in DIR for ParaView (as wsph export does), the folder made if missing")
    p.add_argument("--surface", action=argparse.BooleanOptionalAction,
                   help="add the liquid's free surface as a triangle mesh (/World/surface) to every frame, "
                        "reconstructed from the fluid particles by splashsurf (particle radius r half the spacing [m], "
                        "smoothing length 2 r, marching cubes of 0.5 r, iso-value 0.6; wsph.surface); 3D liquid "
                        "scenes; pip install 'wsph[surface]'")
    _add_scene_options(p, scene_name)
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("bench", help="time a scene's steps and report throughput",
                       description="Benchmark a scene; `wsph bench --scene SCENE --help` lists its options.")
    p.add_argument("--scene", default=scenes.DEFAULT, help=f"scene name (default {scenes.DEFAULT})")
    p.add_argument("--steps", type=int, default=20, help="timed steps after 3 warm-up steps (default 20)")
    p.add_argument("--threads", type=int, help="CPU threads for every launch (default: each launch on as many "
                   "cores as its work repays)")
    p.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    p.add_argument("--json", action="store_true", help="print one JSON line")
    _add_scene_options(p, scene_name, measures=False)
    p.set_defaults(func=_cmd_bench)
    p = sub.add_parser("chart", help="chart speed against accuracy, or draw the stability cases")
    p.add_argument("which", choices=["speed-accuracy", "stability", "dam-break-reference"])
    p.add_argument("--quick", action="store_true", help="a small grid (a few minutes)")
    p.add_argument("--particles", type=int, help="dam-break-reference: the converged run's particles (default 9800)")
    p.add_argument("--scene", action="append", help="speed-accuracy: run this scene's rows only (repeatable), in "
                   "place of its rows in OUT_DIR's speed_accuracy.csv; every chart is drawn again")
    p.add_argument("--out-dir", default="assets", help="output folder (default assets)")
    p.set_defaults(func=_cmd_chart)
    p = sub.add_parser("export", help="write a wsph USD file as VTK files and a .pvd collection for ParaView",
                       description="Write every frame of a wsph USD file as VTK files (one .vtu per part and frame: "
                                   "fluid, walls, bodies, surface, probes) and a .pvd collection of them at the "
                                   "simulation times [s], for ParaView (File > Open STEM.pvd).")
    p.add_argument("file", help="a .usd/.usdc/.usda written by wsph run")
    p.add_argument("--vtk", required=True, metavar="DIR", help="the folder for the files, made if missing")
    p.set_defaults(func=_cmd_export)
    p = sub.add_parser("view", help="draw a frame (PNG) or every frame (GIF/MP4) of a wsph USD file")
    p.add_argument("file", help="a .usd/.usdc/.usda written by wsph run")
    p.add_argument("--frame", type=int, help="frame number (default: the last)")
    p.add_argument("--time", type=float, help="simulation time [s] of the frame")
    p.add_argument("--field", default="density", help="density, pressure, speed, internalEnergy, temperature, mass")
    p.add_argument("--out", required=True, help="PICTURE.png, or ANIMATION.gif / .mp4")
    p.set_defaults(func=_cmd_view)
    return parser


def _add_scene_options(p, scene_name, measures: bool = True):
    """Add one ``--kebab-name`` option per field of the scene's dataclass (and, with ``measures``, the probe and
    gauge options of a scene that has a tank)."""
    from . import scenes
    from .probes import PROBE_FITS

    try:
        cls = scenes.get(scene_name or scenes.DEFAULT)
    except ValueError:
        return  # reported by the command itself
    group = p.add_argument_group(f"{scene_name or scenes.DEFAULT} options")
    for f in _scene_fields(cls):
        repeat = {"action": "append"} if _repeatable(f) else {}
        flag = _flag(f)
        group.add_argument(flag, dest=f.name, type=_converter(str(f.type), flag), metavar=scenes.option_metavar(f, cls),
                           help=(scenes.option_help(cls, f) + ("; repeatable" if repeat else "")).replace("%", "%%"),
                           **repeat)  # argparse formats help with %
    if measures and hasattr(cls, "probe_domain"):
        staged = hasattr(cls, "from_stage")  # a USD scene: in the stage's units and axes
        probe, gauge = (("NAME:x,y,z", STAGE_PROBE_HELP), ("NAME:a,b", STAGE_GAUGE_HELP)) if staged else \
            ((PROBE_FORM, PROBE_HELP), (GAUGE_FORM, GAUGE_HELP))
        group.add_argument("--probe", dest="measures", action="append", type=lambda t: ("probe", t),
                           metavar=probe[0], help=probe[1])
        group.add_argument("--gauge", dest="measures", action="append", type=lambda t: ("gauge", t),
                           metavar=gauge[0], help=gauge[1])
        if not staged:
            group.add_argument("--sensor", dest="measures", action="append", type=lambda t: ("sensor", t),
                               metavar=SENSOR_FORM, help=SENSOR_HELP)
        group.add_argument("--probe-fit", choices=PROBE_FITS, help=PROBE_FIT_HELP)
        group.add_argument("--probe-every-step", action=argparse.BooleanOptionalAction, help=EVERY_STEP_HELP)


def _scene_name(argv) -> str | None:
    """The scene of ``wsph run [SCENE] [options]`` or ``wsph bench --scene SCENE``, if named."""
    if "run" in argv:
        rest = argv[argv.index("run") + 1:]
        return rest[0] if rest and not rest[0].startswith("-") else None
    for k, arg in enumerate(argv):
        if arg == "--scene" and k + 1 < len(argv):
            return argv[k + 1]
        if arg.startswith("--scene="):
            return arg.split("=", 1)[1]
    return None


CUDA_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"


def _init_warp() -> None:
    """Initialise Warp without the CUDA warning that Warp's native library prints where no driver is (noise to
    every CPU user; a --device cuda:N there is refused in one line naming the devices there are). Everything else
    it prints still reaches stderr."""
    import tempfile

    import warp as wp

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        for line in caught.read().decode(errors="replace").splitlines():
            if CUDA_DRIVER_WARNING not in line:
                print(line, file=sys.stderr)


_NUMBER_VALUE = re.compile(r"^-\.?\d")  # "-1,2", "-.5": a value (no wsph option starts with a digit)


def _join_negative_values(argv: list) -> list:
    """``--column -1,2`` as ``--column=-1,2``: argparse takes a token that starts with "-" for an option unless it
    is one plain negative number, so coordinate lists below zero would need the ``=`` form."""
    out = []
    for arg in argv:
        if out and _NUMBER_VALUE.match(arg) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


# what an MPI launcher (mpiexec, srun) sets in each process it starts: (size, rank) per MPI family
_MPI_LAUNCH = (("PMI_SIZE", "PMI_RANK"), ("OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK"))


def _launched_as_ranks() -> tuple[int, int]:
    """``(size, rank)`` of the MPI launch this process belongs to, ``(1, 0)`` outside one."""
    for size, rank in _MPI_LAUNCH:
        if os.environ.get(size, "1").isdigit() and int(os.environ.get(size, "1")) > 1:
            return int(os.environ[size]), int(os.environ.get(rank, "0") or 0)
    return 1, 0


def main(argv=None) -> int:
    """Entry point; returns the exit status (0 success, 2 bad input)."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    size, rank = _launched_as_ranks()
    command_word = next((arg for arg in argv if not arg.startswith("-")), None)
    if size > 1 and command_word != "run":  # N copies would do the same work N times over: refused before any
        if rank == 0:
            print(f"wsph: error: started as {size} MPI processes; only 'wsph run' splits over them: run "
                  f"'wsph {command_word or ''}' without mpiexec", file=sys.stderr)
        return 2
    # Warp is quiet (warnings and errors only) unless --verbose, from before anything can initialise it: building a
    # scene's options may (the h_factor default's help builds the scene's configuration)
    import warp as wp

    command = next((k for k, arg in enumerate(argv) if not arg.startswith("-")), len(argv))
    if "--verbose" not in argv[:command]:  # wsph's own option, before the command
        wp.config.log_level = wp.LOG_WARNING  # the command line is an application: its choice, not the library's
    if command < len(argv):  # a command
        _init_warp()
    if command_word == "run" and any(arg.partition("=")[0] == "--restart" for arg in argv):
        try:
            argv = _restart_argv(argv)
        except UsageError as exc:
            if rank == 0:
                print(f"wsph run: error: {exc}", file=sys.stderr)
            return 2
    parser = build_parser(_scene_name(argv))
    args = parser.parse_args(argv)
    args.argv = argv
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        with warnings.catch_warnings():  # a warning in one line, as the errors are (restored on return)
            warnings.showwarning = lambda message, *_, **__: print(f"wsph {args.command}: warning: {message}",
                                                                   file=sys.stderr)
            return args.func(args)
    except UsageError as exc:
        if rank == 0:  # every rank of a split run checks the same input: said once
            print(f"wsph {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"wsph {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
