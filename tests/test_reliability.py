"""Reliability: divergence reported, interrupted and killed runs leave USD files that open."""

import os
import signal
import subprocess
import sys
import time

import pytest
from pxr import Usd, UsdGeom

from wsph import cli


def frames_in(path):
    stage = Usd.Stage.Open(str(path))
    return len(UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples())


def test_divergence_is_reported(tmp_path, capsys):
    out = tmp_path / "div.usdc"
    rc = cli.main(["run", "dam-break", "--courant", "3", "--particles", "500", "--out", str(out)])
    assert rc == 1
    err = capsys.readouterr().err
    assert "simulation diverged at step" in err and "first bad particle" in err and "Courant" in err
    assert "Traceback" not in err
    assert frames_in(out) >= 1  # the frames written before it survive


def start_run(out, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # t_end far beyond what the test waits for (the default 1.5 s of water can finish in the ~11 s it waits)
    return subprocess.Popen(
        [sys.executable, "-m", "wsph.cli", "run", "dam-break", "--particles", "2000", "--fps", "100",
         "--t-end", "60", "--out", str(out)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def wait_for_file(path, proc, timeout=120):
    start = time.time()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.time() - start < timeout
        time.sleep(0.2)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_run_leaves_a_usd_file(sig, tmp_path):
    out = tmp_path / "run.usdc"
    proc = start_run(out, tmp_path)
    wait_for_file(out, proc)  # the first save (after the flush interval, 5 s of wall time)
    time.sleep(6.0)  # past a second flush
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert frames_in(out) >= 2


def test_ctrl_c_is_held_until_the_step_ends():
    """The command line's run holds a first SIGINT to the next between-steps check (no launch in flight, so no
    worker lock is left held); a second raises at once; the previous handler is back afterwards."""
    from wsph.simulation import _interrupt_between_steps

    before = signal.getsignal(signal.SIGINT)
    with _interrupt_between_steps(True) as between_steps:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler has run: nothing raised yet
        with pytest.raises(KeyboardInterrupt):
            between_steps()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGINT) is before
    with _interrupt_between_steps(False) as between_steps:
        between_steps()  # off: a no-op, and SIGINT handling untouched
        assert signal.getsignal(signal.SIGINT) is before


def test_divergence_message_says_the_cause_found():
    """Issue 16: a blow-up the time step did not cause (a velocity made NaN by the user's code, courant 0.4) is
    reported with the cause and what the particle holds, and no word about the Courant factor; a fixed step above
    the stable one names it."""
    import numpy as np
    import pytest

    from wsph.scenes import DamBreak
    from wsph.solver import SimulationDiverged, Solver

    cfg, state = DamBreak(particles=200).build("cpu")
    solver = Solver(cfg, state)
    v = state.v.numpy()
    v[7] = np.nan
    state.v.assign(v)
    with pytest.raises(SimulationDiverged) as caught:
        solver.check()
    message = str(caught.value)
    assert "first bad particle 7: a position, velocity or acceleration is not finite" in message
    assert "v = [nan nan] m/s" in message and "Courant" not in message
    cfg, state = DamBreak(particles=200).build("cpu")
    solver = Solver(cfg, state)
    with pytest.raises(SimulationDiverged, match=r"the fixed time step .* exceeds the stable .* \(Courant"):
        solver.advance_to(0.5, dt=50.0 * solver.stable_dt())


@pytest.mark.parametrize("threads", [1, 2, None])
def test_block_reductions_match_numpy_for_any_thread_count(threads):
    """The stable time step, the lists' status and the health check reduce in fixed blocks: the minimum, the
    maximum and the first bad particle (the lowest index, here in an earlier block than a second bad one) are
    numpy's over all the particles, whatever the thread count."""
    import numpy as np

    from wsph import parallel
    from wsph.scenes import DamBreak
    from wsph.solver import SimulationDiverged, Solver

    cfg, state = DamBreak(particles=3000).build("cpu")
    solver = Solver(cfg, state)
    parallel.set_num_threads(threads)
    try:
        for _ in range(3):
            solver.step(solver.stable_dt())
        n = state.n_active
        assert solver.stable_dt() == float(state.dt_p.numpy()[:n].min())
        moved = np.linalg.norm(state.x.numpy()[:n] - solver._x_ref.numpy()[:n], axis=1).max()
        assert solver._list_moved() == pytest.approx(float(moved), rel=1e-6) and moved > 0.0
        assert solver._list_gap == int(solver.lists.gap.numpy()[:n].max())
        gap = solver.lists.gap
        saved = [a.numpy().copy() for a in (state.dt_p, solver._x_ref, gap)]  # numpy() is a view on the CPU
        for k in (0, n // 2, n - 1):  # the first, a middle and the last particle are each read
            dt_p, x_ref, gaps = (a.copy() for a in saved)
            dt_p[k] = 1e-9
            x_ref[k, 1] += 0.5
            gaps[k] = 100000
            for array, values in zip((state.dt_p, solver._x_ref, gap), (dt_p, x_ref, gaps), strict=True):
                array.assign(values)
            assert solver.stable_dt() == pytest.approx(1e-9)
            assert solver._list_moved() == pytest.approx(0.5, rel=1e-3) and solver._list_gap == 100000
        for array, values in zip((state.dt_p, solver._x_ref, gap), saved, strict=True):
            array.assign(values)
        v0 = state.v.numpy().copy()
        for bad, first in (([n - 1], n - 1), ([n - 5, n // 3 + 1], n // 3 + 1)):
            v = v0.copy()
            v[bad] = np.nan
            state.v.assign(v)
            with pytest.raises(SimulationDiverged, match=f"first bad particle {first}:"):
                solver.check()
    finally:
        parallel.set_num_threads(None)
