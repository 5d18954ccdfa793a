"""Checkpoint and restart (wsph.checkpoint): a run restarted from a checkpoint writes the uninterrupted run's frames,
probe readings and body rows bit for bit — liquid with half lists and re-sorting, bodies, open boundaries, a gas with
adaptive h — on another thread count; the stage goes on after the checkpoint's frame without rewriting the frames
before it; a checkpoint written while the process dies leaves the one before intact; a corrupt, truncated, foreign
or other-version checkpoint is refused in one line, and a broken latest one gives way to the one before it."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
import zipfile

import numpy as np
import pytest
from test_mpi import MPIEXEC, _frames, _validation_errors, needs_mpiexec

from wsph import parallel
from wsph.checkpoint import CheckpointError, checkpoint_path, load, previous_path, read_meta, write
from wsph.scenes import Channel, DamBreak, FloatingBody, ShockTube, WaveTank
from wsph.simulation import bodies_csv_path, probes_csv_path, run_scene

CASES = {  # small runs of each kind of state a checkpoint holds, with checkpoints at two frames at least
    "dam-break": (DamBreak(particles=1800, t_end=0.1), 0.04, [("probe", "wall", (3.22, 0.1)),
                                                            ("gauge", "middle", (1.5,))]),
    "floating-body": (FloatingBody(particles=400, t_end=0.1), 0.04, []),
    "channel": (Channel(channel=(0.4, 0.1), particles=400, t_end=0.1), 0.04, []),
    "shock-tube": (ShockTube(particles=200, t_end=0.06), 0.02, []),
    # the scene's own gauges (its score's series) and a kinematic piston; a gauge of the line on few particles
    "wave-tank": (WaveTank(particles=500, t_end=0.6), 0.25, []),
    "dam-break-gauge": (DamBreak(particles=400, t_end=0.3), 0.1, [("gauge", "middle", (1.5,))]),
}


def _same_frames(a, b):
    one, other = _frames(a), _frames(b)
    assert one.keys() == other.keys()
    differ = [k for k, v in one.items() if not (np.array_equal(other[k], v) if isinstance(v, np.ndarray)
                                                else other[k] == v)]
    assert not differ, differ[:5]


def _uninterrupted(tmp_path, name):
    scene, every, measures = CASES[name]
    run = tmp_path / "run"
    run.mkdir()
    result = run_scene(scene, name.removesuffix("-gauge"), out=run / "x.usdc", checkpoint_every=every,
                       measures=measures)
    return scene, measures, result, run


@pytest.mark.parametrize("name", list(CASES))
def test_a_restart_writes_the_uninterrupted_runs_frames(name, tmp_path):
    scene, measures, whole, run = _uninterrupted(tmp_path, name)
    # the run killed after its last frame but one: its folder as it was, restarted from the checkpoint before
    killed = tmp_path / "killed"
    shutil.copytree(run, killed)
    earlier = previous_path(checkpoint_path(killed / "x.usdc"))
    meta = read_meta(earlier)
    assert 0.0 < meta["time"] < scene.t_end and meta["frames"] >= 2
    chunk = killed / "x.frames" / "chunk.00000.usdc"
    before = chunk.read_bytes()
    threads = parallel.get_num_threads()
    parallel.set_num_threads(1)  # another thread count than the uninterrupted run's
    try:
        again = run_scene(scene, name.removesuffix("-gauge"), out=killed / "x.usdc", restart=earlier,
                          measures=measures)
    finally:
        parallel.set_num_threads(threads)
    assert again.time == whole.time and again.steps < whole.steps
    assert again.frames == whole.frames
    _same_frames(run / "x.usdc", killed / "x.usdc")
    assert chunk.read_bytes() == before  # the frames up to the checkpoint are not rewritten
    assert not _validation_errors(killed / "x.usdc")
    for csv in (probes_csv_path, bodies_csv_path):
        if os.path.exists(csv(str(run / "x.usdc"))):
            assert open(csv(str(run / "x.usdc"))).read() == open(csv(str(killed / "x.usdc"))).read()
    assert whole.score == again.score  # from the scene's records before the restart and after


@pytest.mark.parametrize("at", [49, 50])  # 50: just re-sorted (sort_every 25), the half lists to be recorded anew
def test_a_solver_restored_from_its_snapshot_steps_as_it_would_have(at):
    import warp as wp

    from wsph.distributed import per_particle_arrays
    from wsph.solver import Solver

    cfg, state = DamBreak(particles=1800).build("cpu")
    solver = Solver(cfg, state)
    assert solver.key.half_list and cfg.sort_every == 25
    for _ in range(at):
        solver.step(solver.stable_dt())
    values, arrays = solver.snapshot()
    saved = {name: getattr(state, name).numpy().copy() for name in per_particle_arrays(state)}
    cfg2, state2 = DamBreak(particles=1800).build("cpu")
    for name, array in saved.items():
        if getattr(state2, name).shape[0] != state2.n:  # the half lists' scratch, allocated by the solver
            setattr(state2, name, wp.zeros(state2.n, dtype=getattr(state, name).dtype, device="cpu"))
        getattr(state2, name).assign(array)
    again = Solver(cfg2, state2, time=values["time"], h_range=values["h_range"])
    again.restore(values, arrays)
    for _ in range(40):
        for s in (solver, again):
            s.step(s.stable_dt())
            if s.steps % cfg.sort_every == 0:
                s.sort()
    for name in ("x", "v", "rho", "ids"):
        assert np.array_equal(getattr(state, name).numpy(), getattr(state2, name).numpy()), name
    assert again.time == solver.time and again.steps == solver.steps


def test_a_checkpoint_of_the_python_api_without_output(tmp_path):
    scene = DamBreak(particles=400, t_end=0.06)
    path = tmp_path / "state.npz"
    whole = run_scene(scene, "dam-break", checkpoint_every=0.02, checkpoint=path)
    again = run_scene(scene, "dam-break", restart=previous_path(path))
    assert again.time == whole.time and again.score == whole.score
    with pytest.raises(ValueError, match="checkpoint_every must be a positive, finite time"):
        run_scene(scene, "dam-break", checkpoint_every=0.0, checkpoint=path)
    with pytest.raises(ValueError, match="needs a checkpoint path or an out"):
        run_scene(scene, "dam-break", checkpoint_every=0.02)


@pytest.fixture
def checkpoints(tmp_path):
    """Two checkpoints of one small run: the latest and the one before it."""
    scene = DamBreak(particles=400, t_end=0.06)
    run_scene(scene, "dam-break", out=tmp_path / "x.usdc", checkpoint_every=0.02)
    path = checkpoint_path(tmp_path / "x.usdc")
    assert os.path.exists(path) and os.path.exists(previous_path(path))
    return scene, tmp_path, path


def test_a_truncated_or_corrupt_checkpoint_gives_way_to_the_one_before(checkpoints):
    scene, folder, path = checkpoints
    latest, earlier = read_meta(path)["time"], read_meta(previous_path(path))["time"]
    assert earlier < latest
    data = open(path, "rb").read()
    for broken in (data[: len(data) // 2], data[: len(data) // 2] + bytes([data[len(data) // 2] ^ 0xFF])
                   + data[len(data) // 2 + 1:]):
        open(path, "wb").write(broken)
        with pytest.raises(CheckpointError, match="truncated or corrupt"):
            load(path, fall_back=False)
        with pytest.warns(UserWarning, match="restarting from the previous checkpoint"):
            used, meta, _ = load(path)
        assert used == previous_path(path) and meta["time"] == earlier
    shutil.copy(path, previous_path(path))  # both broken: refused, naming the one asked for
    with pytest.raises(CheckpointError, match=f"checkpoint {path} is truncated or corrupt"):
        load(path)


def test_a_restart_past_a_broken_checkpoint_keeps_the_good_one(checkpoints):
    scene, folder, path = checkpoints
    open(path, "r+b").truncate(100)
    with pytest.warns(UserWarning, match="restarting from the previous checkpoint"):
        run_scene(scene, "dam-break", out=folder / "x.usdc", restart=path, checkpoint_every=0.02)
    assert os.path.exists(f"{path}.broken")  # set aside, so that the checkpoints the restart wrote rotate past it
    for written in (path, previous_path(path)):
        load(written, fall_back=False)


def _rewritten(path, **changes):
    """The checkpoint at ``path`` with its meta changed."""
    with np.load(path) as archive:
        members = {name: archive[name] for name in archive.files}
    meta = json.loads(members["meta"].tobytes())
    for key, value in changes.items():
        target, *keys = key.split(".")
        holder = meta
        for k in [target, *keys][:-1]:
            holder = holder[k]
        holder[[target, *keys][-1]] = value
    members["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **members)


@pytest.mark.parametrize("changes, says", [
    ({"wsph_version": "0.0.1"}, "was written by wsph 0.0.1, this is wsph"),
    ({"format": 99}, "format 99, this wsph reads format 1"),
    ({"scene": "sedov"}, "is of scene 'sedov', not 'dam-break'"),
    ({"parameters.particles": 401}, "its parameter particles is 401, this run's 400"),
    ({"options.fps": 25.0}, "its run option fps is 25.0, this run's 50.0"),
])
def test_a_checkpoint_of_another_run_or_version_is_refused_in_one_line(checkpoints, changes, says):
    scene, folder, path = checkpoints
    _rewritten(path, **changes)
    with pytest.raises(CheckpointError, match=says) as caught:
        run_scene(scene, "dam-break", out=folder / "x.usdc", restart=path)
    assert "\n" not in str(caught.value)


def test_a_stage_that_cannot_be_continued_is_refused_in_one_line(checkpoints, tmp_path):
    scene, folder, path = checkpoints
    other = tmp_path / "flat" / "x.usdc"
    other.parent.mkdir()
    run_scene(scene, "dam-break", out=other, single_file=True)  # one layer, no value clips to go on from
    with pytest.raises(CheckpointError, match="holds no frame at time code") as caught:
        run_scene(scene, "dam-break", out=other, restart=path)
    assert "\n" not in str(caught.value)
    with pytest.raises(CheckpointError, match="is of a run that wrote a stage: restart it with out"):
        run_scene(scene, "dam-break", restart=path)
    staged = tmp_path / "none.npz"
    run_scene(scene, "dam-break", checkpoint_every=0.02, checkpoint=staged)
    with pytest.raises(CheckpointError, match="is of a run without a stage: restart it without out"):
        run_scene(scene, "dam-break", out=folder / "x.usdc", restart=staged)


def test_a_checkpoint_of_other_particles_is_refused(checkpoints):
    scene, folder, path = checkpoints
    with np.load(path) as archive:
        members = {name: archive[name] for name in archive.files}
    members["state/x"] = members["state/x"][:-1]
    np.savez(path, **members)
    with pytest.raises(CheckpointError, match="its particles do not fit the scene's"):
        run_scene(scene, "dam-break", out=folder / "x.usdc", restart=path)


def test_a_crash_while_writing_leaves_the_checkpoints_before(checkpoints, monkeypatch):
    scene, folder, path = checkpoints
    latest, earlier = open(path, "rb").read(), open(previous_path(path), "rb").read()

    def dies(*args, **kwargs):
        raise OSError("no space left on device")

    monkeypatch.setattr(np, "savez", dies)
    with pytest.raises(OSError, match="no space left"):
        write(path, {"time": 1.0}, {"x": np.zeros(3)})
    assert open(path, "rb").read() == latest and open(previous_path(path), "rb").read() == earlier
    assert not os.path.exists(str(path) + ".partial")
    assert zipfile.is_zipfile(path)


def test_the_command_line_restarts_from_the_checkpoint_alone(checkpoints, capsys):
    from wsph import cli

    scene, folder, path = checkpoints
    assert cli.main(["run", "--restart", str(path)]) == 2  # the Python API's: no command line to run again
    assert "was not written by wsph run" in capsys.readouterr().err
    out = folder / "line" / "c.usdc"
    assert cli.main(["run", "dam-break", "--particles", "400", "--t-end", "0.06", "--checkpoint-every", "0.02",
                     "--out", str(out)]) == 0
    whole = _frames(out)
    path = previous_path(checkpoint_path(out))
    assert cli.main(["run", "--restart", path, "--particles", "400"]) == 2
    assert "give only --threads, --device, --progress-every, --out with it, got --particles" in capsys.readouterr().err
    assert cli.main(["run", "--restart", str(folder / "missing.npz")]) == 2
    assert "no such file" in capsys.readouterr().err
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert cli.main(["run", "--restart", path, "--threads", "1"]) == 0
    finally:
        parallel.set_num_threads(None)
    assert f"wrote {out}" in capsys.readouterr().out  # the run's own output, continued
    again = _frames(out)
    assert again.keys() == whole.keys() and all(np.array_equal(again[k], v) for k, v in whole.items())


@pytest.mark.slow
@needs_mpiexec
@pytest.mark.parametrize("scene", [["dam-break", "--particles", "1800"], ["floating-body", "--particles", "1600"],
                                   ["channel", "--particles", "1200"]])
def test_a_run_killed_on_two_ranks_restarts_on_one_two_or_three_bit_for_bit(scene, tmp_path):
    argv = [*scene, "--t-end", "0.2", "--checkpoint-every", "0.04"]

    def wsph(ranks, *args, wait=True):
        command = [MPIEXEC, "-n", str(ranks), sys.executable, "-m", "mpi4py"] if ranks > 1 else [sys.executable]
        command += ["-m", "wsph.cli", "run", *args]
        if not wait:
            return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        result = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
        return result

    wsph(2, *argv, "--out", str(tmp_path / "whole" / "x.usdc"))
    killed = tmp_path / "killed" / "x.usdc"
    proc = wsph(2, *argv, "--out", str(killed), wait=False)
    try:
        deadline = time.monotonic() + 120
        while not os.path.exists(checkpoint_path(killed)) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)  # mpiexec and both ranks, in the middle of the run
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode != 0 and read_meta(checkpoint_path(killed))["ranks"] == 2
    for ranks in (1, 2, 3):  # each from a copy of the killed run's folder, moved elsewhere
        moved = tmp_path / f"on{ranks}" / "x.usdc"
        shutil.copytree(killed.parent, moved.parent)
        out = wsph(ranks, "--restart", checkpoint_path(moved), "--out", str(moved)).stdout
        assert out.startswith(f"wrote {moved} ") and out.count(f"wrote {moved} ") == 1  # said once
        _same_frames(tmp_path / "whole" / "x.usdc", moved)
        for csv in (probes_csv_path, bodies_csv_path):  # the bodies' rows before the checkpoint and after
            if os.path.exists(csv(str(tmp_path / "whole" / "x.usdc"))):
                assert open(csv(str(tmp_path / "whole" / "x.usdc"))).read() == open(csv(str(moved))).read()
